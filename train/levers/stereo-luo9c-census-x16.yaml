description: lever - luo9c's -log softmax x 16 (3x3 mean) plus census 7x7 bits, census-sgm's 8-path SGM (P1 8, P2 32, p2_gamma 20) and luo9s-onnx-sgm's refinement
ndisp: 64
cost: {name: luo-onnx, preset: luo9c, output: neg_log_softmax, scale: 16, aggregate: 3, census: 7, census_weight: 1}
optimise: {name: sgm, p1: 8, p2: 32, paths: 8, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}
  - {name: fill_holes, method: background}
