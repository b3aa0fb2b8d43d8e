"""The benchmark: stereo methods x datasets -> result rows, summaries, tables and plots.

* :mod:`rapnet.bench.peers`: methods by name (OpenCV BM/SGBM, ELAS, rapnet presets) and
  :func:`register_method` for more (learned matchers).
* :mod:`rapnet.bench.core`: runs methods interleaved per scene, times only the matching.
* :mod:`rapnet.bench.suites`: generated pairs with exact ground truth (robustness suite).
* :mod:`rapnet.bench.report`: Markdown tables and the error-against-time plot.
* :mod:`rapnet.bench.speed`: the speed suite (ONNX, torch, SAD, SGBM; full frame and ROI).
* measurement programs, run with ``python -m``: :mod:`rapnet.bench.sgm` (SGM alone),
  :mod:`rapnet.bench.census_sgm` (the fused census-SGM stage by stage),
  :mod:`rapnet.bench.rectify` (cv2 and kornia rectification).
"""

from rapnet.bench.core import machine_info, run_bench, summarize, to_json, write_json
from rapnet.bench.peers import get_method, known_methods, register_method
from rapnet.bench.report import markdown_report, write_markdown, write_plot
from rapnet.bench.suites import make_suite, robustness_suite

__all__ = [
    "machine_info", "run_bench", "summarize", "to_json", "write_json",
    "get_method", "known_methods", "register_method",
    "markdown_report", "write_markdown", "write_plot",
    "make_suite", "robustness_suite",
]
