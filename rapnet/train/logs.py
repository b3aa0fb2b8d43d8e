"""Metrics logging: JSONL and CSV (rewritten atomically) and a plot of the curves."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from rapnet.io.atomic import atomic_path, atomic_write_text

__all__ = ["MetricsLog"]


class MetricsLog:
    """Rows of metrics (dicts with a ``step``), kept in memory and on disk.

    Files in ``out_dir``: ``metrics.jsonl``, ``metrics.csv`` (union of all columns) and
    ``curves.png`` (training loss and validation bad-2 against the step).
    """

    def __init__(self, out_dir: str | Path, resume: bool = False) -> None:
        self.dir = Path(out_dir)
        self.rows: list[dict] = []
        jl = self.dir / "metrics.jsonl"
        if resume and jl.is_file():
            self.rows = [json.loads(line) for line in jl.read_text().splitlines() if line.strip()]

    def truncate(self, step: int) -> None:
        """Drop rows after ``step`` (a resumed run redoes them)."""
        self.rows = [r for r in self.rows if r.get("step", 0) <= step]

    def append(self, row: dict) -> None:
        self.rows.append(dict(row))
        self.flush()

    def flush(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.dir / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in self.rows))
        cols: list[str] = []
        for r in self.rows:
            cols += [k for k in r if k not in cols]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols)
        w.writeheader()
        w.writerows(self.rows)
        atomic_write_text(self.dir / "metrics.csv", buf.getvalue())

    def plot(self) -> Path:
        """Write ``curves.png``; returns its path."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
        tr = [r for r in self.rows if "loss" in r]
        a.plot([r["step"] for r in tr], [r["loss"] for r in tr], lw=0.8, label="train loss")
        a.set_xlabel("step"), a.set_ylabel("loss"), a.legend(), a.grid(alpha=0.3)
        keys = sorted({k for r in self.rows for k in r if k.endswith("bad2")})
        for k in keys:
            pts = [(r["step"], r[k]) for r in self.rows if k in r and not math.isnan(r[k])]
            if pts:
                b.plot(*zip(*pts), marker=".", label=k)
        b.set_xlabel("step"), b.set_ylabel("bad-2"), b.grid(alpha=0.3)
        if keys:
            b.legend(fontsize=7)
        fig.tight_layout()
        path = self.dir / "curves.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=90)
        plt.close(fig)
        return path
