# The robot's own scene: a tray of Lego-like bricks seen from above by the rig.
# Lengths in metres, angles in degrees; [low, high] ranges are drawn uniformly per sample.
family: bin
tray_length_m: [0.18, 0.26]
tray_width_m: [0.12, 0.17]
tray_wall_m: [0.025, 0.045]      # wall height above the tray floor
camera_height_m: [0.30, 0.45]    # left camera above the tray floor
camera_tilt_deg: [0.0, 20.0]     # optical axis from the vertical
camera_yaw_deg: [-180.0, 180.0]
target_jitter_m: 0.02            # look-at point around the tray centre
tray_texture_p: 0.5              # probability of a textured (not plain) tray
bricks: [5, 40]
brick_sizes: [1x2, 1x4, 2x2, 2x4, 2x6]
distractors: [0, 5]
physics_steps: 250               # 1 s of settling at 4 ms
physics_timestep_s: 0.004
view_margin_px: 2.0              # the whole tray must lie this far inside both views
view_tries: 40                   # camera draws before "tray out of view"
