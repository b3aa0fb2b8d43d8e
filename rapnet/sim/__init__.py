"""The simulated work cell: a MuJoCo bin of Lego bricks, the arm, the sorting bins and the
fixed stereo mount, driven through the same :class:`~rapnet.arm.driver.ArmDriver` as the
real arm (``make_driver("sim", arm, ...)``).

Frames and units: metres, radians, seconds. The BASE frame is the arm's (x forward, y left,
z up, origin on the table under the base axis); every pose the API returns is in it. The
WORLD frame (MuJoCo's, the dataset renderer's) has the tray centre on the table at its
origin; ``T_world_base`` is the translation by ``-cell.tray_centre``. Cameras: OpenCV
(x right, y down, z forward), ``T_base_cam`` is the left rectified camera.

API::

    from rapnet.sim import SimCell, HandoverPath
    from rapnet.arm.driver import make_driver

    sim = SimCell(cell=None, scene=None, rig=None, seed=0, bricks=None, tool=None,
                  handover=None, settle=True)
        # cell: Cell or cell config path (default configs/arm/cell_sim.yaml); scene: bin scene
        # config (default configs/scenes/bin_cell.yaml; tray size from the cell); rig:
        # RenderRig (default the bundled 640x480 rig; RenderRig.resized for small tests).
    sim.cell            # Cell the pick loop uses: the cell config's T_base_cam (e.g. calibrated by
                        #   `rapnet arm handeye --sim`), else the simulated mount's true one
    sim.rig             # RenderRig; sim.rig.calibration() is the rectified StereoCalibration
    sim.T_base_cam      # (4, 4) TRUE left camera in the base frame (scoring)
    sim.calibration_error()  # (deg, m): sim.cell.T_base_cam against the true mount
    sim.capture()       # StereoPair: left/right BGR uint8 (H, W, 3), rectified, calibration set
    sim.render_overview()  # BGR uint8 (H, W, 3) from a free camera beside the cell
    sim.sim_time        # simulated seconds
    sim.step(n)         # n physics steps of sim.timestep (0.004 s) with the arm where it is
    sim.write_calibration(dir)  # rig.yaml (OpenCV YAML) + T_base_cam.yaml ({T: 4x4})
    sim.close()         # frees the OpenGL context (or use `with SimCell(...) as sim:`)
    # scoring only -- never inside a pick loop:
    sim.truth()         # [TrueObject]: id, cls, colour, size '2x4', label 'colour/2x4', dims_m (3,),
                        #   T_base_obj (4, 4), position (3,), yaw, top (3,) (face centre a cup
                        #   lands on), upright, region ('tray' | bin name | 'held' | 'handover' | 'elsewhere')
    sim.truth_views()   # TruthViews: left_rgb, depth (H, W) m, masks uint16 ids, arm bool

    arm = make_driver("sim", sim.cell.arm, cell=sim)      # or make_driver("sim", arm, seed=..., bricks=...)
    arm.connect(); arm.move_to(p_base, yaw, linear=False, wait=True, yaw_period=None) -> q (4,)
    arm.move_joints(q, wait=True) -> q;  arm.joints() -> (4,);  arm.pose() -> (p (3,), yaw)
    arm.set_suction(on); arm.set_gripper(closed)
    arm.holding() -> Optional[int]  (the id of what the tool holds: the vacuum sensor)
    arm.vacuum() -> bool;  arm.alarms() -> [str];  arm.clear_alarms();  arm.emergency_stop()
    arm.advance(seconds); arm.wait(); arm.busy; arm.sim_time
    # moves queue; wait=False returns at once and the motion runs as simulated time passes
    # (advance/wait); an alarm (collision, e-stop) stops the arm and raises ArmAlarm.

Handover: ``SimCell(handover=HandoverPath(...))`` adds a brick that follows a scripted
sinusoid in the air over the tray (base frame, within reach) and is rendered like the rest;
the gripper closing (tool point within 12 mm of its centre) or suction (cup within 3 mm
of its body) takes it off the path; released, it falls.

Demo: ``python -m rapnet.sim --png left.png --overview cell.png [--handover]``.
"""

from rapnet.sim.cell import CONTACT_TOL_M, GRIP_TOL_M, SUCTION_TOL_M, SimCell, TruthViews
from rapnet.sim.truth import TrueObject
from rapnet.sim.world import HandoverPath, default_sim_cell_path

__all__ = ["SimCell", "TruthViews", "TrueObject", "HandoverPath", "default_sim_cell_path",
           "SUCTION_TOL_M", "GRIP_TOL_M", "CONTACT_TOL_M"]
