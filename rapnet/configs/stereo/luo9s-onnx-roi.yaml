description: the ROI tracking preset with the slim shipped luo9s model - luo-onnx-roi's chain (4-path SGM, LR check in the box) with a quarter of luo9n's tower work
ndisp: 64
# everything as luo-onnx-roi except the model (rapnet/weights/luo9s.onnx; rapnet/weights/MODEL_CARD.md)
cost: {name: luo-onnx, preset: luo9s, output: neg_log_softmax, scale: 0.5, aggregate: 3}
# SGM penalties as luo9s-onnx-sgm's (chosen on the development set and rendered validation pairs);
# on the localisation suite's tuning renders (seeds 3611, 3612) and cells (3611-3620) they gave
# position 1.82 / 2.50 / 0.93 -> 1.68 / 2.17 / 0.90 mm and size accuracy 0.880 / 0.757 / 0.987 ->
# 0.874 / 0.799 / 1.000 against census-sgm's penalties (rapnet/weights/MODEL_CARD.md)
optimise: {name: sgm, p1: 4, p2: 32, paths: 4, p2_gamma: 10}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1, roi_margin: false}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
