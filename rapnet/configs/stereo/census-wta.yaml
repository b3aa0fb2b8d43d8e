description: census 7x7 summed over 5x5, winner-take-all, subpixel, LR check
ndisp: 64
cost: {name: census, window: 7, aggregate: 5}
optimise: {name: wta}
refine:
  - {name: subpixel, method: equiangular}
  - {name: lr_check, max_diff: 1}
