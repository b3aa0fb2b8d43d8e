description: lever - luo9c-onnx-sgm with a 1x1 mean of the cost
ndisp: 64
# everything as luo9s-onnx-sgm except the model (rapnet/weights/luo9c.onnx; rapnet/weights/MODEL_CARD.md).
# Its penalties: a sweep of 27 settings (P1 2/4/8, P2 24/32/48, p2_gamma 0/10/20) on the development set
# and the val-bin renders: luo9s-onnx-sgm's own (2.17 / 8.95 / 15.52, val bin 7.68) were within 0.5 of
# each dataset's best setting and within 0.1 of the best mean of the three development datasets
# (2 / 24 / 10, which costs val bin 1.8 points), so they stay.
cost: {name: luo-onnx, preset: luo9c, output: neg_log_softmax, scale: 0.5, aggregate: 1}
optimise: {name: sgm, p1: 4, p2: 32, paths: 4, p2_gamma: 10}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
