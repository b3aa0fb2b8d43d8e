"""Run stereo methods over datasets: one result row per (scene, method), then summaries.

Only the matching is timed (``time.perf_counter`` around the method call); reading the
scenes and scoring happen outside the clock. Methods run interleaved per scene, in an
order that rotates from scene to scene, so load from other processes on a shared machine
falls on every method alike.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import time
from importlib import metadata
from typing import Iterable, Iterator, Mapping, Optional, Sequence

import numpy as np

from rapnet.bench.peers import Method
from rapnet.errors import ShapeError
from rapnet.io import StereoSample, atomic_write_text
from rapnet.metrics import evaluate
from rapnet.types import Disparity

__all__ = [
    "ROW_KEYS",
    "run_bench",
    "iter_results",
    "warm_up",
    "summarize",
    "machine_info",
    "to_json",
    "write_json",
]

ROW_KEYS: tuple[str, ...] = ("dataset", "scene", "method", "width", "height", "ndisp", "time_s")
"""Descriptive keys of a result row; the metric keys of :func:`rapnet.metrics.evaluate` follow."""

_NOT_AVERAGED = ("dataset", "scene", "method", "width", "height", "ndisp")


def _score(sample: StereoSample, method: str, disp: Disparity, seconds: float) -> dict:
    h, w = sample.left.shape[:2]
    if not isinstance(disp, Disparity):
        raise ShapeError(f"method {method!r} must return a Disparity, got {type(disp).__name__}")
    if disp.shape != (h, w):
        raise ShapeError(
            f"method {method!r} returned a {disp.shape} disparity for a {(h, w)} pair "
            f"(scene {sample.dataset}/{sample.name})"
        )
    row = {"dataset": sample.dataset, "scene": sample.name, "method": method,
           "width": int(w), "height": int(h), "ndisp": int(sample.ndisp), "time_s": seconds}
    if sample.gt is not None:
        row.update(evaluate(disp.data, sample.gt, sample.nonocc))
    return row


def warm_up(sample: StereoSample, methods: Mapping[str, Method], rows: int = 64) -> None:
    """Run every method once, untimed, on a strip of ``sample`` (JIT compiles, caches, pools).

    The strip keeps the full width so the sample's disparity range still fits, and is
    64 rows high because libelas aborts the process on strips of 24-40 rows.
    """
    h = min(rows, sample.left.shape[0])
    left = np.ascontiguousarray(sample.left[:h])
    right = np.ascontiguousarray(sample.right[:h])
    for method in methods.values():
        method(left, right, int(sample.ndisp))


def iter_results(samples: Iterable[StereoSample], methods: Mapping[str, Method],
                 warmup: bool = True) -> Iterator[dict]:
    """Yield one result row per (scene, method), methods interleaved per scene.

    Args:
        samples: stereo samples (with ground truth for scores; without, only times).
        methods: name -> built method ``(left, right, ndisp) -> Disparity``.
        warmup: before the first timed run, call every method once on a strip of the
            first sample (:func:`warm_up`), so one-off costs (numba compilation, thread
            pools) are not charged to the first scene.
    """
    names = list(methods)
    for i, sample in enumerate(samples):
        if i == 0 and warmup:
            warm_up(sample, methods)
        k = i % len(names)
        for name in names[k:] + names[:k]:
            t0 = time.perf_counter()
            disp = methods[name](sample.left, sample.right, int(sample.ndisp))
            seconds = time.perf_counter() - t0
            yield _score(sample, name, disp, seconds)


def run_bench(
    samples: Iterable[StereoSample],
    methods: Mapping[str, Method],
    total: Optional[int] = None,
    progress: bool = True,
    warmup: bool = True,
) -> list[dict]:
    """All result rows, with a tqdm bar counting (scene, method) runs.

    Args:
        samples: stereo samples, read lazily is fine.
        methods: name -> built method.
        total: number of samples, for the bar's length, if known.
        progress: show the bar (on stderr).
        warmup: one untimed call per method first (see :func:`iter_results`).

    Returns:
        Rows in scene order, methods in the order given within each scene.
    """
    from tqdm import tqdm

    n = None if total is None else total * len(methods)
    rows = []
    with tqdm(total=n, desc="bench", unit="run", disable=not progress) as bar:
        for row in iter_results(samples, methods, warmup=warmup):
            rows.append(row)
            bar.set_postfix_str(f"{row['dataset']}/{row['scene']} {row['method']}", refresh=False)
            bar.update(1)
    order = {m: i for i, m in enumerate(methods)}
    keyed = [(i // len(order), order[r["method"]], r) for i, r in enumerate(rows)]
    return [r for _, _, r in sorted(keyed, key=lambda k: k[:2])]


def _mean(values: Sequence[float]) -> float:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    return float(np.mean(vals)) if vals else float("nan")


def summarize(rows: Sequence[dict]) -> list[dict]:
    """Per (dataset, method): the mean over scenes of every numeric key, and s/MPix.

    ``s_per_mpix`` is total matching time over total megapixels; ``n_scenes`` counts
    the scenes. A ``*_nonocc`` key is averaged over the scenes that have a mask.
    """
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["dataset"], r["method"]), []).append(r)
    out = []
    for (dataset, method), rs in groups.items():
        s = {"dataset": dataset, "method": method, "n_scenes": len(rs)}
        keys = [k for k in dict.fromkeys(k for r in rs for k in r) if k not in _NOT_AVERAGED]
        for k in keys:
            s[k] = _mean([r[k] for r in rs if k in r])
        mpix = sum(r["width"] * r["height"] for r in rs) / 1e6
        s["s_per_mpix"] = sum(r["time_s"] for r in rs) / mpix
        out.append(s)
    return out


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(dist: str) -> Optional[str]:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info(load_start: Optional[tuple[float, ...]] = None) -> dict:
    """CPU, cores, library versions, load averages and date of this run.

    Args:
        load_start: ``os.getloadavg()`` taken when the run began (now if omitted).
    """
    import cv2

    load_now = tuple(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "torch": _version("torch"),
        "pyelas": _version("pyelas"),
        "load_avg_start": list(load_start if load_start is not None else load_now or ()),
        "load_avg_end": list(load_now or ()),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def _clean(value):
    """NaN/inf -> None so the JSON is standard; numpy scalars -> Python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def to_json(rows: Sequence[dict], summary: Sequence[dict], machine: dict) -> str:
    """The benchmark document: ``{"results", "summary", "machine"}``; NaN written as null."""
    doc = {"results": list(rows), "summary": list(summary), "machine": machine}
    return json.dumps(_clean(doc), indent=1, allow_nan=False) + "\n"


def write_json(path, rows: Sequence[dict], summary: Sequence[dict], machine: dict) -> None:
    """Write the benchmark document atomically."""
    atomic_write_text(path, to_json(rows, summary, machine))
