description: learned Luo cost (shipped luo9n weights, -log softmax), winner-take-all, subpixel, LR check
ndisp: 64
cost: {name: luo, preset: luo9n, output: neg_log_softmax}
optimise: {name: wta}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
