"""Benchmark reports: Markdown tables and the error-against-time plot."""

from __future__ import annotations

import math
import os
from typing import Sequence

from rapnet.io import atomic_path, atomic_write_text

__all__ = ["SUMMARY_COLUMNS", "markdown_summary", "markdown_per_scene", "markdown_report",
           "write_markdown", "write_plot"]

SUMMARY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("bad_0.5", "bad-0.5 %"), ("bad_1", "bad-1 %"), ("bad_2", "bad-2 %"), ("bad_4", "bad-4 %"),
    ("bad_2_nonocc", "bad-2 nonocc %"), ("d1", "D1 %"), ("epe", "EPE px"), ("rmse", "RMSE px"),
    ("ssim", "SSIM"), ("density", "density %"), ("s_per_mpix", "s/MPix"),
)
"""(key, header) of the summary table's metric columns."""


def _fmt(value, key: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if key in ("ssim",):
        return f"{value:.3f}"
    if key == "s_per_mpix":
        return f"{value:.3f}" if value < 1 else f"{value:.2f}"
    return f"{value:.2f}" if key in ("epe", "rmse") else f"{value:.1f}"


def markdown_summary(summary: Sequence[dict]) -> str:
    """One row per (dataset, method): means over scenes (columns without data are left out)."""
    cols = [(k, h) for k, h in SUMMARY_COLUMNS if any(k in s for s in summary)]
    lines = ["| dataset | method | scenes | " + " | ".join(h for _, h in cols) + " |",
             "|---|---|---:|" + "---:|" * len(cols)]
    for s in summary:
        cells = [_fmt(s.get(k), k) for k, _ in cols]
        lines.append(f"| {s['dataset']} | {s['method']} | {s.get('n_scenes', '')} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown_per_scene(rows: Sequence[dict], dataset: str, key: str = "bad_2") -> str:
    """Scenes x methods table of one metric for one dataset."""
    rs = [r for r in rows if r["dataset"] == dataset]
    methods = list(dict.fromkeys(r["method"] for r in rs))
    scenes = list(dict.fromkeys(r["scene"] for r in rs))
    value = {(r["scene"], r["method"]): r.get(key) for r in rs}
    lines = [f"| {dataset} ({key}) | " + " | ".join(methods) + " |",
             "|---|" + "---:|" * len(methods)]
    for sc in scenes:
        lines.append(f"| {sc} | " + " | ".join(_fmt(value.get((sc, m)), key) for m in methods) + " |")
    return "\n".join(lines)


def markdown_report(rows: Sequence[dict], summary: Sequence[dict], machine: dict) -> str:
    """The whole Markdown report: summary, per-scene bad-2 tables, machine line."""
    parts = ["## Summary (mean over scenes; rates in % of pixels with ground truth, "
             "missing estimates count as bad)", "", markdown_summary(summary), ""]
    for dataset in dict.fromkeys(r["dataset"] for r in rows):
        parts += [f"### {dataset}: bad-2 % per scene", "", markdown_per_scene(rows, dataset), ""]
    la0 = machine.get("load_avg_start") or []
    la1 = machine.get("load_avg_end") or []
    parts.append(
        f"Machine: {machine.get('cpu')}, {machine.get('cores')} cores, Python "
        f"{machine.get('python')}, numpy {machine.get('numpy')}, OpenCV {machine.get('opencv')}, "
        f"torch {machine.get('torch')}; load average {la0[:1]} -> {la1[:1]} (1 min); "
        f"{machine.get('date')}. Shared machine: times are noisy."
    )
    return "\n".join(parts) + "\n"


def write_markdown(path: str | os.PathLike, text: str) -> None:
    """Write the report atomically."""
    atomic_write_text(path, text)


def write_plot(path: str | os.PathLike, summary: Sequence[dict], key: str = "bad_2") -> None:
    """bad-2 (%) against s/MPix (log scale): one colour per method, one marker per dataset.

    Written atomically as PNG with matplotlib's Agg backend (no display needed).
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    methods = list(dict.fromkeys(s["method"] for s in summary))
    datasets = list(dict.fromkeys(s["dataset"] for s in summary))
    markers = "osD^v<>pX*h"
    fig = Figure(figsize=(7, 4.5), dpi=120)
    ax = fig.add_subplot(1, 1, 1)
    cmap = matplotlib.colormaps["tab10"]
    for s in summary:
        y, x = s.get(key), s.get("s_per_mpix")
        if y is None or x is None or not (math.isfinite(y) and math.isfinite(x)) or x <= 0:
            continue
        ax.scatter(x, y, color=cmap(methods.index(s["method"]) % 10),
                   marker=markers[datasets.index(s["dataset"]) % len(markers)], s=50)
    for i, m in enumerate(methods):
        ax.scatter([], [], color=cmap(i % 10), marker="o", label=m)
    for j, d in enumerate(datasets):
        ax.scatter([], [], color="grey", marker=markers[j % len(markers)], label=d)
    ax.set_xscale("log")
    ax.set_xlabel("seconds per megapixel (log)")
    ax.set_ylabel(f"{key.replace('_', '-')} % (lower is better)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
