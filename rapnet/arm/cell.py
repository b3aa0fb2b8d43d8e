"""The work cell: tray, sorting bins, transfer heights and camera mount, read from
``configs/arm/cell.yaml`` (millimetres, degrees) into metres and radians."""

from __future__ import annotations

import fnmatch
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from rapnet.arm.kinematics import ArmModel, load_arm
from rapnet.config_build import config_errors
from rapnet.errors import ConfigError
from rapnet.io.transform import load_transform
from rapnet.io.yamlfile import read_yaml_mapping

__all__ = ["Bin", "Cell", "load_cell", "default_cell_path", "load_transform"]

_CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "arm"


@dataclass(frozen=True)
class Bin:
    """A sorting bin: its floor centre (3,) in the base frame, inner size (2,), metres,
    and the class patterns it takes."""

    name: str
    centre: np.ndarray
    inner: np.ndarray
    classes: tuple[str, ...]

    def accepts(self, label: str) -> bool:
        return any(fnmatch.fnmatchcase(label, pat) for pat in self.classes)


@dataclass(frozen=True)
class Cell:
    arm: ArmModel
    tray_centre: np.ndarray          # (3,) base frame, metres (tray floor centre)
    tray_inner: np.ndarray           # (2,) along base x, y
    bins: tuple[Bin, ...]
    safe_height: float
    approach: float
    place_height: float
    camera_mount: str                # 'fixed' or 'on_arm'
    T_base_cam: Optional[np.ndarray]
    T_tool_cam: Optional[np.ndarray]
    view_pose: np.ndarray            # (4,) joint angles, radians
    path: Optional[Path] = None

    def bin_for(self, label: str) -> Bin:
        """The first bin whose patterns match ``label`` ('colour/size')."""
        for b in self.bins:
            if b.accepts(label):
                return b
        raise ConfigError(f"no bin of the cell takes class {label!r}; add a catch-all bin with classes ['*']")


def default_cell_path() -> Path:
    return _CONFIGS / "cell.yaml"


def _vec(raw, n: int, where: str) -> np.ndarray:
    v = np.asarray(raw, dtype=np.float64) if isinstance(raw, list) else None
    if v is None or v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{where}: expected {n} numbers, got {raw!r}")
    return v


def load_cell(path: str | os.PathLike | None = None) -> Cell:
    """Read a cell config; the arm config it names is read relative to it.

    Raises:
        ConfigError: missing file or keys, bad values, an unknown camera mount.
    """
    p = Path(path) if path is not None else default_cell_path()
    if not p.is_file():
        raise ConfigError(f"cell config {p} not found")
    raw = read_yaml_mapping(p, ConfigError, "a cell config mapping")
    allowed = {"arm", "tray_centre_mm", "tray_inner_mm", "bins", "safe_height_mm", "approach_mm", "place_height_mm",
               "camera_mount", "T_base_cam", "T_tool_cam", "view_pose_deg"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ConfigError(f"{p}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
    with config_errors(str(p)):
        arm_path = Path(str(raw["arm"]))
        arm = load_arm(arm_path if arm_path.is_absolute() else p.parent / arm_path)
        bins = []
        for k, b in enumerate(raw["bins"]):
            if not isinstance(b, dict) or set(b) != {"name", "centre_mm", "inner_mm", "classes"}:
                raise ConfigError(f"{p}: bins[{k}] needs exactly name, centre_mm, inner_mm, classes")
            bins.append(Bin(str(b["name"]), _vec(b["centre_mm"], 3, f"{p}: bins[{k}].centre_mm") / 1000,
                            _vec(b["inner_mm"], 2, f"{p}: bins[{k}].inner_mm") / 1000, tuple(map(str, b["classes"]))))
        mount = str(raw.get("camera_mount", "fixed"))
        if mount not in ("fixed", "on_arm"):
            raise ConfigError(f"{p}: camera_mount must be 'fixed' or 'on_arm', got {mount!r}")

        def transform(key):
            v = raw.get(key)
            if v is None:
                return None
            q = Path(str(v))
            return load_transform(q if q.is_absolute() else p.parent / q)

        heights = {k: float(raw[k]) / 1000 for k in ("safe_height_mm", "approach_mm", "place_height_mm")}
        if not all(math.isfinite(v) and v > 0 for v in heights.values()):
            raise ConfigError(f"{p}: heights must be > 0 mm, got {heights}")
        return Cell(arm=arm, tray_centre=_vec(raw["tray_centre_mm"], 3, f"{p}: tray_centre_mm") / 1000,
                    tray_inner=_vec(raw["tray_inner_mm"], 2, f"{p}: tray_inner_mm") / 1000, bins=tuple(bins),
                    safe_height=heights["safe_height_mm"], approach=heights["approach_mm"],
                    place_height=heights["place_height_mm"], camera_mount=mount,
                    T_base_cam=transform("T_base_cam"), T_tool_cam=transform("T_tool_cam"),
                    view_pose=np.radians(_vec(raw["view_pose_deg"], 4, f"{p}: view_pose_deg")), path=p)
