# Indoor-like rooms: large slanted planes (floor, walls, table tops, shelves, boxes,
# leaning boards), weakly textured and specular surfaces, clutter on them.
family: rooms
room_size_m: [2.5, 7.0]
room_height_m: [2.3, 3.0]
camera_height_m: [0.25, 1.6]
camera_pitch_deg: [-5.0, 50.0]   # downwards positive
tables: [0, 2]
shelves: [0, 2]
boxes: [0, 5]
boards: [0, 3]                   # thin boards leaning at 10-70 deg
clutter: [3, 15]
near_surface_p: 0.6              # a table top just below and in front of the camera
near_object_p: 0.35              # an object 0.16-0.4 m from the lens (disparity up to ~170 px)
weak_texture_p: 0.5
specular_p: 0.4
