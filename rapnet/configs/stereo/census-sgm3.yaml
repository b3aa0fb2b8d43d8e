description: census 7x7 + 3-path SGM in one sweep (horizontal both ways, vertical from the top, as OpenCV's 3-way SGBM), the fast census preset
ndisp: 64
cost: {name: census, window: 7}
# penalties in Hamming bits; P2 / (1 + |dI| / 20) lets disparity jump across grey-level edges
optimise: {name: sgm, p1: 8, p2: 32, paths: 3, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
