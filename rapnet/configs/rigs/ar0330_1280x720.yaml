%YAML 1.2
---
# Course rig: two AR0330 cameras, 70 deg horizontal FOV, 1280x720, 6 cm baseline;
# ideal rectified (square pixels, principal point at the image centre, no distortion).
# T in metres, K in pixels (OpenCV convention: pixel centres at integers).
image_width: 1280
image_height: 720
K1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 914.01472431495336, 0., 639.5, 0., 914.01472431495336, 359.5,
       0., 0., 1. ]
D1: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
K2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 914.01472431495336, 0., 639.5, 0., 914.01472431495336, 359.5,
       0., 0., 1. ]
D2: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -0.059999999999999998, 0., 0. ]
R1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
R2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
P1: !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [ 914.01472431495336, 0., 639.5, 0., 0., 914.01472431495336,
       359.5, 0., 0., 0., 1., 0. ]
P2: !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [ 914.01472431495336, 0., 639.5, -54.840883458897203, 0.,
       914.01472431495336, 359.5, 0., 0., 0., 1., 0. ]
Q: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ 1., 0., 0., -639.5, 0., 1., 0., -359.5, 0., 0., 0.,
       914.01472431495336, 0., 0., 16.666666666666668, 0. ]
