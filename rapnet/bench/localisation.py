"""``rapnet bench --suite localisation``: the perception stage on rendered bin scenes.

Scenes are rendered once (bin_robot mount, their own seed, default 2611: not a training
seed) into a cache folder (``rapnet.render`` writes atomically and resumes). Each method
is a stereo preset for the per-brick ROI matching; the detection disparity (the config's
``detection_method``) is computed once per scene and shared by every method.

Scoring, per method over all scenes:

* a detection *matches* the brick whose instance id covers most of its mask (at least
  half of it); each brick matches at most one detection (the largest overlap);
  detections of an unknown colour, and those the pipeline calls no brick (status
  ``not_a_brick``), are not claims of a brick and are not scored;
* *recall*: matched bricks / bricks whose top face is at least half visible (visible
  fraction from masks.png and the face polygon, :mod:`rapnet.perception.truth`);
* *precision*: brick claims that match a brick / brick claims;
* *class accuracy*: among the counted bricks that matched a located target, the share whose
  class, colour and size (objects.json, e.g. bright_red brick_2x4), is right; *size accuracy*
  and *colour accuracy* each of the two alone; *class accuracy of the found*: the same among
  every counted brick that matched a target, located or not (a target left without a position,
  of no size or mostly hidden, names no class and counts as wrong), so that a change which
  locates more bricks is not scored down for the harder bricks it adds;
* *position error*: distance from the target's top-face centre to the true one (mm);
  *yaw error*: modulo the true face's symmetry (180 deg, or 90 for a square face).

``--scenes cell`` scores the same way on captures of the simulated work cell
(:class:`rapnet.sim.SimCell`, one cell per seed ``seed .. seed+count-1``): the locator gets
the cell's ``T_base_cam``, the truth (``sim.truth()``, bricks in the tray, and the instance
masks of ``sim.truth_views()``) is only read for scoring, and the position error is
measured in the robot base frame (target ``centre_base_m`` against the true top-face
centre ``top``, what the suction cup aims at).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_METHODS", "render_cache", "brick_claims", "score_scene", "run_localisation", "sim_scene", "run_cell",
           "summarise", "main"]

DEFAULT_METHODS = ("sad", "census-sgm", "luo-onnx-sgm", "luo-onnx-roi")


def cache_dir(seed: int, cache: Path | None = None) -> Path:
    """The folder of the bin_robot scenes of ``seed`` under ``cache`` (default ``$RAPNET_CACHE`` or
    ``~/.cache/rapnet``)."""
    return Path(cache or os.environ.get("RAPNET_CACHE", Path.home() / ".cache" / "rapnet")) / f"localisation_bin_robot_{seed}"


def render_cache(out: Path, count: int, seed: int) -> list[Path]:
    """Render (or reuse) ``count`` bin_robot scenes with ``seed`` in ``out``; their folders."""
    from rapnet.io import load_calibration
    from rapnet.render.config import default_scene_path, load_scene_config
    from rapnet.render.rig import RenderRig
    from rapnet.render.writer import render_dataset, sample_name

    scene = default_scene_path("bin").with_name("bin_robot.yaml")
    rig_path = Path(__file__).resolve().parent.parent / "configs" / "rigs" / "ar0330_640x480.yaml"
    rig = RenderRig.from_calibration(load_calibration(rig_path), str(rig_path))
    render_dataset(rig, "bin", load_scene_config("bin", scene), out, count, seed=seed,
                   scene_config="bin_robot.yaml", progress=True)
    return [Path(out) / sample_name(i) for i in range(count)]


def brick_claims(scene, targets) -> tuple[dict, dict, int]:
    """The scene's true bricks (id -> truth), the target that claims each (id -> target: of the
    brick claims lying mostly on it, the one with the most pixels there) and how many brick
    claims match no brick (on none, or beaten on theirs). Targets of no known colour and those
    taken for no brick claim nothing."""
    from rapnet.perception.truth import brick_truths, object_under
    from rapnet.perception.types import Status

    truths = {b.id: b for b in brick_truths(scene)}
    best: dict[int, tuple[int, object]] = {}
    unmatched = 0
    for t in targets:
        if t.status in (Status.UNKNOWN_COLOUR, Status.NOT_A_BRICK) or t.detection.mask is None:
            continue
        k, n = object_under(scene.masks, t.detection.mask)
        if k in truths:
            if k not in best or n > best[k][0]:
                unmatched += k in best
                best[k] = (n, t)
                continue
        unmatched += 1
    return truths, {k: t for k, (_, t) in best.items()}, unmatched


def score_scene(scene, targets) -> list[dict]:
    """One row per true brick and per unmatched brick claim (see the module docstring)."""
    truths, claims, unmatched = brick_claims(scene, targets)
    rows = [{"kind": "claim", "match": False} for _ in range(unmatched)]
    for b in truths.values():
        row = {"kind": "brick", "counted": b.visible_fraction >= 0.5, "visible": round(b.visible_fraction, 3),
               "size": b.size, "colour": b.colour, "found": b.id in claims}
        if b.id in claims:
            t = claims[b.id]
            rows.append({"kind": "claim", "match": True})
            row.update(status=t.status.value, size_est=t.detection.size, colour_est=t.detection.colour)
            if t.ok:
                row["pos_err_mm"] = 1000 * float(np.linalg.norm(t.centre_cam_m - b.centre_cam_m))
                top = getattr(scene, "top_base_m", {}).get(b.id)
                if top is not None and t.centre_base_m is not None:
                    row["pos_err_mm"] = 1000 * float(np.linalg.norm(t.centre_base_m - top))
                p = b.symmetry_rad
                row["yaw_err_deg"] = math.degrees(abs((t.yaw_cam_rad - b.yaw_cam_rad + p / 2) % p - p / 2))
        rows.append(row)
    return rows


def sim_scene(sim, left: np.ndarray, right: np.ndarray, name: str = "cell"):
    """A :class:`~rapnet.perception.truth.RenderedScene` of a SimCell's current state (for scoring).

    The bricks in the tray become objects in the left camera frame (``R_cam``, ``t_cam_m``,
    ``size_m``) with the tray's up axis (base z) as a ``tray`` object, so
    :func:`score_scene` scores them like rendered samples; ``top_base_m`` (id -> true top
    centre in the base frame) is attached for the base-frame position error.
    """
    from rapnet.perception.geometry import Rig
    from rapnet.perception.truth import RenderedScene
    from rapnet.sim.capture import cell_objects

    objects, tops = cell_objects(sim)
    calib = sim.rig.calibration()
    cx, cy = calib.principal_point
    masks = sim.truth_views().masks.astype(np.int32)
    scene = RenderedScene(Path(name), left, right, masks,
                          objects, Rig(calib.focal_px, calib.baseline_m, cx, cy))
    scene.top_base_m = tops
    return scene


def _score_methods(locators: dict, left, right, scene, name: str, rows: dict, secs: dict) -> None:
    """Every method's targets of one scene, scored: one detection disparity for all of them,
    since detection is shared; each method's time includes that disparity. Where the shared
    disparity shows no tray, or an empty one, a method looks again with its own full frame
    (:meth:`BrickLocator.locate`)."""
    first = next(iter(locators.values()))
    t0 = time.perf_counter()
    disp, _ = first.detection_disparity(left, right)
    t_det = time.perf_counter() - t0
    for m, loc in locators.items():
        t0 = time.perf_counter()
        res = loc.locate(left, right, disp)  # each finds (and may look again for) the tray itself
        secs[m] += time.perf_counter() - t0 + t_det
        rows[m] += [{"scene": name, **r} for r in score_scene(scene, res.targets)]


def run_cell(methods, count: int = 4, seed: int = 2611, progress: bool = True) -> dict:
    """Every method on one capture of ``count`` simulated cells (seeds ``seed`` .. ``seed+count-1``)."""
    from tqdm import tqdm

    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.workspace import Workspace
    from rapnet.sim import SimCell

    cfg = load_perception_config()
    rows = {m: [] for m in methods}
    secs = {m: 0.0 for m in methods}
    for s in tqdm(range(seed, seed + count), desc="sim cell", unit="cell", disable=not progress):
        with SimCell(seed=s) as sim:
            pair = sim.capture()
            sc = sim_scene(sim, pair.left, pair.right, f"cell_{s}")
            ws = Workspace.from_cell(sim.cell)  # the cell knows its tray, as the pick loop does
            locators = {m: BrickLocator(cfg, pair.calibration, m, T_base_cam=sim.T_base_cam, workspace=ws)
                        for m in methods}
            _score_methods(locators, pair.left, pair.right, sc, f"cell_{s}", rows, secs)
    summary = {m: summarise(rows[m], secs[m], count) for m in methods}
    return {"suite": "localisation", "scenes_kind": "cell", "seed": seed, "scenes": count,
            "z_range_m": list(cfg.z_range_m), "detection_method": cfg.detection_method,
            "summary": summary, "rows": rows}


def summarise(rows: list[dict], seconds: float, frames: int) -> dict:
    claims = [r for r in rows if r["kind"] == "claim"]
    counted = [r for r in rows if r["kind"] == "brick" and r["counted"]]
    located = [r for r in counted if "pos_err_mm" in r]
    found = [r for r in counted if r["found"]]
    pos = np.array([r["pos_err_mm"] for r in located])
    yaw = np.array([r["yaw_err_deg"] for r in located])

    def frac(a, b):
        return round(a / b, 4) if b else None

    return {
        "bricks_counted": len(counted), "claims": len(claims), "located": len(located),
        "recall": frac(sum(r["found"] for r in counted), len(counted)),
        "precision": frac(sum(r["match"] for r in claims), len(claims)),
        "class_accuracy": frac(sum(r["size_est"] == r["size"] and r["colour_est"] == r["colour"] for r in located),
                               len(located)),
        "class_accuracy_of_found": frac(sum("pos_err_mm" in r and r["size_est"] == r["size"]
                                            and r["colour_est"] == r["colour"] for r in found), len(found)),
        "size_accuracy": frac(sum(r["size_est"] == r["size"] for r in located), len(located)),
        "colour_accuracy": frac(sum(r["colour_est"] == r["colour"] for r in located), len(located)),
        "median_position_error_mm": round(float(np.median(pos)), 3) if len(pos) else None,
        "p90_position_error_mm": round(float(np.percentile(pos, 90)), 3) if len(pos) else None,
        "median_yaw_error_deg": round(float(np.median(yaw)), 3) if len(yaw) else None,
        "time_per_frame_s": round(seconds / max(frames, 1), 3),
    }


def run_localisation(methods, count: int = 12, seed: int = 2611, cache: Path | None = None,
                     progress: bool = True) -> dict:
    """Every method on ``count`` cached scenes; returns {"summary": {method: ...}, "rows": ...}."""
    from tqdm import tqdm

    from rapnet.io import load_calibration
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator
    from rapnet.perception.truth import load_rendered_scene

    cache = cache_dir(seed, cache)
    dirs = render_cache(cache, count, seed)
    cfg = load_perception_config()
    calib = load_calibration(cache / "rig.yaml")
    locators = {m: BrickLocator(cfg, calib, m) for m in methods}
    rows = {m: [] for m in methods}
    secs = {m: 0.0 for m in methods}
    for d in tqdm(dirs, desc="localisation", unit="scene", disable=not progress):
        sc = load_rendered_scene(d)
        _score_methods(locators, sc.left, sc.right, sc, d.name, rows, secs)
    summary = {m: summarise(rows[m], secs[m], len(dirs)) for m in methods}
    return {"suite": "localisation", "seed": seed, "scenes": len(dirs), "cache": str(cache),
            "z_range_m": list(cfg.z_range_m), "detection_method": cfg.detection_method,
            "summary": summary, "rows": rows}


def table(result: dict) -> str:
    cols = ("recall", "precision", "class_accuracy", "class_accuracy_of_found", "size_accuracy", "colour_accuracy", "median_position_error_mm",
            "p90_position_error_mm", "median_yaw_error_deg", "time_per_frame_s")
    lines = ["| method | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for m, s in result["summary"].items():
        lines.append(f"| {m} | " + " | ".join("-" if s[c] is None else f"{s[c]:g}" for c in cols) + " |")
    return "\n".join(lines)


def main(methods, count: int, seed: int, out: str, quiet: bool = False, scenes: str = "render") -> int:
    """Run the suite on rendered samples (``scenes='render'``) or simulated cells (``'cell'``); write JSON + table."""
    from rapnet.bench.core import machine_info
    from rapnet.errors import ConfigError
    from rapnet.io import atomic_write_text

    if scenes not in ("render", "cell"):
        raise ConfigError(f"--scenes: expected 'render' or 'cell', got {scenes!r}")
    load = os.getloadavg()
    if scenes == "cell":
        res = run_cell(methods, count, seed, progress=not quiet)
        what = f"{res['scenes']} simulated cells (SimCell seeds {seed}..{seed + count - 1}, position in the base frame)"
    else:
        res = run_localisation(methods, count, seed, progress=not quiet)
        what = f"{res['scenes']} bin_robot scenes, seed {seed}"
    res["machine"] = machine_info(load)
    atomic_write_text(out, json.dumps(res, indent=1, default=str))
    text = (f"localisation suite: {what}, detection by {res['detection_method']} (each method's own "
            f"full frame where that shows no tray or an empty one), z {res['z_range_m']} m\n\n" + table(res))
    atomic_write_text(str(Path(out).with_suffix(".md")), text + "\n")
    if not quiet:
        print(text)
    return 0
