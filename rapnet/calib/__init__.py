"""Calibration of a stereo rig and the rectification front end.

* :mod:`~rapnet.calib.corners`: boards and checkerboard corner detection (subpixel).
* :mod:`~rapnet.calib.calibrate`: mono and stereo calibration, outlier views.
* :mod:`~rapnet.calib.report`: per-view errors, coverage, epipolar error; table/JSON/picture.
* :mod:`~rapnet.calib.rectify`: maps from OpenCV once; cv2 and kornia rectifiers.
* :mod:`~rapnet.calib.photometric`: gain/offset or histogram matching between the cameras.
* :mod:`~rapnet.calib.planner`: baseline vs depth resolution.
* :mod:`~rapnet.calib.synthetic`: rendered checkerboard views of a known rig (tests).

torch and kornia are imported only when a :class:`KorniaRectifier` is built. The two
rectifiers are timed by ``python -m rapnet.bench.rectify``.
"""

from rapnet.calib.calibrate import (CalibrationOptions, StereoResult, ViewDetections, calibrate_mono,
                                    calibrate_stereo, detect_views, flag_outliers, read_views)
from rapnet.calib.corners import Board, detect_corners
from rapnet.calib.photometric import (PhotometricCorrection, fit_from_board_views, fit_gain_offset,
                                      fit_histogram, load_photometric, save_photometric)
from rapnet.calib.planner import PlanRow, depth_step, format_plan, plan_rig, plot_plan
from rapnet.calib.rectify import (CvRectifier, KorniaRectifier, RectificationMaps, epipolar_rms,
                                  rectified_calibration, rectify_points, stereo_rectify)
from rapnet.calib.report import CalibrationReport, build_report, coverage, plot_report, save_report_json

__all__ = [
    "CalibrationOptions", "StereoResult", "ViewDetections", "calibrate_mono", "calibrate_stereo",
    "detect_views", "flag_outliers", "read_views",
    "Board", "detect_corners",
    "PhotometricCorrection", "fit_from_board_views", "fit_gain_offset", "fit_histogram",
    "load_photometric", "save_photometric",
    "PlanRow", "depth_step", "format_plan", "plan_rig", "plot_plan",
    "CvRectifier", "KorniaRectifier", "RectificationMaps", "epipolar_rms", "rectified_calibration",
    "rectify_points", "stereo_rectify",
    "CalibrationReport", "build_report", "coverage", "plot_report", "save_report_json",
]
