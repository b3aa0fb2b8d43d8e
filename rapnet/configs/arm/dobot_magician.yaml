# The course arm: a Dobot Magician class 4-DOF arm (base, rear arm, forearm, wrist servo).
# Lengths in millimetres, angles in degrees, speeds in degrees per second (read by
# rapnet.arm.kinematics.load_arm, which converts to metres and radians).
#
# Geometry: the base turns about the vertical axis through the base frame's origin (on the
# table, z up). The rear arm hinges at the shoulder, shoulder_height_mm above the table;
# its angle is measured from the vertical (0 = upright, positive leans forward). The
# forearm's angle is measured from the horizontal (0 = level, positive points down); the
# parallelogram keeps the tool flange vertical whatever the two arm angles are.
name: dobot_magician
rear_arm_mm: 135.0
forearm_mm: 147.0
shoulder_height_mm: 138.0        # 131-139 mm in public models of the Magician
joints:                          # [min, max] degrees, speed degrees per second
  base:     {range: [-120.0, 120.0], speed: 320.0}
  rear_arm: {range: [-5.0, 90.0],    speed: 320.0}
  forearm:  {range: [-15.0, 90.0],   speed: 320.0}
  wrist:    {range: [-140.0, 140.0], speed: 480.0}
# The real arm also bounds the forearm against the rear arm: [min, max] of (forearm - rear
# arm) in degrees. Measure it on your arm (drive each joint to its stop); null = no coupled limit.
forearm_minus_rear_arm: null
# Tool points: forward = radial offset of the tool point from the forearm's end (Dobot's
# demos set 59.7 mm for the suction cup), down = how far the tool point hangs below it.
# marker_mm: centre of the hand-eye marker (a matt magenta sphere of marker_diameter_mm, seen
# by the cameras from above; `rapnet arm handeye --sim`) in the tool frame: x radial at zero
# wrist, z up, from the tool point. Here it sits on top of the wrist servo, on the wrist axis,
# so the wrist angle does not move it. Measure both on your tool.
tools:
  suction: {forward_mm: 59.7, down_mm: 70.0, marker_mm: [0.0, 0.0, 74.5], marker_diameter_mm: 9.0}
  gripper: {forward_mm: 59.7, down_mm: 70.0, marker_mm: [0.0, 0.0, 74.5], marker_diameter_mm: 9.0}
default_tool: suction
home_deg: [0.0, 30.0, 30.0, 0.0]   # base, rear arm, forearm, wrist
