description: learned Luo cost on onnxruntime with the slim shipped luo9s model (16 channels, a quarter of luo9n's multiply-adds; -log softmax, 3x3 mean) + 4-path SGM and census-sgm's refinement (dense); the robot PC's full-frame preset
ndisp: 64
# cost scale and mean as luo-onnx-sgm (chosen for luo-sgm on rendered validation pairs); the
# lever runs that chose the model: rapnet/weights/MODEL_CARD.md. 4 paths, not 8: on the development
# set (bad-2 %, 2001 / 2003 / 2005) 4.9 / 13.1 / 21.9 against 4.9 / 13.1 / 22.5 with 8, the same on
# the bin renders (8.4), and 273 against 410 ms a 640x480 frame over 128 disparities (docs/performance.md)
# SGM penalties of its own (2026-12-24): a sweep of p1, p2 and p2_gamma over 127 settings on the
# development set and the rendered validation pairs chose p1 4, p2_gamma 10 in place of census-sgm's
# 8 / 20 (2003 quarter 11.4 -> 10.7, 2005 third 19.1 -> 18.6, val bin 7.6 -> 7.4; rapnet/weights/MODEL_CARD.md)
cost: {name: luo-onnx, preset: luo9s, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 4, p2: 32, paths: 4, p2_gamma: 10}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
