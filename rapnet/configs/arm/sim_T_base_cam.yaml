# Pose of the simulated fixed mount's left rectified camera (OpenCV: x right, y down,
# z forward) in the robot base frame, metres. Written by rapnet.sim.SimCell.write_calibration
# (python -m rapnet.sim --write-calibration DIR); tests check it against the world.
T: [
    [ 0.000000000, -0.978147601,  0.207911691,  0.154228507],
    [-1.000000000,  0.000000000,  0.000000000,  0.000000000],
    [ 0.000000000, -0.207911691, -0.978147601,  0.386000000],
    [ 0.000000000,  0.000000000,  0.000000000,  1.000000000]]
