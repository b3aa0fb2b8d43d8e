# The bin scene without camera effects (no noise, blur or JPEG): the bundled scene
# rapnet/data/bin_scene is `rapnet render --family bin --scene <this> --seed 4 --count 1 --lean --out DIR` (the folder DIR).
family: bin
sensor:
  exposure: [1.0, 1.0]
  camera_gain_spread: 0.0
  white_balance_spread: 0.0
  camera_wb_spread: 0.0
  gamma: [1.0, 1.0]
  blur_p: 0.0
  noise_read: [0.0, 0.0]
  noise_shot: [0.0, 0.0]
  jpeg_p: 0.0
