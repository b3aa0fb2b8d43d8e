# FlyingThings-like: textured primitives and convex meshes at log-uniform depths in front
# of a large tilted textured background. Depths in metres (0.17 m = 161 px at 640x480).
family: flying
objects: [8, 24]
depth_m: [0.17, 3.0]
background_depth_m: [2.5, 8.0]
background_tilt_deg: [0.0, 35.0]
size_fraction: [0.04, 0.35]      # object size / width of the view at its depth
weak_texture_p: 0.12             # objects with near-uniform paint
