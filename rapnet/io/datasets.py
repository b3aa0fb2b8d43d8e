"""Dataset readers that all yield :class:`StereoSample`.

Layouts:

* **rapnet** (the layout of ``shared/data/stereo`` and of ``rapnet render``):
  ``<scene>/left.png, right.png, gt.pfm`` (+inf unknown), optional ``nonocc.png``
  (255 = valid and not occluded), ``meta.json`` with ``ndisp``.
* **MiddEval3**: ``<scene>/im0.png, im1.png, disp0GT.pfm, mask0nocc.png, calib.txt``.
* **KITTI 2012/2015 training**: ``image_0|image_2/NNNNNN_10.png``, ``image_1|image_3``,
  ``disp_occ|disp_occ_0/`` and ``disp_noc|disp_noc_0/`` (16-bit PNG).

``open_dataset(path)`` picks the layout; a path may be one scene or a folder of scenes.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from rapnet.errors import DatasetError
from rapnet.io.atomic import atomic_write_text
from rapnet.io.images import read_disparity, read_disparity_png, read_image, write_disparity, write_image

__all__ = ["StereoSample", "open_dataset", "read_scene", "write_scene", "iter_scenes", "dataset_name"]


@dataclass
class StereoSample:
    """One stereo pair with ground truth.

    Attributes:
        left, right: uint8 images (H, W, 3) BGR or (H, W).
        gt: float32 (H, W) left disparity, NaN = unknown; None if the set has none.
        nonocc: bool (H, W), True = valid and visible in both views; None if unknown.
        ndisp: number of disparities to search (from the dataset's metadata).
        name, dataset: scene and dataset names.
        meta: the scene's metadata as read.
    """

    left: np.ndarray
    right: np.ndarray
    gt: Optional[np.ndarray]
    nonocc: Optional[np.ndarray]
    ndisp: int
    name: str
    dataset: str
    meta: dict = field(default_factory=dict)


def _is_rapnet_scene(p: Path) -> bool:
    return (p / "left.png").is_file() and (p / "right.png").is_file()


def _is_middeval3_scene(p: Path) -> bool:
    return (p / "im0.png").is_file() and (p / "im1.png").is_file()


def _kitti_dirs(p: Path) -> Optional[tuple[str, str, str, str]]:
    for left, right, occ, noc in (
        ("image_2", "image_3", "disp_occ_0", "disp_noc_0"),  # KITTI 2015
        ("colored_0", "colored_1", "disp_occ", "disp_noc"),  # KITTI 2012 colour
        ("image_0", "image_1", "disp_occ", "disp_noc"),  # KITTI 2012 grey
    ):
        if (p / left).is_dir() and (p / right).is_dir():
            return left, right, occ, noc
    return None


def dataset_name(path: str | os.PathLike) -> str:
    """The dataset a path belongs to: its own name for a folder of scenes, its parent's for one scene."""
    p = Path(path).resolve()
    if _is_rapnet_scene(p) or _is_middeval3_scene(p):
        return p.parent.name
    return p.name


def read_scene(path: str | os.PathLike, dataset: str | None = None) -> StereoSample:
    """Read one scene folder (rapnet or MiddEval3 layout)."""
    p = Path(path)
    dataset = dataset or p.resolve().parent.name
    if _is_rapnet_scene(p):
        return _read_rapnet(p, dataset)
    if _is_middeval3_scene(p):
        return _read_middeval3(p, dataset)
    raise DatasetError(
        f"{p}: not a scene folder (expected left.png + right.png, or im0.png + im1.png)"
    )


def write_scene(
    path: str | os.PathLike,
    left: np.ndarray,
    right: np.ndarray,
    gt: np.ndarray,
    nonocc: Optional[np.ndarray],
    meta: dict,
) -> Path:
    """Write one scene in the rapnet layout that :func:`read_scene` reads; returns its folder.

    Args:
        left, right: the views (uint8 images).
        gt: float32 (H, W) left disparity, NaN = unknown (stored in gt.pfm).
        nonocc: optional bool (H, W), True = visible in both views (nonocc.png, 255).
        meta: metadata for meta.json; should hold ``ndisp``.
    """
    scene = Path(path)
    scene.mkdir(parents=True, exist_ok=True)
    write_image(scene / "left.png", left)
    write_image(scene / "right.png", right)
    write_disparity(scene / "gt.pfm", gt)
    if nonocc is not None:
        write_image(scene / "nonocc.png", np.asarray(nonocc).astype(np.uint8) * 255)
    atomic_write_text(scene / "meta.json", json.dumps(meta))
    return scene


def _read_rapnet(p: Path, dataset: str) -> StereoSample:
    meta = {}
    if (p / "meta.json").is_file():
        try:
            meta = json.loads((p / "meta.json").read_text())
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{p / 'meta.json'}: invalid JSON ({exc})") from exc
    left, right = read_image(p / "left.png"), read_image(p / "right.png")
    gt = read_disparity(p / "gt.pfm") if (p / "gt.pfm").is_file() else None
    nonocc = None
    if (p / "nonocc.png").is_file():
        nonocc = read_image(p / "nonocc.png", gray=True) > 127
    ndisp = int(meta.get("ndisp") or _guess_ndisp(gt, left.shape[1]))
    return StereoSample(left, right, gt, nonocc, ndisp, p.name, dataset, meta)


def _guess_ndisp(gt: Optional[np.ndarray], width: int) -> int:
    if gt is not None and np.isfinite(gt).any():
        return int(np.ceil(np.nanmax(gt) * 1.1 / 16) * 16)
    return max(16, (width // 4) // 16 * 16)


def _read_middeval3(p: Path, dataset: str) -> StereoSample:
    calib = {}
    if (p / "calib.txt").is_file():
        for line in (p / "calib.txt").read_text().splitlines():
            if "=" in line:
                k, v = line.split("=", 1)
                calib[k.strip()] = v.strip()
    left, right = read_image(p / "im0.png"), read_image(p / "im1.png")
    gt = read_disparity(p / "disp0GT.pfm") if (p / "disp0GT.pfm").is_file() else None
    nonocc = None
    if (p / "mask0nocc.png").is_file():
        nonocc = read_image(p / "mask0nocc.png", gray=True) == 255
    ndisp = int(calib.get("ndisp", 0)) or _guess_ndisp(gt, left.shape[1])
    meta = {"calib": calib}
    if "baseline" in calib and "cam0" in calib:
        f = float(re.split(r"[\s\[\];]+", calib["cam0"].strip("[]"))[0])
        meta.update(focal_px=f, baseline_m=float(calib["baseline"]) / 1000.0)
    return StereoSample(left, right, gt, nonocc, ndisp, p.name, dataset, meta)


def _iter_kitti(p: Path, dirs: tuple[str, str, str, str], dataset: str) -> Iterator[StereoSample]:
    left_dir, right_dir, occ_dir, noc_dir = dirs
    frames = sorted(f for f in (p / left_dir).glob("*_10.png"))
    if not frames:
        raise DatasetError(f"{p / left_dir}: no KITTI frames (*_10.png)")
    for f in frames:
        left, right = read_image(f), read_image(p / right_dir / f.name)
        gt = read_disparity_png(p / occ_dir / f.name) if (p / occ_dir / f.name).is_file() else None
        nonocc = None
        if (p / noc_dir / f.name).is_file():
            nonocc = np.isfinite(read_disparity_png(p / noc_dir / f.name))
        yield StereoSample(left, right, gt, nonocc, 192, f.stem, dataset, {})


def iter_scenes(path: str | os.PathLike) -> Iterator[StereoSample]:
    """Yield every sample under ``path``: one scene, a folder of scenes, or a KITTI folder."""
    p = Path(path)
    if not p.is_dir():
        raise DatasetError(f"dataset folder not found: {p}")
    if _is_rapnet_scene(p) or _is_middeval3_scene(p):
        yield read_scene(p)
        return
    dirs = _kitti_dirs(p)
    if dirs is not None:
        yield from _iter_kitti(p, dirs, p.name)
        return
    scenes = sorted(c for c in p.iterdir() if c.is_dir() and (_is_rapnet_scene(c) or _is_middeval3_scene(c)))
    if not scenes:
        raise DatasetError(
            f"{p}: no scenes found (expected scene folders with left.png/right.png or "
            f"im0.png/im1.png, or a KITTI training folder)"
        )
    for s in scenes:
        yield read_scene(s, p.name)


def open_dataset(path: str | os.PathLike) -> list[StereoSample]:
    """All samples under ``path`` as a list (see :func:`iter_scenes`)."""
    return list(iter_scenes(path))
