description: learned Luo cost (shipped luo9 weights, 64 channels, -log softmax, 5x5 mean like census-wta's), winner-take-all, subpixel, LR check
ndisp: 64
# aggregate 5 was chosen on rendered validation pairs (not the dev set): 64.7 vs 71.8 bad-2 % without
cost: {name: luo, preset: luo9, output: neg_log_softmax, aggregate: 5}
optimise: {name: wta}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
