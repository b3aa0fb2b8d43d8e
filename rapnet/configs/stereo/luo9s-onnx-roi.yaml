description: the ROI tracking preset with the slim shipped luo9s model - luo-onnx-roi's chain (4-path SGM, LR check in the box) with a quarter of luo9n's tower work
ndisp: 64
# everything as luo-onnx-roi except the model (rapnet/weights/luo9s.onnx; rapnet/weights/MODEL_CARD.md)
cost: {name: luo-onnx, preset: luo9s, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 8, p2: 32, paths: 4, p2_gamma: 20}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1, roi_margin: false}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
