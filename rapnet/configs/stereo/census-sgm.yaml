description: census 5x5 + 8-path SGM, subpixel, LR check, median, background hole filling (dense)
ndisp: 64
cost: {name: census, window: 5}
optimise: {name: sgm, p1: 8, p2: 32, paths: 8}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: fill_holes, method: background}
