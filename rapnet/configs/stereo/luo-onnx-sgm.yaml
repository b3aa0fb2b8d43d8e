description: learned Luo cost on onnxruntime, no torch (shipped luo9n model, -log softmax, 3x3 mean) + the census-sgm SGM and refinement (dense); the twin of luo-sgm
ndisp: 64
# the same cost parameters as luo-sgm (scale 0.5 and aggregate 3 chosen there on rendered validation pairs)
cost: {name: luo-onnx, preset: luo9n, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 8, p2: 32, paths: 8, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
