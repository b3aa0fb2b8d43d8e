description: learned Luo cost (shipped luo9 weights, 64 channels, -log softmax, 3x3 mean) + the census-sgm SGM and refinement (dense)
ndisp: 64
# the same SGM penalties as census-sgm (P1 8, P2 32); the cost's scale calibrates it to them.
# scale 0.5 and aggregate 3 were chosen on rendered validation pairs (not the dev set).
cost: {name: luo, preset: luo9, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 8, p2: 32, paths: 8, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
