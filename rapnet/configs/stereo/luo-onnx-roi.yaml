description: the ROI tracking preset - luo-onnx-sgm (shipped luo9n model on onnxruntime, -log softmax, 3x3 mean, the census-sgm SGM and refinement) with 4-path SGM and an LR check that needs no region margin in rapnet.roi
ndisp: 64
# cost, penalties, P2 adaptation and refinement as luo-onnx-sgm (scale 0.5 and aggregate 3 were
# chosen for luo-sgm on rendered validation pairs); two differences, both for the ROI path's speed:
# * 4 paths (the horizontal and vertical sweeps) instead of 8. On the development set (bad-2 %,
#   Middlebury 2001 / 2003 / 2005, shipped luo9n of d7b6fe6) this preset scored 3.8 / 12.3 / 19.7,
#   its 8-path twin 3.9 / 12.3 / 20.1 (= luo-onnx-sgm's), and its sweeps take about half the
#   CPU time of 8 paths on the ROI path's volume (docs/performance.md).
# * lr_check with roi_margin: false. In a box, rapnet.roi checks against the right view the
#   region itself sees instead of widening the region by d_max - 1 columns on the left and D - 1
#   on the right for an exact check (that widening costs more tower work than the box itself).
#   On a full frame the check is luo-onnx-sgm's.
cost: {name: luo-onnx, preset: luo9n, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 8, p2: 32, paths: 4, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1, roi_margin: false}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
