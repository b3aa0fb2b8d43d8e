"""Speed suite: the ONNX path against torch eager, SAD and OpenCV SGBM, full frame and ROI.

    python -m rapnet.bench.speed --out OUT.json [--preset luo9s,luo9c,luo9n] [--weights W.pt ...]
    rapnet bench --suite speed --json OUT.json          (the same suite from the bench CLI)

In one run, on one frame pair (a development scene resized to 640x480, or random texture):

* **full frame**: 640x480, disparities [0, 128);
* **ROI**: a box (default 224 wide, 376 high) over a 64-disparity range [16, 80), through
  :func:`rapnet.roi.match_roi` (features only where needed for the ONNX path, crops for
  the others; SGBM on the same crop with ``minDisparity``);
* **efficiency**: GFLOP/s of the feature tower on onnxruntime and torch
  (:func:`rapnet.nets.luo.tower_flops`) beside a float32 matrix product in numpy;
* **ROI stages**: the ``luo-onnx-roi`` path cut into its stages (:func:`roi_stage_calls`),
  each timed alone on the same box;
* **shipped presets**: a tower's own presets as they ship (:data:`SHIPPED_PRESETS`, e.g.
  ``luo9s-onnx-sgm`` on the full frame and ``luo9s-onnx-roi`` on the box, with their own
  SGM paths and refinement), the figures the robot PC's budget is read against.

``--size`` times another frame size; the box and both disparity ranges scale with it.

Each time is the best and the median of ``--repeat`` runs after one warm-up; methods
interleave per repeat. Without ``--weights`` the towers have random weights (timing does
not depend on the values). The machine is shared: read the load averages in the output.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

__all__ = ["matmul_gflops", "frame_pair", "time_calls", "open_graph", "roi_stage_calls", "scaled_setup",
           "run_speed", "markdown", "main", "SHIPPED_PRESETS"]

ROOT = Path(__file__).resolve().parents[2]

#: Each tower's stereo presets as they ship: (full frame, ROI).
SHIPPED_PRESETS = {"luo9s": ("luo9s-onnx-sgm", "luo9s-onnx-roi"), "luo9c": ("luo9c-onnx-sgm", "luo9c-onnx-roi"),
                   "luo9n": ("luo-onnx-sgm", "luo-onnx-roi")}


def matmul_gflops(n: int = 2048, repeat: int = 5) -> float:
    """Best GFLOP/s of an n x n float32 matrix product in numpy (its BLAS, all its threads)."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n), np.float32), rng.standard_normal((n, n), np.float32)
    a @ b
    best = min(_timed(lambda: a @ b) for _ in range(repeat))
    return 2.0 * n ** 3 / best / 1e9


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def frame_pair(size: tuple[int, int] = (640, 480), data: Optional[Path] = None):
    """(left, right, label): a development scene resized to ``size`` (W, H), or random texture."""
    import cv2

    data = data or ROOT.parent / "shared" / "data" / "stereo"
    for scene in sorted(Path(data).glob("*/*/left.png")) if Path(data).is_dir() else []:
        left, right = cv2.imread(str(scene)), cv2.imread(str(scene.parent / "right.png"))
        if left is not None and right is not None:
            rs = lambda im: cv2.resize(im, size, interpolation=cv2.INTER_AREA)  # noqa: E731
            return rs(left), rs(right), str(scene.parent.relative_to(data))
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (size[1], size[0] + 8, 3), dtype=np.uint8)
    return base[:, 8:].copy(), base[:, :-8].copy(), "random texture"


def time_calls(calls: dict[str, Callable[[], object]], repeat: int = 3) -> dict[str, dict]:
    """name -> {"best_s", "median_s"} over ``repeat`` interleaved runs after one warm-up each."""
    for fn in calls.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in calls}
    names = list(calls)
    for r in range(repeat):
        for name in names[r % len(names):] + names[:r % len(names)]:
            times[name].append(_timed(calls[name]))
    return {k: {"best_s": min(v), "median_s": statistics.median(v)} for k, v in times.items()}


def _sgbm(left, right, d_min: int, ndisp: int) -> np.ndarray:
    import cv2

    n = -(-ndisp // 16) * 16
    s = cv2.StereoSGBM_create(minDisparity=d_min, numDisparities=n, blockSize=5, P1=8 * 3 * 25,
                              P2=32 * 3 * 25, disp12MaxDiff=1, preFilterCap=63, uniquenessRatio=10,
                              speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    return s.compute(left, right)


def _sgbm_roi(left, right, box, d_min: int, d_max: int) -> np.ndarray:
    x, y, w, h = box
    x0 = max(0, x - (d_max - 1) - 2)
    y0, y1 = max(0, y - 2), min(left.shape[0], y + h + 2)
    return _sgbm(left[y0:y1, x0:x + w + 2], right[y0:y1, x0:x + w + 2], d_min, d_max - d_min)


def open_graph(path, threads: int):
    """An onnxruntime session of any ONNX file with ``threads`` intra-op threads."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def _nets(preset: str, weights: Optional[str], folder: Path):
    """(torch net, onnx path, label) of a preset: given weights, shipped ones, or random."""
    from rapnet.nets.luo import LuoNet
    from rapnet.nets.onnx_export import export_onnx
    from rapnet.nets.weights import WEIGHTS_DIR, load_weights

    if weights:
        net, label = load_weights(weights), Path(weights).name
    elif (WEIGHTS_DIR / f"{preset}.safetensors").is_file():
        net, label = load_weights(WEIGHTS_DIR / f"{preset}.safetensors"), "shipped"
    else:
        net, label = LuoNet(preset).eval(), "random init"
    path = export_onnx(net, folder / f"{preset}.onnx")
    return net, path, label


def roi_stage_calls(matcher, left, right, box, d_min: int, d_max: int) -> dict[str, Callable[[], object]]:
    """The stages of :func:`rapnet.roi.match_roi` for a ``luo-onnx`` preset, as separate calls.

    On the region ``match_roi`` cuts (:func:`rapnet.roi.region_windows`, the narrow-box
    widening included): "features" (left window and right columns on onnxruntime),
    "cost" (correlation to the preset's cost with its box mean and scale, one pass) and
    "optimise + refine" (:meth:`rapnet.stereo.StereoMatcher.optimise` on the region
    volume: for SGM presets the fused sweeps, winners, subpixel and LR check, then the
    map steps), each on what the previous one produced, so their sum is the path's work
    without its glue. "cost" returns the region volume, "optimise + refine" the
    region's :class:`~rapnet.types.Disparity`.
    """
    from rapnet.roi import _onnx_margin, chain_margin, check_box, onnx_cost, region_windows
    from rapnet.runtime.correlation import correlation_cost
    from rapnet.runtime.cost import _volume
    from rapnet.runtime.session import image_stats

    cfg = matcher.config
    cost = onnx_cost(matcher)
    L, R = matcher.prepare(left, right)
    H, W = L.shape[:2]
    b = check_box(box, (H, W))
    m = _onnx_margin(cfg, chain_margin(cfg, d_min, d_max))
    (lx0, y0, w, h), (r0, r1) = region_windows(b, m, (H, W), d_min, d_max)
    lx1, y1 = lx0 + w, y0 + h
    c = cost.model.in_channels
    sl, sr = image_stats(L, c), image_stats(R, c)
    state: dict = {}

    def features():
        state["fl"] = cost._window_features(L, sl, lx0, lx1, y0, y1)
        state["fr"] = cost._window_features(R, sr, r0, r1, y0, y1)

    row_max = np.empty(h, np.float32)
    ranges = cost.region_ranges(w, lx0, (r0, r1), W, d_min, d_max)
    region = np.ascontiguousarray(L[y0:y1, lx0:lx1])

    def cost_step():
        state["cv"] = cv = _volume(correlation_cost(state["fl"], state["fr"], d_min, d_max, cost.output, cost.scale,
                                               cost.block, right_x0=r0 - lx0, right_limits=(-lx0, W - lx0),
                                               aggregate=cost.aggregate, row_max=row_max), d_min)
        return cv

    def optimise_step():
        return matcher.optimise(state["cv"], region, x0=lx0, cap=float(row_max.max()), ranges=ranges)

    return {"features": features, "cost": cost_step, "optimise + refine": optimise_step}


def _time_stages(calls: dict[str, Callable[[], object]], repeat: int) -> dict[str, dict]:
    """Each stage after the previous one (they feed each other), ``repeat`` rounds after a warm-up."""
    times: dict[str, list[float]] = {k: [] for k in calls}
    for r in range(repeat + 1):
        for name, fn in calls.items():
            t = _timed(fn)
            if r:
                times[name].append(t)
    return {k: {"best_s": min(v), "median_s": statistics.median(v)} for k, v in times.items()}


def scaled_setup(size: tuple[int, int]) -> dict:
    """Box, ROI range and full-frame range of the suite, scaled from 640x480 to ``size`` (W, H)."""
    sx, sy = size[0] / 640.0, size[1] / 480.0
    box = (round(208 * sx), round(52 * sy), max(1, round(224 * sx)), max(1, round(376 * sy)))
    lo, hi = round(16 * sx), max(round(16 * sx) + 2, round(80 * sx))
    return {"box": box, "roi_range": (lo, hi), "full_ndisp": max(2, round(128 * sx))}


def run_speed(presets: list[str], weights: dict[str, str], threads: int = 2, repeat: int = 3,
              box: tuple[int, int, int, int] = (208, 52, 224, 376), roi_range: tuple[int, int] = (16, 80),
              full_ndisp: int = 128, size: tuple[int, int] = (640, 480)) -> dict:
    """Every timing of the suite in one run (see the module docstring); a JSON-able dict.

    OpenMP threads wait passively (``OMP_WAIT_POLICY=PASSIVE`` unless set) from before
    torch loads its OpenMP runtime: spinning torch threads otherwise take the cores from
    the ONNX path timed next in the same process (the deployed path has no torch). Set
    ``OMP_WAIT_POLICY=ACTIVE`` to time torch with spinning threads. What it changed:
    docs/performance.md.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch

    from rapnet.nets.luo import prepare_image, tower_flops
    from rapnet.nets.onnx_export import export_graph_correlation
    from rapnet.nets.weights import save_weights
    from rapnet.runtime.correlation import correlation_cost
    from rapnet.roi import match_roi
    from rapnet.runtime.session import open_model
    from rapnet.stereo import StereoMatcher

    torch.set_num_threads(threads)
    left, right, scene = frame_pair(tuple(size))
    H, W = left.shape[:2]
    load0 = os.getloadavg()
    doc = {"scene": scene, "size": [W, H], "full_ndisp": full_ndisp, "box": list(box),
           "roi_range": list(roi_range), "threads": threads, "repeat": repeat,
           "matmul_gflops": matmul_gflops(), "presets": {}}
    a, b = roi_range
    sad = StereoMatcher.from_preset("sad")
    with tempfile.TemporaryDirectory() as tmp:
        for preset in presets:
            net, path, label = _nets(preset, weights.get(preset), Path(tmp))
            ow = StereoMatcher.from_preset("luo-onnx-wta", cost={"model": str(path), "threads": threads})
            og = StereoMatcher.from_preset("luo-onnx-sgm", cost={"model": str(path), "threads": threads})
            # the tracking chain: SGM + subpixel only (no LR check: its exact margin needs
            # features of d_max - 1 more columns on the left and D - 1 on the right)
            lean = StereoMatcher.from_preset("luo-onnx-sgm", cost={"model": str(path), "threads": threads},
                                             refine=[{"name": "subpixel"}])
            roi_preset = StereoMatcher.from_preset("luo-onnx-roi", cost={"model": str(path), "threads": threads})
            roi_lean = StereoMatcher.from_preset("luo-onnx-roi", cost={"model": str(path), "threads": threads},
                                                 refine=[{"name": "subpixel"}])
            wfile = save_weights(Path(tmp) / f"{preset}.safetensors", net)
            tw = StereoMatcher.from_preset("luo-wta", cost={"weights": str(wfile), "preset": preset,
                                                            "threads": threads})
            feats = open_model(path, threads)
            x = prepare_image(left, net.preset.in_channels)
            xn = x.numpy()
            fl = feats.run(xn)[0]
            fr = feats.run(prepare_image(right, net.preset.in_channels).numpy())[0]
            graph = open_graph(export_graph_correlation(Path(tmp) / "corr.onnx", fl.shape[0], H, W,
                                                        full_ndisp), threads)
            gin = {"fl": fl[None], "fr": fr[None]}

            def torch_tower():
                with torch.no_grad():
                    net(x)

            calls = {
                "onnx features": lambda: feats.run(xn),
                "torch features": torch_tower,
                "corr numpy fused": lambda: correlation_cost(fl, fr, 0, full_ndisp),
                "corr numpy blas": lambda: correlation_cost(fl, fr, 0, full_ndisp, method="blas"),
                "corr in-graph": lambda: graph.run(None, gin),
                "full onnx-wta": lambda: ow.compute(left, right, 0, full_ndisp),
                "full onnx-sgm": lambda: og.compute(left, right, 0, full_ndisp),
                "full torch-wta": lambda: tw.compute(left, right, 0, full_ndisp),
                "roi onnx-wta": lambda: match_roi(ow, left, right, box, a, b),
                "roi onnx-sgm": lambda: match_roi(og, left, right, box, a, b),
                "roi onnx-sgm lean": lambda: match_roi(lean, left, right, box, a, b),
                "full onnx-roi": lambda: roi_preset.compute(left, right, 0, full_ndisp),
                "roi onnx-roi": lambda: match_roi(roi_preset, left, right, box, a, b),
                "roi onnx-roi lean": lambda: match_roi(roi_lean, left, right, box, a, b),
                "roi torch-wta": lambda: match_roi(tw, left, right, box, a, b),
            }
            if preset in SHIPPED_PRESETS:
                full_name, roi_name = SHIPPED_PRESETS[preset]
                spec = {"model": str(path), "threads": threads}
                shipped_full = StereoMatcher.from_preset(full_name, cost=spec)
                shipped_roi = StereoMatcher.from_preset(roi_name, cost=spec)
                calls["full shipped"] = lambda: shipped_full.compute(left, right, 0, full_ndisp)
                calls["roi shipped"] = lambda: match_roi(shipped_roi, left, right, box, a, b)
            res = time_calls(calls, repeat)
            res["roi stages"] = _time_stages(roi_stage_calls(roi_preset, left, right, box, a, b), repeat)
            flops = tower_flops(net.preset, H, W)
            res["gflops_onnx"] = flops / res["onnx features"]["best_s"] / 1e9
            res["gflops_torch"] = flops / res["torch features"]["best_s"] / 1e9
            res["weights"] = label
            if preset in SHIPPED_PRESETS:
                res["shipped"] = list(SHIPPED_PRESETS[preset])
            doc["presets"][preset] = res
    doc["classical"] = time_calls({
        "full sad": lambda: sad.compute(left, right, 0, full_ndisp),
        "full sgbm": lambda: _sgbm(left, right, 0, full_ndisp),
        "roi sad": lambda: match_roi(sad, left, right, box, a, b),
        "roi sgbm": lambda: _sgbm_roi(left, right, box, a, b),
    }, repeat)
    doc["load_avg"] = {"start": list(load0), "end": list(os.getloadavg())}
    doc["cpu"] = _cpu()
    return doc


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip() + f" ({os.cpu_count()} cores)"
    except OSError:
        pass
    return f"{os.cpu_count()} cores"


def markdown(doc: dict) -> str:
    """The suite's tables as Markdown (milliseconds, best / median)."""
    ms = lambda t: f"{1000 * t['best_s']:.0f} / {1000 * t['median_s']:.0f}"  # noqa: E731
    x, y, w, h = doc["box"]
    lines = [f"Frame {doc['size'][0]}x{doc['size'][1]} ({doc['scene']}), full range [0, {doc['full_ndisp']}); "
             f"ROI box {w}x{h} (w x h) at ({x}, {y}), range [{doc['roi_range'][0]}, {doc['roi_range'][1]}); "
             f"{doc['threads']} threads, best / median of {doc['repeat']} runs, ms. CPU {doc['cpu']}, "
             f"load average {doc['load_avg']['start'][0]:.1f} -> {doc['load_avg']['end'][0]:.1f} (shared machine).", "",
             "| preset (weights) | method | full frame | ROI |", "|---|---|---|---|"]
    for p, r in doc["presets"].items():
        for m in ("onnx-wta", "onnx-sgm", "torch-wta"):
            lines.append(f"| {p} ({r['weights']}) | {m} | {ms(r['full ' + m])} | {ms(r['roi ' + m])} |")
        lines.append(f"| {p} ({r['weights']}) | onnx-sgm lean (SGM + subpixel) | - | {ms(r['roi onnx-sgm lean'])} |")
        lines.append(f"| {p} ({r['weights']}) | onnx-roi (luo-onnx-roi: 4-path SGM, luo-onnx-sgm's refinement, "
                     f"LR check in the box) | {ms(r['full onnx-roi'])} | {ms(r['roi onnx-roi'])} |")
        lines.append(f"| {p} ({r['weights']}) | onnx-roi lean (4-path SGM + subpixel) | - | "
                     f"{ms(r['roi onnx-roi lean'])} |")
    c = doc["classical"]
    lines.append(f"| - | SAD 9x9 WTA | {ms(c['full sad'])} | {ms(c['roi sad'])} |")
    lines.append(f"| - | OpenCV SGBM 3-way | {ms(c['full sgbm'])} | {ms(c['roi sgbm'])} |")
    shipped = {p: r for p, r in doc["presets"].items() if "full shipped" in r}
    if shipped:
        mp = doc["size"][0] * doc["size"][1] / 1e6
        lines += ["", "The shipped presets as they run (full frame: its own SGM and refinement; ROI: the box's "
                  "preset through `match_roi`), ms and seconds per megapixel of the best run:", "",
                  "| tower (weights) | full-frame preset | full frame | s/MP | ROI preset | ROI |", "|---|---|---|---|---|---|"]
        for p, r in shipped.items():
            full_name, roi_name = r["shipped"]
            lines.append(f"| {p} ({r['weights']}) | {full_name} | {ms(r['full shipped'])} | "
                         f"{r['full shipped']['best_s'] / mp:.2f} | {roi_name} | {ms(r['roi shipped'])} |")
    lines += ["", f"numpy float32 2048^2 matmul: {doc['matmul_gflops']:.1f} GFLOP/s", "",
              "| preset | tower onnx ms | GFLOP/s onnx | tower torch ms | GFLOP/s torch |", "|---|---|---|---|---|"]
    for p, r in doc["presets"].items():
        lines.append(f"| {p} | {ms(r['onnx features'])} | {r['gflops_onnx']:.1f} | {ms(r['torch features'])} | "
                     f"{r['gflops_torch']:.1f} |")
    lines += ["", f"Correlation of {doc['size'][0]}x{doc['size'][1]} features over {doc['full_ndisp']} disparities to -log softmax costs, ms:", "",
              "| preset | numpy fused (default) | numpy blas | inside the ONNX graph |", "|---|---|---|---|"]
    for p, r in doc["presets"].items():
        lines.append(f"| {p} | {ms(r['corr numpy fused'])} | {ms(r['corr numpy blas'])} | {ms(r['corr in-graph'])} |")
    stages = [n for n in next(iter(doc["presets"].values()), {}).get("roi stages", {})]
    if stages:
        lines += ["", "Stages of the luo-onnx-roi ROI path, each timed alone on the box, ms:", "",
                  "| preset | " + " | ".join(stages) + " | sum of bests |", "|---|" + "---|" * (len(stages) + 1)]
        for p, r in doc["presets"].items():
            st = r["roi stages"]
            total = 1000 * sum(st[n]["best_s"] for n in stages)
            lines.append(f"| {p} | " + " | ".join(ms(st[n]) for n in stages) + f" | {total:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="ONNX vs torch vs SAD vs SGBM timings, full frame and ROI")
    p.add_argument("--out", required=True, help="JSON results (a .md table is written beside it)")
    p.add_argument("--preset", default="luo9s,luo9c,luo9n", help="comma-separated network presets")
    p.add_argument("--weights", action="append", default=[], metavar="PRESET=FILE",
                   help="weights of a preset (default: shipped, else random init)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--size", default="640x480", metavar="WxH",
                   help="frame size (default 640x480); the box and disparity ranges scale with it")
    p.add_argument("--quiet", action="store_true", help="no table on stdout")
    args = p.parse_args(argv)
    from rapnet.errors import ConfigError
    from rapnet.io import atomic_write_text

    try:
        size = tuple(int(v) for v in args.size.lower().split("x"))
        weights = dict(w.split("=", 1) for w in args.weights)
    except ValueError:
        raise ConfigError(f"expected --size WxH and --weights PRESET=FILE, got {args.size!r}, {args.weights}") from None
    if len(size) != 2 or min(size) < 32:
        raise ConfigError(f"--size must be WxH with both sides >= 32 pixels, got {args.size!r}")
    doc = run_speed([s for s in args.preset.split(",") if s], weights, args.threads, args.repeat,
                    size=size, **scaled_setup(size))
    atomic_write_text(args.out, json.dumps(doc, indent=1) + "\n")
    text = markdown(doc)
    atomic_write_text(str(Path(args.out).with_suffix(".md")), text)
    if not args.quiet:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
