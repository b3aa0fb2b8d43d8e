description: the ROI tracking chain of luo-onnx-sgm (shipped luo9n model on onnxruntime, -log softmax, 3x3 mean) with 4-path SGM, subpixel, a 3x3 median and the left-border fill; no LR check, so rapnet.roi needs no margin beyond the box for it
ndisp: 64
# cost, penalties and P2 adaptation as luo-onnx-sgm (scale 0.5 and aggregate 3 chosen for luo-sgm
# on rendered validation pairs). 4 paths instead of 8: the horizontal and vertical sweeps only.
# No lr_check / fill_holes: an exact LR check in a box reads d_max - 1 more columns on the left
# and D - 1 on the right (rapnet.roi.chain_margin), which costs more tower work than the box itself.
cost: {name: luo-onnx, preset: luo9n, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 8, p2: 32, paths: 4, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
