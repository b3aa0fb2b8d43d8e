description: census-sgm with 4 paths (horizontal and vertical only; about 20 % less time than 8 paths, a little more streaking)
ndisp: 64
cost: {name: census, window: 7}
optimise: {name: sgm, p1: 8, p2: 32, paths: 4, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
