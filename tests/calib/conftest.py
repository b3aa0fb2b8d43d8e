"""Synthetic checkerboard views of a known rig, rendered once per test session."""

from __future__ import annotations

import pytest

from rapnet.calib.calibrate import calibrate_stereo, detect_views
from rapnet.calib.corners import Board
from rapnet.calib.synthetic import SyntheticRig, render_stereo_views


@pytest.fixture(scope="session")
def rig() -> SyntheticRig:
    # The right camera is darker and offset, for the photometric tests.
    return SyntheticRig.default(320, 240, baseline_m=0.06, gain2=0.8, offset2=12.0)


@pytest.fixture(scope="session")
def board() -> Board:
    return Board(9, 6, 0.02)


@pytest.fixture(scope="session")
def views(rig, board):
    return render_stereo_views(rig, board, 10, seed=1, z_range=(0.25, 0.5))


@pytest.fixture(scope="session")
def detections(views, board):
    return detect_views(views.left, views.right, board)


@pytest.fixture(scope="session")
def result(detections, board):
    return calibrate_stereo(detections, board)
