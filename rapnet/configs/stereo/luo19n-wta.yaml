description: learned Luo cost with the 19-pixel window (shipped luo19n weights, -log softmax, 5x5 mean), winner-take-all, subpixel, LR check; luo-wta's chain with the larger window
ndisp: 64
cost: {name: luo, preset: luo19n, output: neg_log_softmax, aggregate: 5}
optimise: {name: wta}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
