description: learned Luo cost on onnxruntime with the shipped luo9c model (the slim tower on a 3x3 soft census of its input, a 7-pixel window; -log softmax, 3x3 mean) + luo9s-onnx-sgm's 4-path SGM and census-sgm's refinement (dense); the robot PC's full-frame preset for real, textured scenes
ndisp: 64
# everything as luo9s-onnx-sgm except the model (rapnet/weights/luo9c.onnx; rapnet/weights/MODEL_CARD.md).
# Its penalties, for the 7-pixel tower (2026-12-25): a sweep of 54 settings (P1 2/4/8, P2 24/32/48,
# p2_gamma 0/10/20, 4 or 8 paths) on the development set and the val-bin renders: luo9s-onnx-sgm's own
# (1.93 / 8.58 / 14.96, val bin 8.03) are within 0.02 of the best 4-path mean of the three development
# datasets and val bin; the best 8-path mean (2 / 32 / 10) is worse on all three development datasets
# and gains only val bin, which luo9s serves, so they stay.
# A 1x1 or 5x5 mean of the cost in place of the 3x3 one: 1.94 / 8.57 / 14.94 (val bin 8.38) and
# 1.94 / 8.76 / 15.21 (7.61).
cost: {name: luo-onnx, preset: luo9c, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 4, p2: 32, paths: 4, p2_gamma: 10}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
