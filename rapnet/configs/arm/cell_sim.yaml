# The simulated work cell (rapnet.sim): cell.yaml with the simulated mount's T_base_cam.
# Keep the rest identical to cell.yaml (a test checks it).
# Millimetres and degrees. Positions are in the robot base frame (x forward, y left,
# z up, origin on the table under the base axis) unless they say otherwise.
arm: dobot_magician.yaml
# The tray (inner size) whose centre lies tray_centre_mm in the base frame, long side along
# the base y axis. The simulated cell builds this tray; a real cell measures its own.
tray_centre_mm: [235.0, 0.0, 0.0]
tray_inner_mm: [150.0, 220.0]          # along base x, along base y
# Sorting bins: a brick goes to the first bin whose classes match its class
# ('colour/size'; fnmatch patterns, '*' matches anything).
bins:
  - {name: small,  centre_mm: [0.0, 215.0, 0.0],    inner_mm: [70.0, 70.0], classes: ["*/1x2", "*/2x2"]}
  - {name: long,   centre_mm: [0.0, -215.0, 0.0],   inner_mm: [70.0, 70.0], classes: ["*/1x4", "*/2x6"]}
  - {name: large,  centre_mm: [-75.0, 200.0, 0.0],  inner_mm: [70.0, 70.0], classes: ["*/2x4"]}
  - {name: reject, centre_mm: [-75.0, -200.0, 0.0], inner_mm: [70.0, 70.0], classes: ["*"]}
safe_height_mm: 90.0        # transfers happen at this tool height
approach_mm: 25.0           # above a brick's top face before the descent
place_height_mm: 60.0       # tool height when releasing over a bin
# Cameras: 'fixed' (T_base_cam from the file below, e.g. from `rapnet arm handeye`) or
# 'on_arm' (T_base_cam = T_base_tool(q) . T_tool_cam, looking from view_pose_deg).
camera_mount: fixed
T_base_cam: sim_T_base_cam.yaml   # the simulated fixed mount (rapnet.sim), from its world
T_tool_cam: null
view_pose_deg: [115.0, 0.0, 0.0, 0.0]    # base, rear arm, forearm, wrist: the arm out of the view
