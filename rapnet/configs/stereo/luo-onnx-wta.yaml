description: learned Luo cost on onnxruntime, no torch (shipped luo9n model, -log softmax, 5x5 mean), winner-take-all, subpixel, LR check; the twin of luo-wta
ndisp: 64
# the same cost parameters as luo-wta (aggregate 5 chosen there on rendered validation pairs)
cost: {name: luo-onnx, preset: luo9n, output: neg_log_softmax, aggregate: 5}
optimise: {name: wta}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
