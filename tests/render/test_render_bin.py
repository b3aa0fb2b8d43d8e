"""Bricks have Lego's dimensions and settle inside the tray."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from rapnet.render.bin import BRICK_H_M, LEGO_PALETTE, STUD_D_M, STUD_H_M, brick_dims, build_bin, settle
from rapnet.render.config import BinConfig
from rapnet.render.rig import RenderRig
from rapnet.render.sample import sample_rng
from rapnet.render.scene import SceneBuilder

RIG = RenderRig(160, 120, 80.0 / np.tan(np.radians(35.0)), 0.06)


@pytest.mark.parametrize("size,studs,length", [("1x2", (2, 1), 0.0158), ("2x4", (4, 2), 0.0318), ("6x2", (6, 2), 0.0478)])
def test_brick_dimensions(size, studs, length):
    nx, ny, full = brick_dims(size)
    assert (nx, ny) == studs
    assert full[0] == pytest.approx(length) and full[1] == pytest.approx(ny * 0.008 - 0.0002)
    assert full[2] == pytest.approx(0.0096) and BRICK_H_M == 0.0096
    assert (STUD_D_M, STUD_H_M) == (0.0048, 0.0017)


def test_bricks_settle_in_the_tray():
    b = SceneBuilder(sample_rng(1, 0), RIG, tex_size=32)
    choices = build_bin(b, BinConfig(bricks=(30, 30), distractors=(0, 0)))
    model, data, _ = b.compile()
    info = settle(model, data, 250)
    L, W = choices["tray"]["inner_length_m"], choices["tray"]["inner_width_m"]
    bricks = [i for i in b.instances if i.cls.startswith("brick_")]
    assert len(bricks) == 30
    for inst in bricks:
        nx, ny = inst.info["studs_xy"]
        assert inst.cls == f"brick_{ny}x{nx}" and inst.colour in LEGO_PALETTE
        assert inst.info["n_geoms"] == 1 + nx * ny  # body + studs
        bid = model.body(f"b{inst.id}").id
        x, y, z = data.xpos[bid]
        assert abs(x) < L / 2 and abs(y) < W / 2  # inside the walls
        assert 0.006 < z < 0.006 + 0.1  # above the tray floor, not flying away
    assert info["steps"] == 250
