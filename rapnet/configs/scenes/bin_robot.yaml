# The robot's fixed mount: the rig 38 cm above the tray floor, tilted 12 degrees, image
# up along the tray's short side (world +y); only the tray and its contents vary.
# Use for rendering test views of one installation (perception, the simulated arm).
family: bin
camera_height_m: [0.38, 0.38]
camera_tilt_deg: [12.0, 12.0]
camera_yaw_deg: [90.0, 90.0]
target_jitter_m: 0.0
tray_length_m: [0.24, 0.24]
tray_width_m: [0.16, 0.16]
tray_texture_p: 0.0             # a robot's tray is plain (one plastic colour); renders of bin.yaml keep 0.5
