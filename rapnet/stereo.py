"""StereoMatcher: a configured chain cost -> optimise -> refine, built from YAML presets.

A preset (``rapnet/configs/stereo/<name>.yaml``) names a registered cost and its
parameters, an optimiser (``wta``, ``sgm`` or ``graphcut``) and an ordered list of
refinement steps. Everything is validated when the config is built, before any pixel is
touched: unknown keys or values raise :class:`~rapnet.errors.ConfigError`, and so does an
impossible order (a step that reads the cost volume after one that rewrote the map, or
after graph cuts, which leave no volume behind).

:meth:`StereoMatcher.compute` runs the whole chain on a pair; :meth:`StereoMatcher.optimise`
runs its optimiser and refinement on a volume computed elsewhere (a whole frame's, or a
region's, as the ROI path of :mod:`rapnet.roi` does). Which chains take a fused path is
decided in :mod:`rapnet.fused`; the steps themselves are in :mod:`rapnet.chain`.

>>> m = StereoMatcher.from_preset("sad")
>>> m.config.cost.name, m.config.optimise.name
('sad', 'wta')
>>> import numpy as np
>>> img = np.random.default_rng(0).integers(0, 255, (20, 40), np.uint8)
>>> d = m.compute(img[:, :-3], img[:, 3:], 0, 8)  # right view = left shifted 3 px
>>> float(np.nanmedian(d.data))
3.0
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from rapnet.chain import refine_step, region_chain, volume_chain
from rapnet.cost import call_cost, check_disparity_range
from rapnet.cost.window import parse_window
from rapnet.errors import ConfigError, ShapeError, ValueRangeError
from rapnet.fused import census_sgm_applies, census_sgm_winners, sgm_winners_applies
from rapnet.io.images import to_gray_float
from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.stereo_config import StereoConfig
from rapnet.types import CostVolume, Disparity, check_pair_images

__all__ = ["StereoMatcher", "StereoConfig", "list_presets", "preset_path", "load_config", "PRESET_DIR"]

PRESET_DIR = Path(__file__).resolve().parent / "configs" / "stereo"


def list_presets() -> list[str]:
    """Names of the bundled presets (file stems in rapnet/configs/stereo/)."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def preset_path(name_or_path: str | os.PathLike) -> Path:
    """The YAML file of a preset name or an explicit path; ConfigError listing presets if neither."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    candidate = PRESET_DIR / f"{name_or_path}.yaml"
    if candidate.is_file():
        return candidate
    raise ConfigError(f"unknown stereo preset {str(name_or_path)!r}; known presets: {', '.join(list_presets())}")


def _merge(base: dict, overrides: dict) -> dict:
    out = dict(base)
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            merged = dict(out[k])
            if "name" in v and v["name"] != merged.get("name"):
                merged = {}  # a new implementation: its parameters start from defaults
            merged.update(v)
            out[k] = merged
        else:
            out[k] = v
    return out


def load_config(name_or_path: str | os.PathLike, **overrides) -> StereoConfig:
    """Read a preset and apply overrides (top-level keys; dicts merge into their section).

    >>> load_config("census-sgm", optimise={"paths": 4}).optimise.paths
    4
    """
    path = preset_path(name_or_path)
    raw = read_yaml_mapping(path, ConfigError, "a stereo preset mapping")
    raw.setdefault("name", path.stem)
    try:
        return StereoConfig.from_dict(_merge(raw, overrides))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


class StereoMatcher:
    """Disparity from a rectified pair by a configured chain of cost, optimiser and refinement.

    Args:
        config: a validated :class:`StereoConfig`.
        fast: allow the fused paths of :mod:`rapnet.fused` (census + SGM from the
            images, SGM + winners on a region volume; int16 sums, no float volume built).

    Attributes:
        timings: seconds of the last :meth:`compute` per stage (cost, optimise, refine, total).
    """

    def __init__(self, config: StereoConfig, fast: bool = True):
        if not isinstance(config, StereoConfig):
            raise ConfigError(f"StereoMatcher needs a StereoConfig, got {type(config).__name__}")
        self.config = config
        self.fast = bool(fast)
        self.timings: dict[str, float] = {}

    @classmethod
    def from_preset(cls, name_or_path: str | os.PathLike, **overrides) -> "StereoMatcher":
        """Build from a bundled preset name (see :func:`list_presets`) or a YAML path."""
        return cls(load_config(name_or_path, **overrides))

    def __repr__(self) -> str:
        return f"StereoMatcher({self.config.name!r}: {self.config.describe()})"

    def prepare(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The images the configured cost reads, checked: grey float32, or as given for a colour preset.

        Raises:
            ShapeError: the images differ in size or are no images. ValueRangeError: NaN in one.
        """
        check_pair_images(left, right)
        if self.config.color and left.ndim == 3:
            return left, right
        return to_gray_float(left), to_gray_float(right)

    def _range(self, d_min: int, d_max: int | None) -> tuple[int, int]:
        if d_max is None:
            d_max = int(d_min) + self.config.ndisp
        return int(d_min), int(d_max)

    def cost_volume(self, left: np.ndarray, right: np.ndarray, d_min: int = 0, d_max: int | None = None) -> CostVolume:
        """The raw matching cost volume (H, W, d_max - d_min) of the configured cost."""
        L, R = self.prepare(left, right)
        d_min, d_max = self._range(d_min, d_max)
        return call_cost(self.config.cost.name, L, R, d_min, d_max, self.config.cost.params)

    def compute(self, left: np.ndarray, right: np.ndarray, d_min: int = 0, d_max: int | None = None) -> Disparity:
        """Disparity of the left view over integer disparities [d_min, d_max).

        Args:
            left, right: rectified images (H, W) or (H, W, 3), uint8 or float, same shape.
            d_min: smallest disparity searched (pixels).
            d_max: one past the largest; default ``d_min + config.ndisp``.

        Returns:
            Disparity (H, W) float32, NaN where no valid estimate survived refinement.

        Raises:
            ShapeError: the images differ in size. ValueRangeError: NaN in an image, or a
            disparity range that does not fit the image width.
        """
        cfg = self.config
        t0 = time.perf_counter()
        L, R = self.prepare(left, right)  # the one check and conversion of the images
        d_min, d_max = self._range(d_min, d_max)
        if census_sgm_applies(cfg, self.fast):
            return self._compute_fast(L, R, d_min, d_max, t0)
        fused = sgm_winners_applies(cfg, self.fast)
        cap = ranges = None
        if fused and cfg.cost.name == "luo-onnx":
            cv, cap, ranges = self._onnx_frame(L, R, d_min, d_max)
        else:
            cv = call_cost(cfg.cost.name, L, R, d_min, d_max, cfg.cost.params)
        t1 = time.perf_counter()
        if fused:
            # a whole frame is the region that starts at column 0: the fused SGM + winners
            # pass, without the aggregated float volume (same winners, subpixel within
            # 1e-5 px); its map steps run inside, so "optimise" holds them too
            disp = region_chain(cfg, True, cv, L, d_max, 0, cap, ranges)
            t2 = time.perf_counter()
        else:
            disp, t2 = volume_chain(cfg, cv, L, d_max)
        t3 = time.perf_counter()
        self.timings = {"cost": t1 - t0, "optimise": t2 - t1, "refine": t3 - t2, "total": t3 - t0}
        return Disparity(disp.astype(np.float32, copy=False))

    def _onnx_frame(self, L: np.ndarray, R: np.ndarray, d_min: int, d_max: int):
        """A ``luo-onnx`` cost of the whole frame as the ROI path computes a region's (the same
        costs: every window edge is an image border), with what the fused pass would otherwise
        find by reading the volume again: the largest finite cost (from the correlation's rows)
        and the finite index range of each column. (volume, cap, ranges)."""
        from rapnet.roi import onnx_cost

        cost = onnx_cost(self)
        H, W = L.shape[:2]
        row_max = np.empty(H, np.float32)
        cv = cost.region_volume(L, R, (0, 0, W, H), (0, W), d_min, d_max, row_max=row_max)
        return cv, float(row_max.max()), cost.region_ranges(W, 0, (0, W), W, d_min, d_max)

    def optimise(self, cost_volume: CostVolume, left: np.ndarray, *, x0: int | None = None,
                 cap: float | None = None, ranges: tuple[np.ndarray, np.ndarray] | None = None) -> Disparity:
        """The configured optimiser and refinement on a cost volume computed elsewhere.

        Args:
            cost_volume: CostVolume (H, W, D) over disparities [d_min, d_min + D).
            left: the left image (H, W) or (H, W, 3) the volume belongs to (the guide of
                adaptive P2; converted to grey here), e.g. from :meth:`prepare`.
            x0: None for a whole frame (what :meth:`compute` runs after the cost). An
                image column >= 0 for the volume of a *region* whose first column is
                that column (the ``luo-onnx`` ROI path): its LR check also sees the
                right pixels left of the region that its pixels match, ``border_fill``
                works in image columns, and SGM chains take the fused sweeps + winners
                pass when :func:`rapnet.fused.sgm_winners_applies` (same winners,
                subpixel offsets within 1e-5 px of the float chain).
            cap, ranges: with ``x0``, the volume's largest finite cost and its finite
                index ranges per column when known (:func:`rapnet.optim.sgm.sgm_winners`).

        Returns:
            Disparity (H, W) float32, NaN where no valid estimate survived refinement.

        Raises:
            ShapeError: ``cost_volume`` is no CostVolume or ``left`` another size.
            ValueRangeError: a negative ``x0``.
        """
        if not isinstance(cost_volume, CostVolume):
            raise ShapeError(f"optimise needs a CostVolume, got {type(cost_volume).__name__}")
        left = np.asarray(left)
        if left.shape[:2] != cost_volume.shape[:2]:
            raise ShapeError(f"left image {left.shape} does not match the cost volume {cost_volume.shape}")
        d_max = cost_volume.d_min + cost_volume.shape[2]
        if x0 is None:
            disp, _ = volume_chain(self.config, cost_volume, left, d_max)
        elif isinstance(x0, bool) or int(x0) != x0 or x0 < 0:
            raise ValueRangeError(f"x0 must be an image column >= 0, got {x0!r}")
        else:
            disp = region_chain(self.config, self.fast, cost_volume, left, d_max, int(x0), cap, ranges)
        return Disparity(disp.astype(np.float32, copy=False))

    def _compute_fast(self, L: np.ndarray, R: np.ndarray, d_min: int, d_max: int, t0: float) -> Disparity:
        """census + SGM + winners (+ subpixel, LR check) fused row by row -> the map steps.

        "cost" in :attr:`timings` is only the preparation here; the census costs are
        computed inside the sweeps ("optimise").
        """
        cfg, opt = self.config, self.config.optimise
        check_disparity_range(L.shape[1], d_min, d_max)
        win = parse_window(cfg.cost.params.get("window", 7))
        sub = next((s.method for s in cfg.refine if s.name == "subpixel"), None)
        guide = to_gray_float(L) if opt.p2_gamma > 0 else None
        t1 = time.perf_counter()
        lr = next((s.max_diff for s in cfg.refine if s.name == "lr_check"), None)
        disp, _ = census_sgm_winners(L, R, d_min, d_max, win, opt.p1, opt.p2, opt.paths, opt.p2_gamma,
                                     guide, sub, threads=opt.threads, lr_check=lr)
        t2 = time.perf_counter()
        for step in cfg.refine:  # subpixel and the LR check were applied row by row
            if step.name not in ("subpixel", "lr_check"):
                disp = refine_step(step, disp, None, None, None, d_max)
        t3 = time.perf_counter()
        self.timings = {"cost": t1 - t0, "optimise": t2 - t1, "refine": t3 - t2, "total": t3 - t0}
        return Disparity(disp.astype(np.float32, copy=False))
