description: census 7x7 + 8-path SGM (P2 adapted to the image gradient), subpixel, LR check, median, left-border fill, background hole filling (dense)
ndisp: 64
cost: {name: census, window: 7}
# penalties in Hamming bits; P2 / (1 + |dI| / 20) lets disparity jump across grey-level edges
optimise: {name: sgm, p1: 8, p2: 32, paths: 8, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
