description: census 5x5 summed over 3x3, alpha-expansion with L1 smoothness (small crops only)
ndisp: 32
cost: {name: census, window: 5, aggregate: 3}
optimise: {name: graphcut, lam: 20, smoothness: l1, cycles: 2}
refine:
  - {name: median, size: 3}
