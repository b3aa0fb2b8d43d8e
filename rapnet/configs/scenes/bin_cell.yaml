# The simulated work cell's bin (rapnet.sim): the robot's fixed camera mount (38 cm above
# the tray floor, 12 degrees tilt) looking from the arm's side, image up = world +x (away
# from the arm), so the tray's long side (world y) runs along the image width. The tray's
# inner size is taken from the cell config (configs/arm/cell.yaml); the ranges below are
# overridden by it. Lengths in metres, angles in degrees.
family: bin
tray_length_m: [0.15, 0.15]      # replaced by cell.yaml tray_inner_mm[0] (along world/base x)
tray_width_m: [0.22, 0.22]       # replaced by cell.yaml tray_inner_mm[1] (along world/base y)
tray_wall_m: [0.03, 0.03]
tray_texture_p: 0.0             # a plain tray, as a robot cell has
camera_height_m: [0.38, 0.38]
camera_tilt_deg: [12.0, 12.0]
camera_yaw_deg: [0.0, 0.0]
target_jitter_m: 0.0
bricks: [8, 8]
brick_sizes: [1x2, 1x4, 2x2, 2x4, 2x6]
distractors: [0, 0]
physics_steps: 400               # 1.6 s of settling at 4 ms
physics_timestep_s: 0.004
view_margin_px: 2.0
view_tries: 1
# One camera setting per cell (a real camera's fixed exposure and white balance), with
# fresh sensor noise in every frame.
sensor:
  exposure: [0.95, 1.05]
  camera_gain_spread: 0.02
  white_balance_spread: 0.03
  camera_wb_spread: 0.01
  gamma: [0.95, 1.05]
  blur_p: 0.0
  noise_read: [1.0, 1.0]
  noise_shot: [0.2, 0.2]
  jpeg_p: 0.0
  supersample_p: 0.0
