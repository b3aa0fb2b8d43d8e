# A calibration checkerboard (9x6 inner corners, 25 mm squares) at random poses before
# the rig; with `rapnet render --family board --raw` each sample also holds distorted,
# misaligned views and their true calibration (raw_calib.yaml).
family: board
inner_corners: [9, 6]
square_m: 0.025
distance_m: [0.35, 1.0]
tilt_deg: [0.0, 45.0]
margin_px: 8.0
view_tries: 60
