description: learned Luo cost on onnxruntime, no torch (shipped luo9n model, -log softmax scaled to census units) + the census-sgm SGM and refinement (dense)
ndisp: 64
cost: {name: luo-onnx, preset: luo9n, output: neg_log_softmax, scale: 4.0}
optimise: {name: sgm, p1: 8, p2: 32, paths: 8}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: fill_holes, method: background}
