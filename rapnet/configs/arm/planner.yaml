# Pick-and-place planning (read by rapnet.arm.planner.load_planner_config).
# Millimetres, seconds.
linear_step_mm: 5.0        # straight tool paths are checked (and timed) at this spacing
suction_dwell_s: 0.3       # wait after switching the suction cup on or off
speed_ratio: 1.0           # fraction of the joints' top speed the arm is driven at
height_tier_mm: 5.0        # bricks whose tops lie within one tier count as equally high
press_mm: 4.0              # the cup descends this far past the estimated top face, already sucking
