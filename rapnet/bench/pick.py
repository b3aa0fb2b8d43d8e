"""The pick benchmark: whole sorting episodes in the simulated cell, per matcher.

Each episode is a new random bin (``SimCell(seed=seed + k)``), sorted by
:class:`rapnet.pipeline.PickLoop` through the cell's rendered cameras; the simulator's
true poses only score it (:class:`rapnet.pipeline.SimScorer`). Every matcher sees the
same bins. The summary carries, per method, ``sorted_fraction`` (bricks in the bin of
their true class / bricks that started in the tray), the failures by cause, the position
error of the grasps against the true top-face centres, and the cycle time per brick
(simulated seconds from the first motion of a pick to the end of its retreat).
"""

from __future__ import annotations

import collections
import time
from typing import Callable, Optional, Sequence

import numpy as np

__all__ = ["run_episode", "run_pick_bench", "format_summary"]


def _perception(perception_path, calib, method: str):
    from rapnet.perception.config import load_perception_config
    from rapnet.perception.pipeline import BrickLocator

    return BrickLocator(load_perception_config(perception_path), calib, method=method)


def run_episode(method: str, seed: int, bricks: Optional[int] = None, cell_path=None, perception_path=None,
                max_picks: int = 40, recorder=None, log: Optional[Callable[[str], None]] = None):
    """One scored episode; returns (EpisodeResult, wall seconds)."""
    from rapnet.arm.driver import make_driver
    from rapnet.pipeline import PickLoop, PickLoopConfig, SimScorer
    from rapnet.sim import SimCell

    t0 = time.perf_counter()
    with SimCell(cell=cell_path, seed=seed, bricks=bricks) as sim:
        driver = make_driver("sim", sim.cell.arm, cell=sim)
        driver.connect()
        try:
            driver.home()
            locator = _perception(perception_path, sim.rig.calibration(), method)
            loop = PickLoop(sim.cell, sim, locator, driver, PickLoopConfig(max_picks=max_picks),
                            recorder=recorder, scorer=SimScorer(sim, sim.cell), log=log)
            result = loop.run()
        finally:
            driver.disconnect()
    return result, time.perf_counter() - t0


def _pick_dict(r) -> dict:
    return {"n": r.n, "class": r.label, "true_class": r.true_label, "position_mm": (1000 * r.position).round(1).tolist(),
            "yaw_deg": round(float(np.degrees(r.yaw)), 1), "grasp_joints_deg": np.degrees(r.grasp_q).round(2).tolist(),
            "bin": r.bin, "result": r.result, "outcome": r.outcome, "reason": r.reason,
            "position_error_mm": None if r.position_error_m is None else round(1000 * r.position_error_m, 2),
            "cycle_s": round(r.cycle_s, 2), "planned_s": round(r.planned_s, 2), "perception_s": round(r.perception_s, 3)}


def _aggregate(episodes: list[dict]) -> dict:
    bricks = sum(e["score"]["bricks"] for e in episodes)
    sorted_ = sum(e["score"]["sorted"] for e in episodes)
    causes = collections.Counter()
    for e in episodes:
        for k, v in e["score"]["outcomes"].items():
            if k != "sorted":
                causes[f"brick_{k}"] += v
        for k, v in e["score"]["pick_results"].items():
            if k != "placed":
                causes[f"pick_{k}"] += v
    picks = [p for e in episodes for p in e["picks"]]
    errs = [p["position_error_mm"] for p in picks if p["position_error_mm"] is not None and p["result"] != "missed"]
    cyc = [p["cycle_s"] for p in picks if p["result"] == "placed"]
    looks = sum(e["looks"] for e in episodes)
    perc = sum(e["timings"].get("perception", 0.0) for e in episodes)
    return {"sorted_fraction": sorted_ / bricks if bricks else 1.0, "bricks": bricks, "sorted": sorted_,
            "failures": dict(causes), "picks": len(picks),
            "median_position_error_mm": float(np.median(errs)) if errs else None,
            "p90_position_error_mm": float(np.percentile(errs, 90)) if errs else None,
            "cycle_time_per_brick_s": float(np.mean(cyc)) if cyc else None,
            "perception_s_per_look": perc / looks if looks else None,
            "wall_s_per_episode": float(np.mean([e["wall_s"] for e in episodes]))}


def run_pick_bench(methods: Sequence[str], episodes: int = 20, seed: int = 0, bricks: Optional[int] = None,
                   cell_path=None, perception_path=None, max_picks: int = 40, strip: Optional[str] = None,
                   video: Optional[str] = None, record: Optional[str] = None,
                   log: Optional[Callable[[str], None]] = None) -> dict:
    """Every method on the same ``episodes`` bins; the summary dict (JSON-ready).

    The first method's first episode is the one drawn (strip, video) and recorded (Rerun).
    ``summary['sorted_fraction']`` is the first method's; ``summary['methods']`` has all.
    """
    from tqdm import tqdm

    from rapnet.io.recording import open_recorder

    out = {"episodes": episodes, "seed": seed, "bricks_per_episode": bricks, "methods": {}}
    bar = tqdm(total=episodes * len(methods), desc="pick episodes", unit="ep", disable=None)
    for mi, method in enumerate(methods):
        eps = []
        for k in range(episodes):
            first = mi == 0 and k == 0
            recorder = open_recorder(record) if first else None
            if log is not None:
                log(f"-- {method}, episode {k + 1}/{episodes} (seed {seed + k})")
            try:
                res, wall = run_episode(method, seed + k, bricks, cell_path, perception_path, max_picks,
                                        recorder=recorder, log=log)
            finally:
                if recorder is not None:
                    recorder.close()
            if first and res.frames:
                from rapnet.io.media import write_strip, write_video

                if strip:
                    # each look at its own size (the tray, enlarged: PickLoop._view), up to 640 columns
                    out["strip"] = str(write_strip(res.frames, strip, width=min(640, res.frames[0].shape[1])))
                if video:
                    out["video"] = str(write_video(res.frames, video))
                if record:
                    out["record"] = record
            eps.append({"seed": seed + k, "score": res.score, "looks": res.looks, "stop_reason": res.stop_reason,
                        "timings": {k2: round(v, 3) for k2, v in res.timings.items()}, "wall_s": round(wall, 2),
                        "picks": [_pick_dict(r) for r in res.picks]})
            bar.update(1)
            bar.set_postfix_str(f"{method}: {res.score.get('sorted', 0)}/{res.score.get('bricks', 0)} sorted")
        out["methods"][method] = {**_aggregate(eps), "episode_results": eps}
    bar.close()
    first = out["methods"][methods[0]]
    out["method"] = methods[0]
    out["sorted_fraction"] = first["sorted_fraction"]
    return out


def format_summary(summary: dict) -> str:
    """The per-method table of a :func:`run_pick_bench` summary."""
    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    lines = [f"pick: {summary['episodes']} episode(s) from seed {summary['seed']}, simulated cell",
             f"{'method':<16} {'sorted':>9} {'fraction':>8} {'pos err mm (med/p90)':>21} {'cycle s':>8} "
             f"{'percep s':>8}  failures"]
    for m, s in summary["methods"].items():
        fails = ", ".join(f"{k} {v}" for k, v in sorted(s["failures"].items())) or "none"
        lines.append(f"{m:<16} {s['sorted']:>4}/{s['bricks']:<4} {s['sorted_fraction']:>8.3f} "
                     f"{f(s['median_position_error_mm'], '.1f'):>10} / {f(s['p90_position_error_mm'], '.1f'):<8} "
                     f"{f(s['cycle_time_per_brick_s'], '.2f'):>8} {f(s['perception_s_per_look'], '.2f'):>8}  {fails}")
    return "\n".join(lines)
