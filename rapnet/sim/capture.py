"""Labelled captures of the simulated cell, as sample folders the perception tools read.

:func:`write_cell_samples` writes one capture of the simulated cell per seed (``seed`` ..
``seed + count - 1``) as a folder ``rapnet perception fit --data`` reads, as it reads rendered
bin samples (:func:`rapnet.perception.truth.load_rendered_scene`), so the colour classifier can
learn the bricks under a cell's own tray, lamps and sensor: a team that changes the simulated
cell to match its own fits there. Fit on them beside the renders: the shipped classifier, learnt
from 600 renders of random trays and lights, names the default cell's bricks better than one
learnt from 300 of its captures (README, 2026-12-24). A sample holds:

- ``left.png``, ``right.png``: the rectified pair, as :meth:`SimCell.capture` gives it;
- ``masks.png``: the instance id of every pixel of the left view (uint16; 0 = none);
- ``objects.json``: the bricks in the tray, in the left camera frame (``R_cam``, ``t_cam_m``,
  ``size_m``, ``class``, ``colour``), and the tray's up axis as a ``tray`` object;
- ``meta.json``: the rig (as rendered samples give it, :meth:`RenderRig.summary`), the seed and the cell.

``rig.yaml`` and ``T_base_cam.yaml`` (:meth:`SimCell.write_calibration`) lie beside the samples,
so ``perception fit --located`` finds the rig. Each sample is written to a hidden folder and
renamed into place whole; a run that stops is resumed by running it again (samples already
written are kept).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["cell_objects", "write_cell_samples"]


def cell_objects(sim) -> tuple[list[dict], dict[int, np.ndarray]]:
    """The bricks in the tray of ``sim`` (a :class:`~rapnet.sim.SimCell`) as rendered samples
    describe their objects (left camera frame, metres), with the tray's up axis (base z) as a
    ``tray`` object first; and each brick's true top centre in the base frame (id -> (3,))."""
    T_cam_base = np.linalg.inv(sim.T_base_cam)
    objects = [{"id": 0, "class": "tray", "colour": "none", "R_cam": T_cam_base[:3, :3].tolist(),
                "t_cam_m": T_cam_base[:3, 3].tolist(), "size_m": [0.0, 0.0, 0.0]}]
    tops = {}
    for o in sim.truth():
        if o.size is None or o.region != "tray":
            continue
        T = T_cam_base @ o.T_base_obj
        objects.append({"id": o.id, "class": o.cls, "colour": o.colour, "R_cam": T[:3, :3].tolist(),
                        "t_cam_m": T[:3, 3].tolist(), "size_m": np.asarray(o.dims_m).tolist()})
        tops[o.id] = np.asarray(o.top, np.float64)
    return objects, tops


def _write_one(out: Path, name: str, sim, seed: int, cell_name: str) -> Path:
    from rapnet.io import atomic_folder
    from rapnet.render.writer import write_png

    pair = sim.capture()
    masks = sim.truth_views().masks
    objects, _ = cell_objects(sim)
    meta = {"dataset": "sim cell capture", "seed": seed, "cell": cell_name, "rig": sim.rig.summary(),
            "bricks": len(objects) - 1}
    final = out / name
    with atomic_folder(final, out / f".{name}.tmp") as tmp:
        write_png(tmp / "left.png", pair.left)
        write_png(tmp / "right.png", pair.right)
        write_png(tmp / "masks.png", masks.astype(np.uint16))
        (tmp / "objects.json").write_text(json.dumps(objects, indent=1))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
    return final


def write_cell_samples(out, seed: int = 0, count: int = 10, cell=None, progress: bool = True) -> list[Path]:
    """One labelled capture of each simulated cell ``seed`` .. ``seed + count - 1`` in ``out``
    (see the module docstring); returns the sample folders. ``cell``: a cell config path or
    :class:`~rapnet.arm.cell.Cell` (default: the simulated cell)."""
    from tqdm import tqdm

    from rapnet.errors import ConfigError
    from rapnet.render.writer import sample_name
    from rapnet.sim import SimCell

    if count < 1:
        raise ConfigError(f"--count: expected at least 1 capture, got {count}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: a file, not a folder; name a folder to write the captures into")
    out.mkdir(parents=True, exist_ok=True)
    cell_name = "default" if cell is None else (str(cell) if isinstance(cell, (str, os.PathLike)) else "given")
    dirs, calibrated = [], (out / "rig.yaml").is_file()
    for i in tqdm(range(count), desc="cell captures", unit="capture", disable=not progress):
        name = sample_name(i)
        if (out / name / "meta.json").is_file():
            done = json.loads((out / name / "meta.json").read_text())
            if done.get("seed") != seed + i:
                raise ConfigError(f"{out / name} holds the capture of seed {done.get('seed')}, not {seed + i}: "
                                  "write these seeds into another folder")
            dirs.append(out / name)
            continue
        with SimCell(cell, seed=seed + i) as sim:
            if not calibrated:
                sim.write_calibration(out)
                calibrated = True
            dirs.append(_write_one(out, name, sim, seed + i, cell_name))
    return dirs

