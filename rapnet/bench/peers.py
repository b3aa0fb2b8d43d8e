"""Stereo methods by name: built-in peers (OpenCV BM/SGBM, ELAS) and rapnet presets.

A *method* is a callable ``(left, right, ndisp) -> Disparity`` searching disparities
``[0, ndisp)`` on a rectified pair (numpy images as OpenCV holds them). A *factory*
builds one: ``factory(**options) -> method``; building may load weights or check a
config, so the benchmark builds every method once, before it times anything.

Names resolve in this order: the registry (peers, plus whatever :func:`register_method`
added, e.g. learned matchers), then ``rapnet.stereo.StereoMatcher.from_preset(name)``.
A module that registers methods at import time is listed in :data:`METHOD_MODULES`; it
is imported on the first lookup, so heavy dependencies load only when a method is used.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from rapnet.errors import ConfigError, ShapeError
from rapnet.types import Disparity, check_pair_images

__all__ = [
    "Method",
    "MethodFactory",
    "METHOD_MODULES",
    "register_method",
    "known_methods",
    "preset_names",
    "get_method",
    "opencv_bm",
    "opencv_sgbm",
    "elas",
]

Method = Callable[[np.ndarray, np.ndarray, int], Disparity]
MethodFactory = Callable[..., Method]

_REGISTRY: dict[str, MethodFactory] = {}

METHOD_MODULES: list[str] = []
"""Modules that call :func:`register_method` when imported (e.g. learned matchers)."""
_loaded: set[str] = set()


def _load_method_modules() -> None:
    import importlib

    for module in METHOD_MODULES:
        if module not in _loaded:
            _loaded.add(module)
            try:
                importlib.import_module(module)
            except ImportError as exc:
                raise ConfigError(f"cannot load the methods of {module}: {exc}") from exc


def register_method(name: str, factory: MethodFactory, *, replace: bool = False) -> None:
    """Make ``factory`` available to the benchmark under ``name``.

    Args:
        name: method name as given to ``rapnet bench --method``.
        factory: ``factory(**options) -> method``, a method being
            ``(left, right, ndisp) -> Disparity``.
        replace: allow overriding an existing name.
    """
    if not name or "," in name:
        raise ConfigError(f"method name must be non-empty and without commas, got {name!r}")
    if name in _REGISTRY and not replace:
        raise ConfigError(f"method {name!r} is already registered; pass replace=True to override")
    _REGISTRY[name] = factory


def preset_names() -> list[str]:
    """Stereo presets shipped with rapnet (YAML files under configs/stereo/)."""
    here = Path(__file__).resolve().parents[1]
    names: set[str] = set()
    for folder in (here / "configs" / "stereo", here.parent / "configs" / "stereo"):
        if folder.is_dir():
            names.update(p.stem for p in folder.glob("*.yaml"))
    return sorted(names)


def known_methods() -> list[str]:
    """Registered method names followed by the rapnet presets found on disk."""
    _load_method_modules()
    return sorted(_REGISTRY) + [n for n in preset_names() if n not in _REGISTRY]


def _preset_method(name: str, **options) -> Method:
    try:
        from rapnet.stereo import StereoMatcher
    except ImportError as exc:
        raise ConfigError(
            f"unknown method {name!r} (rapnet.stereo is not available: {exc}); "
            f"known methods: {', '.join(known_methods())}"
        ) from exc
    try:
        matcher = StereoMatcher.from_preset(name, **options)
    except (ConfigError, FileNotFoundError) as exc:
        if name in preset_names():
            raise  # a preset that exists but is invalid: its own message says why
        raise ConfigError(
            f"unknown method {name!r}: {exc}; known methods: {', '.join(known_methods())}"
        ) from exc

    def run(left: np.ndarray, right: np.ndarray, ndisp: int) -> Disparity:
        return matcher.compute(left, right, d_min=0, d_max=int(ndisp))

    run.__name__ = f"preset_{name}"
    return run


def get_method(name: str, **options) -> Method:
    """Build the method called ``name`` (a registered peer or a rapnet preset).

    Raises:
        ConfigError: unknown name (the message lists the known ones), or a method whose
            optional dependency is not installed.
    """
    _load_method_modules()
    if name in _REGISTRY:
        return _REGISTRY[name](**options)
    return _preset_method(name, **options)


def _gray_u8(img: np.ndarray) -> np.ndarray:
    import cv2

    if img.ndim == 3 and img.shape[2] >= 3:
        img = cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2GRAY)
    elif img.ndim == 3:
        img = img[:, :, 0]
    if img.dtype != np.uint8:
        img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img)


def _u8(img: np.ndarray) -> np.ndarray:
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[:, :, :3]
    if img.dtype != np.uint8:
        img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img)


def _num_disparities(ndisp: int) -> int:
    """OpenCV wants a positive multiple of 16: round up."""
    if int(ndisp) <= 0:
        raise ConfigError(f"ndisp must be positive, got {ndisp}")
    return int(-(-int(ndisp) // 16) * 16)


def _from_fixed_point(raw: np.ndarray, ndisp: int) -> Disparity:
    """OpenCV's CV_16S output (disparity x 16, invalid = -16) -> float px, NaN invalid."""
    d = raw.astype(np.float32) / 16.0
    d[(raw < 0) | (d >= ndisp)] = np.nan
    return Disparity(d)


def opencv_bm(block_size: int = 9, uniqueness: int = 10, texture: int = 10,
              speckle_window: int = 100, speckle_range_px: int = 2) -> Method:
    """OpenCV StereoBM (grey SAD block matching after an x-Sobel prefilter).

    Parameters follow OpenCV's own stereo_match sample: prefilter ``XSOBEL`` capped at
    31, uniqueness 10 %, texture threshold 10, left-right check of 1 px, speckle filter
    (100 px, 2 px range). The 9x9 window equals the ``sad`` preset's, so the two compare
    at the same window (11x11 and 15x15 measured no better on the development set).
    """
    import cv2

    def run(left: np.ndarray, right: np.ndarray, ndisp: int) -> Disparity:
        check_pair_images(left, right)
        bm = cv2.StereoBM_create(numDisparities=_num_disparities(ndisp), blockSize=block_size)
        bm.setPreFilterType(cv2.STEREO_BM_PREFILTER_XSOBEL)
        bm.setPreFilterCap(31)
        bm.setTextureThreshold(texture)
        bm.setUniquenessRatio(uniqueness)
        bm.setSpeckleWindowSize(speckle_window)
        bm.setSpeckleRange(16 * speckle_range_px)  # BM filters its x16 output
        bm.setDisp12MaxDiff(1)
        return _from_fixed_point(bm.compute(_gray_u8(left), _gray_u8(right)), ndisp)

    return run


def opencv_sgbm(block_size: int = 5, uniqueness: int = 10, speckle_window: int = 100,
                speckle_range_px: int = 2, mode: str = "3way") -> Method:
    """OpenCV StereoSGBM on the colour images.

    ``P1 = 8 * C * b^2`` and ``P2 = 32 * C * b^2`` (C channels, b the block size) as
    OpenCV documents, prefilter cap 63, uniqueness 10 %, left-right check 1 px, speckle
    filter (100 px, 2 px range), 3-way mode by default ("sgbm", "hh", "3way"). SGBM
    leaves the left ``numDisparities`` columns empty: they are missing (NaN).
    """
    import cv2

    modes = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "hh": cv2.STEREO_SGBM_MODE_HH,
             "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY}
    if mode not in modes:
        raise ConfigError(f"SGBM mode must be one of {sorted(modes)}, got {mode!r}")

    def run(left: np.ndarray, right: np.ndarray, ndisp: int) -> Disparity:
        check_pair_images(left, right)
        l8, r8 = _u8(left), _u8(right)
        c = 1 if l8.ndim == 2 else l8.shape[2]
        sgbm = cv2.StereoSGBM_create(
            minDisparity=0, numDisparities=_num_disparities(ndisp), blockSize=block_size,
            P1=8 * c * block_size**2, P2=32 * c * block_size**2, disp12MaxDiff=1,
            preFilterCap=63, uniquenessRatio=uniqueness, speckleWindowSize=speckle_window,
            speckleRange=speckle_range_px, mode=modes[mode],
        )
        return _from_fixed_point(sgbm.compute(l8, r8), ndisp)

    return run


ELAS_MIN_SIZE = 64
"""Smallest height/width passed to libelas: it aborted (heap corruption) on 30-40 row strips."""


def elas(preset: str = "middlebury", **params) -> Method:
    """ELAS (Geiger et al. 2010) through the pyelas bindings, libelas's own presets.

    ``postprocess_only_left`` is switched on (only the left map is returned; libelas's
    left output is bit-identical either way, and it saves ~15 % of the time).

    Args:
        preset: "middlebury" (dense: gaps interpolated) or "robotics".
        **params: any pyelas parameter (``support_threshold``, ``ipol_gap_width``, ...).

    Raises:
        ConfigError: pyelas is not installed (the message says how to install it).
    """
    try:
        import elas as pyelas
    except ImportError as exc:
        raise ConfigError(
            "method 'elas' needs the optional pyelas bindings, which are not installed; "
            "install the extra with: NPI=$(python -c 'import numpy; print(numpy.get_include())') "
            "&& CFLAGS=-I$NPI CPPFLAGS=-I$NPI pip install --no-build-isolation pyelas "
            "(pyelas is C++: CFLAGS alone did not reach g++ here; CPPFLAGS does)"
        ) from exc
    presets = {"middlebury": pyelas.PRESET_MIDDLEBURY, "robotics": pyelas.PRESET_ROBOTICS}
    if preset not in presets:
        raise ConfigError(f"ELAS preset must be one of {sorted(presets)}, got {preset!r}")

    e = pyelas.Elas()
    e.set_preset(presets[preset])
    e.postprocess_only_left = True
    for key, value in params.items():
        if key in ("disp_min", "disp_max") or not hasattr(e, key):
            raise ConfigError(f"unknown or reserved ELAS parameter {key!r}")
        setattr(e, key, value)

    def run(left: np.ndarray, right: np.ndarray, ndisp: int) -> Disparity:
        check_pair_images(left, right)
        if min(left.shape[:2]) < ELAS_MIN_SIZE:
            raise ShapeError(
                f"ELAS needs images of at least {ELAS_MIN_SIZE}x{ELAS_MIN_SIZE} px (libelas "
                f"aborts the process on smaller ones), got {left.shape[1]}x{left.shape[0]}"
            )
        e.disp_min, e.disp_max = 0, int(ndisp) - 1  # libelas's range is inclusive
        d, _ = e.process(_gray_u8(left), _gray_u8(right))
        d = np.asarray(d, dtype=np.float32)
        d[d < 0] = np.nan  # libelas marks invalid pixels negative
        return Disparity(d)

    return run


register_method("opencv-bm", opencv_bm)
register_method("opencv-sgbm", opencv_sgbm)
register_method("elas", elas)
