"""The feature tower on onnxruntime's CPU provider, without torch.

:class:`FeatureModel` opens a model written by :func:`rapnet.nets.onnx_export.export_onnx`,
reads its metadata (preset, receptive field, channels) and turns images into features.
:func:`normalize_image` is the numpy twin of :func:`rapnet.nets.luo.prepare_image` (same
grey weights, same per-image zero mean / unit std), so both paths feed the tower the
same numbers.

>>> import numpy as np
>>> x = normalize_image(np.array([[0, 2], [4, 6]], np.uint8))
>>> x.shape, round(float(x.mean()), 6), round(float(x.std()), 6)
((1, 1, 2, 2), 0.0, 1.0)
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import numpy as np

from rapnet.errors import ModelError, ShapeError

__all__ = ["normalize_image", "image_stats", "FeatureModel", "open_model", "tune_process", "MALLOC_TUNED"]

FORMAT_PREFIX = "rapnet-luo-features/"

MALLOC_TUNED: Optional[bool] = None
"""Whether :func:`tune_process` raised glibc's thresholds (None: not run yet)."""


def tune_process() -> bool:
    """Tune this process for the ONNX path, once; called when a feature model opens its session.

    * ``OMP_WAIT_POLICY=PASSIVE`` unless the environment says otherwise: numba's OpenMP
      threads otherwise spin after each parallel kernel, taking the cores from the two
      SGM sweep threads and the onnxruntime pool that run next. It acts only if set
      before numba starts its OpenMP pool (the first parallel kernel of the process): a
      process that runs other numba kernels before its first feature model (``rapnet
      bench`` with classical methods before learned ones) needs it in the environment.
    * glibc's thresholds for returning freed memory to the system are raised (mmap above
      64 MB, trimming above 128 MB): the ROI path allocates and frees a dozen arrays of
      10-25 MB per frame, and each would otherwise come back as fresh pages. A process
      keeps up to 128 MB of freed memory for reuse. Not on other C libraries;
      ``RAPNET_MALLOC_TUNING=0`` leaves malloc alone.

    What each saved is in docs/performance.md.

    Returns:
        :data:`MALLOC_TUNED`.
    """
    global MALLOC_TUNED
    if MALLOC_TUNED is None:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
        MALLOC_TUNED = _tune_malloc()
    return MALLOC_TUNED


def _tune_malloc() -> bool:
    """glibc: keep freed blocks up to 64 MB in the heap, trim above 128 MB; False elsewhere."""
    if os.environ.get("RAPNET_MALLOC_TUNING", "1") == "0":
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # malloc.h
    return bool(mallopt(M_MMAP_THRESHOLD, 64 << 20)) and bool(mallopt(M_TRIM_THRESHOLD, 128 << 20))


def _grey(img: np.ndarray, in_channels: int) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim not in (2, 3):
        raise ShapeError(f"expected an image (H, W) or (H, W, C), got shape {a.shape}")
    a = a.astype(np.float32)
    if in_channels == 1:
        if a.ndim == 3:
            a = a[..., 0] * 0.114 + a[..., 1] * 0.587 + a[..., 2] * 0.299 if a.shape[2] >= 3 else a[..., 0]
        return a[None]
    if in_channels == 3:
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
        return a[..., :3].transpose(2, 0, 1)
    raise ShapeError(f"in_channels must be 1 or 3, got {in_channels}")


def image_stats(img: np.ndarray, in_channels: int = 1) -> tuple[float, float]:
    """(mean, std) that :func:`normalize_image` would use for ``img`` (std floored at 1e-6)."""
    a = _grey(img, in_channels)
    return float(a.mean()), max(float(a.std()), 1e-6)


def normalize_image(img: np.ndarray, in_channels: int = 1,
                    stats: Optional[tuple[float, float]] = None) -> np.ndarray:
    """Numpy image (H, W) or (H, W, 3) BGR -> (1, Cin, H, W) float32, zero mean, unit std.

    Args:
        img: uint8 or float image.
        in_channels: 1 (grey, as the paper) or 3 (BGR).
        stats: (mean, std) to use instead of the image's own, e.g. those of the full frame
            when ``img`` is a crop of it (:mod:`rapnet.roi`), so the crop sees the numbers
            the full frame would.
    """
    a = _grey(img, in_channels)
    if stats is None:
        m, s = float(a.mean()), max(float(a.std()), 1e-6)
    else:
        m, s = float(stats[0]), float(stats[1])
        if not s > 0:
            raise ShapeError(f"normalisation std must be > 0, got {s}")
    a = (a - np.float32(m)) / np.float32(s)
    return np.ascontiguousarray(a, dtype=np.float32)[None]


class FeatureModel:
    """An exported Luo tower in an onnxruntime session.

    Args:
        path: ``.onnx`` file written by the export.
        threads: intra-op threads (default: all cores, as onnxruntime chooses).

    Raises:
        ModelError: the file is missing, truncated, corrupt or not a rapnet feature model.
    """

    def __init__(self, path: str | os.PathLike, threads: Optional[int] = None) -> None:
        tune_process()  # before onnxruntime loads, and before the numba kernels that follow
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise ModelError(f"ONNX model not found: {self.path}")
        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = int(threads)
            opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        # no busy-waiting of the pool's threads after a run: the numba kernels that follow
        # (correlation, aggregation, SGM) need those cores at once
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            self.session = ort.InferenceSession(str(self.path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime's InvalidProtobuf / Fail / ...
            raise ModelError(
                f"{self.path}: onnxruntime cannot load it, the file is truncated or corrupt "
                f"({type(exc).__name__}: {str(exc).splitlines()[0][:200]}); export it again "
                f"with python export/export_onnx.py"
            ) from exc
        self.threads = threads
        self._opts = opts
        self._valid: Optional[object] = None  # the session without the input padding, built on first use
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        fmt = self.metadata.get("rapnet_format", "")
        if not fmt.startswith(FORMAT_PREFIX):
            raise ModelError(
                f"{self.path}: not a rapnet feature model (metadata rapnet_format={fmt!r}, "
                f"expected {FORMAT_PREFIX}*); export one with python export/export_onnx.py"
            )
        try:
            self.preset = json.loads(self.metadata["preset"])
            self.receptive_field = int(self.metadata["receptive_field"])
            self.channels = int(self.metadata["channels"])
            self.in_channels = int(self.metadata["in_channels"])
        except (KeyError, ValueError) as exc:
            raise ModelError(f"{self.path}: incomplete rapnet metadata ({exc})") from exc
        self.info = json.loads(self.metadata.get("info", "{}") or "{}")
        self._input = self.session.get_inputs()[0].name

    @property
    def name(self) -> str:
        return str(self.preset.get("name", "?"))

    @property
    def half(self) -> int:
        """Pixels of context the tower reads on each side: receptive_field // 2."""
        return self.receptive_field // 2

    def run(self, x: np.ndarray) -> np.ndarray:
        """(B, Cin, H, W) normalised float32 -> (B, C, H, W) float32 features."""
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise ShapeError(f"expected (B, {self.in_channels}, H, W) input, got {x.shape}")
        return self.session.run(None, {self._input: np.ascontiguousarray(x, np.float32)})[0]

    def run_valid(self, x: np.ndarray) -> np.ndarray:
        """(B, Cin, H + 2h, W + 2h) normalised input with its context -> (B, C, H, W) features.

        The tower without the model's own zero padding (``h`` = :attr:`half`): each output
        pixel reads only the given pixels, so a window with its ``h`` pixels of context
        costs the window's pixels, not the window's plus a padded border (the ROI path:
        5 % fewer tower pixels on a 226x378 box window). Equal to :meth:`run` on the
        zero-padded input, cropped. Models whose graph does not start with that padding
        run through :meth:`run` with the result cropped.
        """
        k = self.half
        if x.ndim != 4 or x.shape[1] != self.in_channels or x.shape[2] <= 2 * k or x.shape[3] <= 2 * k:
            raise ShapeError(f"expected (B, {self.in_channels}, H > {2 * k}, W > {2 * k}) input, got {x.shape}")
        if self._valid is None:
            self._valid = _unpadded_session(self.path, self._input, self._opts) or False
        if self._valid is False:
            return np.ascontiguousarray(self.run(x)[:, :, k:x.shape[2] - k, k:x.shape[3] - k])
        return self._valid.run(None, {self._input: np.ascontiguousarray(x, np.float32)})[0]

    def features(self, img: np.ndarray, stats: Optional[tuple[float, float]] = None) -> np.ndarray:
        """(H, W[, 3]) image -> (C, H, W) float32 features (full-image mode)."""
        return self.run(normalize_image(img, self.in_channels, stats))[0]

    def __repr__(self) -> str:
        return f"FeatureModel({str(self.path)!r}, preset={self.name}, R={self.receptive_field}, C={self.channels})"


def _unpadded_session(path: Path, input_name: str, opts):
    """An onnxruntime session of the model with its input ``Pad`` removed, or None.

    The exported towers pad the image by half the receptive field (one ``Pad`` on the
    input) and then run unpadded convolutions; without that node the output shrinks by
    the padding, as a "valid" convolution does.
    """
    import onnx
    import onnxruntime as ort

    model = onnx.load(str(path))
    g = model.graph
    pads = [n for n in g.node if n.op_type == "Pad" and n.input and n.input[0] == input_name]
    if len(pads) != 1:
        return None
    out = pads[0].output[0]
    for n in g.node:
        for i, name in enumerate(n.input):
            if name == out:
                n.input[i] = input_name
    keep = {o.name for o in g.output}
    nodes = [n for n in g.node if n is not pads[0]]
    while True:  # drop what fed only the padding (its size computation)
        used = keep | {i for n in nodes for i in n.input}
        live = [n for n in nodes if any(o in used for o in n.output)]
        if len(live) == len(nodes):
            break
        nodes = live
    del g.node[:]
    g.node.extend(nodes)
    return ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])


_CACHE: dict[tuple[str, float, Optional[int]], FeatureModel] = {}


def open_model(path: str | os.PathLike, threads: Optional[int] = None) -> FeatureModel:
    """A cached :class:`FeatureModel` per (file, modification time, threads)."""
    p = Path(path)
    try:
        key = (str(p.resolve()), p.stat().st_mtime, threads)
    except OSError:
        raise ModelError(f"ONNX model not found: {p}") from None
    if key not in _CACHE:
        _CACHE[key] = FeatureModel(p, threads)
    return _CACHE[key]
