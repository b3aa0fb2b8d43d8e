description: the ROI tracking preset with the shipped luo9c model (the slim tower on a 3x3 soft census of its input, a 7-pixel window) - luo9s-onnx-roi's chain (4-path SGM, LR check in the box)
ndisp: 64
# everything as luo9s-onnx-roi except the model (rapnet/weights/luo9c.onnx; rapnet/weights/MODEL_CARD.md)
cost: {name: luo-onnx, preset: luo9c, output: neg_log_softmax, scale: 0.5, aggregate: 3}
optimise: {name: sgm, p1: 4, p2: 32, paths: 4, p2_gamma: 10}
refine:
  - {name: subpixel, method: parabola}
  - {name: lr_check, max_diff: 1, roi_margin: false}
  - {name: median, size: 3}
  - {name: border_fill, tolerance: 1}   # left band x < d_max: carry the interior disparity
  - {name: fill_holes, method: background}
