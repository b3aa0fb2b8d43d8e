"""One rendered sample: scene -> physics -> render -> camera effects -> ground truth.

:func:`render_sample` is deterministic in (family config, rig, seed, index): the sample's
generator is ``numpy.random.default_rng(SeedSequence([seed, index]))`` and every draw goes
through it; timings are returned separately (never written into the sample).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from rapnet.render.config import BinConfig, BoardConfig, FlyingConfig, RoomsConfig, config_to_dict
from rapnet.render.groundtruth import depth_to_disparity_inf, nonoccluded, warp_check
from rapnet.render.renderer import StereoRenderer
from rapnet.render.rig import RenderRig
from rapnet.render.scene import SceneBuilder
from rapnet.render.sensor import apply_sensor, draw_sensor

__all__ = ["Sample", "sample_rng", "render_sample", "STAGES"]

STAGES = ("scene", "physics", "upload", "colour+depth", "ids", "post", "write")


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of sample ``index`` of a run with ``seed`` (same on every machine)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(index)])))


@dataclass
class Sample:
    """A rendered sample, ready for the writer.

    Attributes:
        left, right: uint8 (H, W, 3) RGB, after camera effects.
        gt, gt_right: float32 (H, W) disparities, +inf unknown.
        depth, depth_right: float32 (H, W) metres, +inf unknown.
        nonocc: bool (H, W).
        masks: uint16 (H, W) instance ids (0 = nothing).
        objects: list of object dicts (pose in the left camera frame).
        meta: JSON-ready metadata (every choice).
        times: seconds per stage (scene, physics, upload, colour+depth, ids, post; the
            writer adds write).
    """

    left: np.ndarray
    right: np.ndarray
    gt: np.ndarray
    gt_right: np.ndarray
    depth: np.ndarray
    depth_right: np.ndarray
    nonocc: np.ndarray
    masks: np.ndarray
    objects: list
    meta: dict
    times: dict = field(default_factory=dict)
    raw: dict | None = None  # unrectified views: left, right (uint8 RGB), depth (H, W), calib


def _ndisp(gt: np.ndarray) -> int:
    fin = gt[np.isfinite(gt)]
    dmax = float(fin.max()) if fin.size else 16.0
    return int(np.ceil((dmax + 1.0) / 16.0) * 16)


def _reject(acc, rig: RenderRig, gt: np.ndarray, clean_left: np.ndarray, check: dict) -> str | None:
    """Why a drawn scene is not kept (None: keep it); see AcceptConfig."""
    fin = np.isfinite(gt)
    if fin.mean() < acc.min_valid_fraction:
        return f"valid fraction {fin.mean():.3f} < {acc.min_valid_fraction}"
    d995 = float(np.percentile(gt[fin], 99.5))
    if d995 > acc.max_disparity_frac * rig.width:
        return f"disparity p99.5 {d995:.1f} px > {acc.max_disparity_frac * rig.width:.1f}"
    if float(clean_left.mean()) < acc.min_mean_level:
        return f"mean level {float(clean_left.mean()):.1f} < {acc.min_mean_level}"
    ratio = check["ratio"]
    if ratio is None or ratio > acc.max_warp_ratio or check["mae_gt"] >= check["control"]["plus1px"]:
        return f"warp check ratio {ratio}, gt {check['mae_gt']} vs +1 px {check['control']['plus1px']}"
    return None


@dataclass
class _Drawn:
    builder: SceneBuilder
    model: object
    data: object
    g2i: np.ndarray
    choices: dict
    sensor: dict
    physics: dict | None
    views: object
    gt: np.ndarray
    gt_r: np.ndarray
    nonocc: np.ndarray
    check: dict
    rejected: list


def _draw(rig: RenderRig, family: str, cfg, rng, renderer: StereoRenderer, times: dict) -> _Drawn:
    """Draw, settle and render scenes until one passes cfg.accept (or the tries run out)."""
    from rapnet.render.bin import build_bin, settle
    from rapnet.render.families import build_flying
    from rapnet.render.rooms import build_rooms

    from rapnet.render.board import build_board

    builders = {"bin": (BinConfig, build_bin), "flying": (FlyingConfig, build_flying), "rooms": (RoomsConfig, build_rooms),
                "board": (BoardConfig, build_board)}
    cls, build = builders[family]
    if not isinstance(cfg, cls):
        raise TypeError(f"family {family!r} needs a {cls.__name__}, got {type(cfg).__name__}")
    rejected: list = []
    for _ in range(cfg.accept.tries):
        t0 = time.perf_counter()
        b = SceneBuilder(rng, rig)
        choices = build(b, cfg)
        sensor = draw_sensor(rng, cfg.sensor)
        model, data, g2i = b.compile()
        t1 = time.perf_counter()
        physics = settle(model, data, cfg.physics_steps) if family == "bin" else None
        t2 = time.perf_counter()
        views = renderer.render(model, data, supersample=sensor["supersample"])
        gt = depth_to_disparity_inf(views.left_depth, rig.focal_px, rig.baseline_m)
        gt_r = depth_to_disparity_inf(views.right_depth, rig.focal_px, rig.baseline_m)
        nonocc = nonoccluded(gt, gt_r)
        check = warp_check(views.left_rgb, views.right_rgb, gt, nonocc)
        for k, v in (("scene", t1 - t0), ("physics", t2 - t1), *renderer.last_times.items()):
            times[k] = times.get(k, 0.0) + v
        reason = _reject(cfg.accept, rig, gt, views.left_rgb, check)
        if reason is None:
            break
        rejected.append(reason)
    return _Drawn(b, model, data, g2i, choices, sensor, physics, views, gt, gt_r, nonocc, check, rejected)


def render_sample(rig: RenderRig, family: str, cfg, seed: int, index: int, renderer: StereoRenderer,
                  raw=None) -> Sample:
    """Render sample ``index`` of family ``family`` with config ``cfg`` and ``renderer``.

    ``raw`` (a :class:`~rapnet.render.distort.RawConfig`) also makes the unrectified pair;
    its draws use their own generator, so the rectified sample is the same with or without.
    """
    times = {"scene": 0.0, "physics": 0.0}
    dr = _draw(rig, family, cfg, sample_rng(seed, index), renderer, times)
    t3 = time.perf_counter()
    views, gt, nonocc, sensor, b = dr.views, dr.gt, dr.nonocc, dr.sensor, dr.builder
    masks = np.where(views.left_geom >= 0, dr.g2i[np.maximum(views.left_geom, 0)], 0).astype(np.uint16)
    left = apply_sensor(views.left_rgb, sensor["left"])
    right = apply_sensor(views.right_rgb, sensor["right"])
    objects = b.object_list(dr.model, dr.data)
    counts = np.bincount(masks.ravel(), minlength=len(b.instances) + 1)
    for o in objects:
        o["pixels"] = int(counts[o["id"]])
    fin = np.isfinite(gt)
    meta = {
        "dataset": f"rapnet_render_{family}", "family": family, "seed": int(seed), "index": int(index),
        "ndisp": _ndisp(gt), "width": rig.width, "height": rig.height, "size": [rig.width, rig.height],
        "rig": rig.summary(), "scene": dr.choices, "physics": dr.physics, "textures": b.textures, "materials": b.materials,
        "lights": b.lights,
        "sensor": sensor, "config": config_to_dict(cfg),
        "accepted": len(dr.rejected) < cfg.accept.tries, "rejected_draws": dr.rejected,
        "gt_min": round(float(gt[fin].min()), 4) if fin.any() else None,
        "gt_max": round(float(gt[fin].max()), 4) if fin.any() else None,
        "gt_valid_fraction": round(float(fin.mean()), 5), "nonocc_fraction": round(float(nonocc.mean()), 5),
        "clean_mean_rgb": [round(float(v), 3) for v in views.left_rgb.reshape(-1, 3).mean(axis=0)],
        "warp_check_clean_nonocc": dr.check,
        "warp_check_nonocc": warp_check(left, right, gt, nonocc, controls=False),
        "gt_encoding": "gt.pfm: float32 LEFT disparity d = f*b/z (x_right = x_left - d), +inf unknown; "
                       "gt_right.pfm: RIGHT disparity (x_left = x_right + d); depth.pfm: left z metres, +inf unknown; "
                       "masks.png: uint16 instance ids (objects.json), 0 = none",
        "mujoco": b.mujoco.__version__,
    }
    raw_out = None
    if raw is not None:
        from rapnet.render.distort import draw_raw_rig, make_raw_views

        rrng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(index), 1])))
        calib, info = draw_raw_rig(rrng, rig, raw)
        rl, rr, rd = make_raw_views(rig, calib, views.left_rgb, views.right_rgb, views.left_depth)
        raw_out = {"left": apply_sensor(rl, sensor["left"]), "right": apply_sensor(rr, sensor["right"]),
                   "depth": rd, "calib": calib}
        meta["raw"] = dict(info, config=config_to_dict(raw),
                           files="raw_left.png, raw_right.png (distorted, misaligned), raw_calib.yaml (true "
                                 "K1 D1 K2 D2 R T), raw_depth.pfm (z of raw left pixels, +inf unknown)")
    t4 = time.perf_counter()
    times["post"] = t4 - t3
    return Sample(left, right, gt, dr.gt_r, views.left_depth, views.right_depth, nonocc, masks, objects, meta, times,
                  raw_out)
