"""Dataset writer: samples in the rapnet layout, atomic, resumable, in worker processes.

Layout of ``<out>/<NNNNNN>/`` (the layout of shared/data/stereo plus rendered extras):
``left.png, right.png`` (8-bit, BGR on disk as OpenCV writes), ``gt.pfm`` (LEFT
disparity, +inf unknown), ``nonocc.png`` (255 = visible in both views), ``meta.json``,
``masks.png`` (uint16 instance ids), ``objects.json``, and the extras (``EXTRAS``):
``gt_right.pfm`` (RIGHT disparity, x_left = x_right + d) and ``depth.pfm`` (left z in
metres, +inf unknown; right depth is f*b/gt_right). ``<out>/rig.yaml`` holds the rig
and ``<out>/render.json`` the run (family, seed, size); both are checked on resume.

A sample is written into ``<out>/.partial/<name>.<pid>/`` and renamed into place, so a
folder ``<out>/<name>`` is always complete; finished samples are skipped on resume.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import time
from pathlib import Path

import cv2
import numpy as np

from rapnet.errors import ConfigError, DatasetError
from rapnet.render.rig import RenderRig

__all__ = ["EXTRAS", "ALL_EXTRAS", "sample_name", "write_png", "write_sample", "prepare_output", "render_dataset", "pending_indices"]

_RUN_KEYS = ("family", "seed", "width", "height", "scene_config")

#: Optional files of a sample (each ~1.2 MB at 640x480): right disparity, left depth.
EXTRAS = ("gt_right", "depth")
#: Every extra a run may ask for: also the unrectified pair (``raw_*``, see rapnet.render.distort).
ALL_EXTRAS = EXTRAS + ("raw",)


def sample_name(index: int) -> str:
    return f"{int(index):06d}"


# zlib level 1 with run-length matching after the Paeth filter: faster and smaller than
# plain level 1 on rendered views (lossless either way; docs/performance.md)
_PNG_OPTS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
             cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_PAETH]


def write_png(path: Path, img: np.ndarray) -> None:
    """Write ``img`` (uint8 or uint16) losslessly as PNG; DatasetError if OpenCV cannot."""
    if not cv2.imwrite(str(path), img, _PNG_OPTS):
        raise DatasetError(f"OpenCV could not write {path}")


def write_sample(out: Path, index: int, sample, extras=EXTRAS) -> Path:
    """Write ``sample`` as ``out/<name>`` atomically (temp folder + rename).

    ``extras`` names the optional files to write (a subset of :data:`EXTRAS`).
    """
    from rapnet.io import atomic_folder
    from rapnet.io.pfm import encode_pfm

    out = Path(out)
    final = out / sample_name(index)
    # another worker that finished it first keeps its own
    with atomic_folder(final, out / ".partial" / f"{sample_name(index)}.{os.getpid()}") as tmp:
        write_png(tmp / "left.png", np.ascontiguousarray(sample.left[..., ::-1]))
        write_png(tmp / "right.png", np.ascontiguousarray(sample.right[..., ::-1]))
        (tmp / "gt.pfm").write_bytes(encode_pfm(sample.gt))
        if "gt_right" in extras:
            (tmp / "gt_right.pfm").write_bytes(encode_pfm(sample.gt_right))
        if "depth" in extras:
            (tmp / "depth.pfm").write_bytes(encode_pfm(sample.depth))
        if "raw" in extras and sample.raw is not None:
            from rapnet.io import save_calibration

            write_png(tmp / "raw_left.png", np.ascontiguousarray(sample.raw["left"][..., ::-1]))
            write_png(tmp / "raw_right.png", np.ascontiguousarray(sample.raw["right"][..., ::-1]))
            (tmp / "raw_depth.pfm").write_bytes(encode_pfm(sample.raw["depth"]))
            save_calibration(tmp / "raw_calib.yaml", sample.raw["calib"])
        write_png(tmp / "nonocc.png", np.where(sample.nonocc, 255, 0).astype(np.uint8))
        write_png(tmp / "masks.png", sample.masks.astype(np.uint16))
        (tmp / "objects.json").write_text(json.dumps(sample.objects, indent=1))
        (tmp / "meta.json").write_text(json.dumps(sample.meta, indent=1))
    return final


def _rig_matches(a, b: RenderRig) -> bool:
    return (a.width, a.height) == (b.width, b.height) and abs(a.focal_px - b.focal_px) < 1e-6 * b.focal_px \
        and abs(a.baseline_m - b.baseline_m) < 1e-9


def prepare_output(out: Path, rig: RenderRig, run: dict) -> None:
    """Create ``out`` or check that it holds this rig's and this run's data.

    Raises:
        DatasetError: ``out`` holds another rig's (or another run's) samples.
    """
    from rapnet.io import load_calibration, save_calibration

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rig_file, run_file = out / "rig.yaml", out / "render.json"
    has_samples = any((c / "meta.json").is_file() for c in out.iterdir() if c.is_dir() and not c.name.startswith("."))
    if rig_file.is_file():
        old = RenderRig.from_calibration(load_calibration(rig_file), str(rig_file))
        if not _rig_matches(old, rig):
            raise DatasetError(
                f"{out} holds data of another rig ({old.width}x{old.height}, f={old.focal_px:.3f} px, "
                f"b={old.baseline_m:.4f} m), not of this one ({rig.width}x{rig.height}, f={rig.focal_px:.3f} px, "
                f"b={rig.baseline_m:.4f} m); choose another --out"
            )
    elif has_samples:
        raise DatasetError(f"{out} holds samples but no rig.yaml; choose another --out")
    if run_file.is_file():
        old_run = json.loads(run_file.read_text())
        diff = [k for k in _RUN_KEYS if old_run.get(k) != run.get(k)]
        if diff:
            raise DatasetError(
                f"{out} holds a different run ({', '.join(f'{k}={old_run.get(k)!r}' for k in diff)}; "
                f"now {', '.join(f'{k}={run.get(k)!r}' for k in diff)}); choose another --out"
            )
    if not rig_file.is_file():
        save_calibration(rig_file, rig.calibration())
    if not run_file.is_file():
        from rapnet.io import atomic_write_text

        atomic_write_text(run_file, json.dumps(run, indent=1))
    partial = out / ".partial"
    if partial.is_dir():
        shutil.rmtree(partial, ignore_errors=True)  # leftovers of an interrupted run


def pending_indices(out: Path, count: int, start: int = 0) -> list[int]:
    """Indices in [start, start+count) whose sample folder does not exist yet."""
    return [i for i in range(start, start + count) if not (Path(out) / sample_name(i) / "meta.json").is_file()]


# ------------------------------------------------------------------------ workers
_W: dict = {}


def _init_worker(rig: RenderRig, family: str, cfg, seed: int, out: str, extras=EXTRAS, pool: bool = False) -> None:
    if pool:  # llvmpipe: one raster thread per worker process; close the renderer on exit
        os.environ.setdefault("LP_NUM_THREADS", "1")
        from multiprocessing.util import Finalize

        Finalize(None, _close_worker, exitpriority=10)
    from rapnet.render.renderer import StereoRenderer

    _W.update(rig=rig, family=family, cfg=cfg, seed=seed, out=Path(out), extras=tuple(extras), renderer=StereoRenderer(rig.width, rig.height))


def _work(index: int) -> tuple[int, dict, dict]:
    from rapnet.render.sample import render_sample

    raw = None
    if "raw" in _W["extras"]:
        from rapnet.render.distort import RawConfig

        raw = RawConfig()
    s = render_sample(_W["rig"], _W["family"], _W["cfg"], _W["seed"], index, _W["renderer"], raw=raw)
    t = time.perf_counter()
    write_sample(_W["out"], index, s, _W["extras"])
    s.times["write"] = time.perf_counter() - t
    wc = s.meta["warp_check_clean_nonocc"]
    return index, s.times, {"ratio": wc["ratio"], "mae_gt": wc["mae_gt"], "plus1px": wc["control"]["plus1px"],
                            "accepted": s.meta["accepted"], "redraws": len(s.meta["rejected_draws"])}


def _close_worker() -> None:
    r = _W.pop("renderer", None)
    if r is not None:
        r.close()


def _account(stats: dict, res: tuple) -> None:
    """Add one finished sample (from :func:`_work`) to the run's totals."""
    _, times, wc = res
    for k, v in times.items():
        stats["times"][k] = stats["times"].get(k, 0.0) + v
    stats["done"] += 1
    stats["not_accepted"] += int(not wc["accepted"])
    stats["redraws"] += wc["redraws"]
    if wc["ratio"] is not None:
        stats["worst_ratio"] = max(stats["worst_ratio"] or 0.0, wc["ratio"])
        margin = wc["plus1px"] - wc["mae_gt"]
        w = stats["worst_plus1px_margin"]
        stats["worst_plus1px_margin"] = margin if w is None else min(w, margin)


def _results(todo: list[int], workers: int, initargs: tuple):
    """Yield :func:`_work` results, in this process or in a pool of spawned workers."""
    if workers == 1:
        _init_worker(*initargs)
        try:
            for i in todo:
                yield _work(i)
        finally:
            _close_worker()
        return
    pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=initargs + (True,))
    try:
        yield from pool.imap_unordered(_work, todo, chunksize=1)
        pool.close()  # workers exit normally and close their renderers
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def render_dataset(rig: RenderRig, family: str, cfg, out, count: int, seed: int = 0, workers: int = 1,
                   start: int = 0, progress: bool = True, scene_config: str = "default", extras=EXTRAS) -> dict:
    """Render samples ``start .. start+count-1`` into ``out``; returns timing totals.

    Returns:
        dict: ``done``, ``skipped``, ``times`` (seconds per stage summed over samples),
        ``wall_s``, ``worst_ratio`` and ``worst_plus1px_margin`` (warp check),
        ``redraws`` and ``not_accepted`` (see AcceptConfig).
    Raises:
        ConfigError: ``count`` < 1, ``workers`` < 1 or unknown extras.
        DatasetError: ``out`` holds another rig's or run's data.
        RenderError: no OpenGL context (names the backends tried and what to install).
    """
    from tqdm import tqdm

    from rapnet.render.gl import select_backend

    if int(count) < 1:
        raise ConfigError(f"count must be at least 1, got {count}")
    if int(workers) < 1:
        raise ConfigError(f"workers must be at least 1, got {workers}")
    bad = sorted(set(extras) - set(ALL_EXTRAS))
    if bad:
        raise ConfigError(f"unknown extras {bad}; expected a subset of {list(ALL_EXTRAS)}")
    out = Path(out)
    run = {"family": family, "seed": int(seed), "width": rig.width, "height": rig.height, "scene_config": scene_config}
    prepare_output(out, rig, run)
    todo = pending_indices(out, count, start)
    stats = {"done": 0, "skipped": count - len(todo), "times": {}, "worst_ratio": None, "worst_plus1px_margin": None,
             "not_accepted": 0, "redraws": 0}
    if not todo:
        return stats
    select_backend()
    t0 = time.perf_counter()
    with tqdm(total=len(todo), desc=f"render {family}", unit="pair", disable=not progress) as bar:
        for res in _results(todo, int(workers), (rig, family, cfg, seed, str(out), tuple(extras))):
            _account(stats, res)
            bar.update(1)
    stats["wall_s"] = time.perf_counter() - t0
    partial = out / ".partial"
    if partial.is_dir() and not any(partial.iterdir()):
        partial.rmdir()
    return stats
