"""Scene-family configurations: frozen dataclasses loaded from YAML (configs/scenes/).

A scene file holds the family's keys and optionally a ``sensor:`` section
(:class:`~rapnet.render.sensor.SensorConfig`); unknown keys raise ConfigError. Ranges are
two-element lists ``[low, high]``; lengths in metres, angles in degrees (human units at
the edge; the generators convert).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path


from rapnet.config_build import build_dataclass
from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.errors import ConfigError
from rapnet.render.sensor import SensorConfig

__all__ = ["AcceptConfig", "BoardConfig", "BinConfig", "FlyingConfig", "RoomsConfig", "FAMILIES", "load_scene_config", "default_scene_path"]

BRICK_SIZES = ("1x2", "1x4", "2x2", "2x4", "2x6")


@dataclass(frozen=True)
class AcceptConfig:
    """When a drawn scene is kept; otherwise it is drawn again (up to ``tries`` times).

    Attributes:
        max_disparity_frac: the 99.5th percentile of disparity may be at most this
            fraction of the image width (a camera pressed against a surface sees 300-900 px).
        min_valid_fraction: pixels with a surface (finite depth) at least.
        max_warp_ratio: clean warp-check error of the ground truth / of zero disparity, at
            most (a view with no texture anywhere teaches nothing).
        min_mean_level: mean grey level of the clean left view at least (lit scenes).
        tries: scene draws per sample; the last is kept (and flagged) if none passes.
    """

    max_disparity_frac: float = 0.4
    min_valid_fraction: float = 0.9
    max_warp_ratio: float = 0.5
    min_mean_level: float = 8.0
    tries: int = 6

    def __post_init__(self) -> None:
        if not 0 < self.max_disparity_frac <= 1:
            raise ConfigError(f"accept.max_disparity_frac: expected (0, 1], got {self.max_disparity_frac}")
        if not 0 <= self.min_valid_fraction <= 1:
            raise ConfigError(f"accept.min_valid_fraction: expected [0, 1], got {self.min_valid_fraction}")
        if not 0 < self.max_warp_ratio <= 10:
            raise ConfigError(f"accept.max_warp_ratio: expected (0, 10], got {self.max_warp_ratio}")
        if not 0 <= self.min_mean_level < 255:
            raise ConfigError(f"accept.min_mean_level: expected [0, 255), got {self.min_mean_level}")
        if not 1 <= self.tries <= 100:
            raise ConfigError(f"accept.tries: expected 1..100, got {self.tries}")


def _range(name: str, v, lo: float = 0.0, hi: float = float("inf")) -> None:
    if len(v) != 2 or not (lo <= v[0] <= v[1] <= hi):
        raise ConfigError(f"{name}: expected [low, high] with {lo} <= low <= high <= {hi}, got {list(v)}")


@dataclass(frozen=True)
class BinConfig:
    """A tray of Lego-like bricks seen from above (the robot's own scene)."""

    tray_length_m: tuple[float, float] = (0.18, 0.26)
    tray_width_m: tuple[float, float] = (0.12, 0.17)
    tray_wall_m: tuple[float, float] = (0.025, 0.045)
    camera_height_m: tuple[float, float] = (0.30, 0.45)
    camera_tilt_deg: tuple[float, float] = (0.0, 20.0)
    camera_yaw_deg: tuple[float, float] = (-180.0, 180.0)
    target_jitter_m: float = 0.02
    tray_texture_p: float = 0.5
    bricks: tuple[int, int] = (5, 40)
    brick_sizes: tuple[str, ...] = BRICK_SIZES
    distractors: tuple[int, int] = (0, 5)
    physics_steps: int = 250
    physics_timestep_s: float = 0.004
    view_margin_px: float = 2.0
    view_tries: int = 40
    sensor: SensorConfig = field(default_factory=SensorConfig)
    accept: "AcceptConfig" = field(default_factory=lambda: AcceptConfig())

    def __post_init__(self) -> None:
        for n in ("tray_length_m", "tray_width_m", "tray_wall_m", "camera_height_m"):
            _range(n, getattr(self, n), 1e-3, 10.0)
        _range("camera_tilt_deg", self.camera_tilt_deg, 0.0, 80.0)
        _range("camera_yaw_deg", self.camera_yaw_deg, -360.0, 360.0)
        if not 0 <= self.tray_texture_p <= 1:
            raise ConfigError(f"tray_texture_p: expected a probability in [0, 1], got {self.tray_texture_p}")
        _range("bricks", self.bricks, 0, 200)
        _range("distractors", self.distractors, 0, 50)
        bad = [s for s in self.brick_sizes if s not in BRICK_SIZES]
        if bad or not self.brick_sizes:
            raise ConfigError(f"brick_sizes: expected a non-empty subset of {list(BRICK_SIZES)}, got {list(self.brick_sizes)}")
        if not 0 <= self.physics_steps <= 20000:
            raise ConfigError(f"physics_steps: expected 0..20000, got {self.physics_steps}")
        if not 1e-4 <= self.physics_timestep_s <= 0.01:
            raise ConfigError(f"physics_timestep_s: expected 1e-4..0.01 s, got {self.physics_timestep_s}")
        if self.view_tries < 1:
            raise ConfigError(f"view_tries: expected >= 1, got {self.view_tries}")


@dataclass(frozen=True)
class FlyingConfig:
    """Random textured objects flying in front of a textured background (FlyingThings-like)."""

    objects: tuple[int, int] = (8, 24)
    depth_m: tuple[float, float] = (0.17, 3.0)
    background_depth_m: tuple[float, float] = (2.5, 8.0)
    background_tilt_deg: tuple[float, float] = (0.0, 35.0)
    size_fraction: tuple[float, float] = (0.04, 0.35)
    weak_texture_p: float = 0.12
    sensor: SensorConfig = field(default_factory=SensorConfig)
    accept: "AcceptConfig" = field(default_factory=lambda: AcceptConfig())

    def __post_init__(self) -> None:
        _range("objects", self.objects, 0, 500)
        _range("depth_m", self.depth_m, 0.05, 100.0)
        _range("background_depth_m", self.background_depth_m, 0.1, 50.0)
        _range("background_tilt_deg", self.background_tilt_deg, 0.0, 70.0)
        _range("size_fraction", self.size_fraction, 1e-3, 2.0)
        if not 0 <= self.weak_texture_p <= 1:
            raise ConfigError(f"weak_texture_p: expected a probability, got {self.weak_texture_p}")


@dataclass(frozen=True)
class RoomsConfig:
    """Indoor-like rooms: floor, walls, tables, shelves, boxes, slanted boards and clutter."""

    room_size_m: tuple[float, float] = (2.5, 7.0)
    room_height_m: tuple[float, float] = (2.3, 3.0)
    camera_height_m: tuple[float, float] = (0.25, 1.6)
    camera_pitch_deg: tuple[float, float] = (-5.0, 50.0)
    tables: tuple[int, int] = (0, 2)
    shelves: tuple[int, int] = (0, 2)
    boxes: tuple[int, int] = (0, 5)
    boards: tuple[int, int] = (0, 3)
    clutter: tuple[int, int] = (3, 15)
    near_surface_p: float = 0.6
    near_object_p: float = 0.35
    weak_texture_p: float = 0.5
    specular_p: float = 0.4
    sensor: SensorConfig = field(default_factory=SensorConfig)
    accept: "AcceptConfig" = field(default_factory=lambda: AcceptConfig())

    def __post_init__(self) -> None:
        _range("room_size_m", self.room_size_m, 1.0, 50.0)
        _range("room_height_m", self.room_height_m, 1.5, 20.0)
        _range("camera_height_m", self.camera_height_m, 0.05, 10.0)
        _range("camera_pitch_deg", self.camera_pitch_deg, -60.0, 85.0)
        for n in ("tables", "shelves", "boxes", "boards", "clutter"):
            _range(n, getattr(self, n), 0, 200)
        for n in ("near_surface_p", "near_object_p", "weak_texture_p", "specular_p"):
            if not 0 <= getattr(self, n) <= 1:
                raise ConfigError(f"{n}: expected a probability in [0, 1], got {getattr(self, n)}")


@dataclass(frozen=True)
class BoardConfig:
    """A calibration checkerboard in front of the rig (the test world of calibration).

    The board is built from geoms (black squares on a white plate), so its corners are
    exact; objects.json lists every inner corner in the left camera frame.
    """

    inner_corners: tuple[int, int] = (9, 6)
    square_m: float = 0.025
    distance_m: tuple[float, float] = (0.35, 1.0)
    tilt_deg: tuple[float, float] = (0.0, 45.0)
    margin_px: float = 8.0
    view_tries: int = 60
    sensor: SensorConfig = field(default_factory=SensorConfig)
    accept: AcceptConfig = field(default_factory=lambda: AcceptConfig(max_warp_ratio=0.9))

    def __post_init__(self) -> None:
        if len(self.inner_corners) != 2 or min(self.inner_corners) < 2:
            raise ConfigError(f"inner_corners: expected [columns, rows] >= 2, got {list(self.inner_corners)}")
        if not 0.001 <= self.square_m <= 1.0:
            raise ConfigError(f"square_m: expected 0.001..1 m, got {self.square_m}")
        _range("distance_m", self.distance_m, 0.05, 20.0)
        _range("tilt_deg", self.tilt_deg, 0.0, 80.0)
        if self.view_tries < 1:
            raise ConfigError(f"view_tries: expected >= 1, got {self.view_tries}")


FAMILIES = {"bin": BinConfig, "flying": FlyingConfig, "rooms": RoomsConfig, "board": BoardConfig}


def default_scene_path(family: str) -> Path:
    return Path(__file__).resolve().parent.parent / "configs" / "scenes" / f"{family}.yaml"


def load_scene_config(family: str, path: str | os.PathLike | None = None):
    """The configuration of ``family`` from ``path`` (default: configs/scenes/<family>.yaml).

    Raises:
        ConfigError: unknown family, unreadable YAML, unknown keys or bad values.
    """
    if family not in FAMILIES:
        raise ConfigError(f"unknown scene family {family!r}; expected one of {', '.join(FAMILIES)}")
    p = Path(path) if path is not None else default_scene_path(family)
    if not p.is_file():
        if path is None:
            return FAMILIES[family]()
        raise ConfigError(f"scene config not found: {p}")
    raw = read_yaml_mapping(p, ConfigError, "a scene config mapping", empty_ok=True)
    if "family" in raw:
        if raw["family"] != family:
            raise ConfigError(f"{p}: is a {raw['family']!r} scene file, expected {family!r}")
        raw = {k: v for k, v in raw.items() if k != "family"}
    return build_dataclass(FAMILIES[family], raw, str(p), {"sensor": SensorConfig, "accept": AcceptConfig})


def config_to_dict(cfg) -> dict:
    """A JSON-ready dict of a config (recorded in meta.json)."""
    return dataclasses.asdict(cfg)
