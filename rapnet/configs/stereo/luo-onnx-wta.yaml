description: learned Luo cost on onnxruntime, no torch (shipped luo9n model, -log softmax), winner-take-all, subpixel, LR check
ndisp: 64
cost: {name: luo-onnx, preset: luo9n, output: neg_log_softmax}
optimise: {name: wta}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
