"""A learned second opinion on a located brick's size (ONNX, onnxruntime only).

The footprint rule (:func:`~rapnet.perception.localise.decide_size`) reads a brick's size from
three numbers: the long and short side of its top face and its thickness. In a pile these
are noisy, and a 1x4 on its side measures much like a 2x4 standing up. What tells them apart
in the picture (the studs along a side, the shaded walls, the bricks around) the rule cannot
read. The size model sees it: a small network that takes the target's neighbourhood of the left
image, cut out around the target's centre, turned so that its long side lies along the rows and
scaled to :data:`PX_PER_MM` (:func:`size_input`), with the target's mask, top face and heights
above the floor. It also takes the rule's own measurements and costs (:func:`size_scalars`),
and gives a probability per size and for "no brick" (:data:`NONE`).

The pipeline (:class:`~rapnet.perception.pipeline.BrickLocator`) asks it about every located
target. Where it names another size with at least the config's ``size_model_confidence``,
the brick is measured again as that size. The new size stands only where its footprint fits
(within ``size_tolerance_mm``). The network is trained on our renders
(:mod:`rapnet.train.sizenet`); its card is in ``rapnet/weights/MODEL_CARD.md``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from rapnet.errors import ConfigError, ShapeError
from rapnet.perception.localise import size_cost

__all__ = ["SIZE_CLASSES", "NONE", "CROP_PX", "PX_PER_MM", "MARGIN_PX", "N_CHANNELS", "N_SCALARS",
           "size_input", "size_scalars", "target_inputs", "turned_window", "target_region", "CropModel", "SizeModel"]

#: The sizes the model tells apart, then "no brick" (a distractor, the tray).
SIZE_CLASSES = ("1x2", "1x4", "2x2", "2x4", "2x6")
NONE = "none"
#: Side of the model's input in pixels, at :data:`PX_PER_MM` (64 mm: a 2x6 and its neighbours).
CROP_PX = 64
PX_PER_MM = 1.0
#: Pixels around a target's box that its input reads (the rest of a turned window is zero).
MARGIN_PX = 24
N_CHANNELS = 7
N_SCALARS = 17
#: Heights above the floor are given in units of this (NaN: -1 before scaling, and a flag).
HEIGHT_UNIT_M = 0.02
#: The cost of a size the rule's measurements miss by more than this is this (metres).
COST_CAP_M = 0.05


def _long_axis_deg(corners_px: np.ndarray) -> float:
    c = np.asarray(corners_px, np.float64)
    if c.shape != (4, 2) or not np.isfinite(c).all():
        raise ShapeError(f"corners_px: expected 4 finite (x, y) corners, got shape {c.shape}")
    e1, e2 = c[1] - c[0], c[2] - c[1]
    ax = e1 if np.hypot(*e1) >= np.hypot(*e2) else e2
    return math.degrees(math.atan2(ax[1], ax[0]))


def size_input(left: np.ndarray, height: np.ndarray, mask: np.ndarray, top: Optional[np.ndarray],
               corners_px, depth_m: float, focal_px: float, origin=(0, 0)) -> np.ndarray:
    """The model's image input for one target: float32 (:data:`N_CHANNELS`, CROP_PX, CROP_PX).

    Args:
        left: (h, w, 3) uint8 BGR (the pipeline's order) of the region the target's box and :data:`MARGIN_PX` cover
            (or the whole image, with ``origin`` (0, 0)).
        height: (h, w) metres above the floor (NaN where unknown).
        mask: bool (h, w) the target's pixels; ``top``: those of its top face (None: the mask).
        corners_px: the top face's 4 corners in whole-image pixels (``Target.extra['corners_px']``).
        depth_m: the target's depth (camera z); ``focal_px``: the rig's focal length.
        origin: (x, y) of the region's first pixel in the whole image.

    The window is centred on the mask's centroid, turned so that the top face's long side runs
    along the rows, and scaled to :data:`PX_PER_MM` at the target's depth. Channels: B, G, R over
    twice the top face's mean brightness (the light's level removed), the mask, the top face,
    the heights over :data:`HEIGHT_UNIT_M` (-1 where unknown, clipped to [-1, 3]) and where they
    are known.
    """
    if left.ndim != 3 or left.shape[2] != 3 or left.shape[:2] != mask.shape or height.shape != mask.shape:
        raise ShapeError(f"size_input: left {left.shape}, height {height.shape} and mask {mask.shape} must share (h, w)")
    if not mask.any():
        raise ShapeError("size_input: the mask is empty")
    if not (depth_m > 0 and focal_px > 0):
        raise ConfigError(f"size_input: depth {depth_m} m and focal length {focal_px} px must be positive")
    top = mask if top is None or not top.any() else top
    img = left.astype(np.float32) / 255.0
    ref = float(img[top].mean()) + 1e-3
    h = np.nan_to_num(height.astype(np.float32), nan=-HEIGHT_UNIT_M)
    chans = [img[..., k] * (0.5 / ref) for k in range(3)]
    chans += [mask.astype(np.float32), top.astype(np.float32), np.clip(h / HEIGHT_UNIT_M, -1.0, 3.0),
              np.isfinite(height).astype(np.float32)]
    return turned_window(chans, mask, corners_px, depth_m, focal_px, origin)


def turned_window(chans, mask: np.ndarray, corners_px, depth_m: float, focal_px: float, origin=(0, 0)) -> np.ndarray:
    """float32 (len(chans), CROP_PX, CROP_PX): the (h, w) float32 channels ``chans`` of a region
    cut to the model window of the target whose pixels are ``mask``: centred on the mask's
    centroid, turned so that the top face's long side (``corners_px``, whole-image pixels; the
    region starts at ``origin``) runs along the rows, scaled to :data:`PX_PER_MM` at ``depth_m``
    (zero outside the region)."""
    ang = _long_axis_deg(np.asarray(corners_px, np.float64) - np.asarray(origin, np.float64))
    ys, xs = np.nonzero(mask)
    cen = (float(xs.mean()), float(ys.mean()))
    M = cv2.getRotationMatrix2D(cen, ang, PX_PER_MM / (focal_px / depth_m / 1000.0))
    M[:, 2] += (CROP_PX / 2 - cen[0], CROP_PX / 2 - cen[1])
    return np.stack([cv2.warpAffine(np.asarray(c, np.float32), M, (CROP_PX, CROP_PX), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0.0) for c in chans])


def size_scalars(footprint_m, thickness_m: Optional[float], height_above_floor_m: Optional[float],
                 visible_fraction: float, depth_m: float, doubtful: bool, size: Optional[str]) -> np.ndarray:
    """The rule's view of a target, float32 (:data:`N_SCALARS`,): the top face's sides, thickness
    and height above the floor (cm), the visible fraction, twice the depth (m), whether it is
    doubtful, the rule's size (one-hot over :data:`SIZE_CLASSES`) and the rule's cost of each size (cm)."""
    lo, sh = (float(v) for v in footprint_m)
    th = None if thickness_m is None else float(thickness_m)
    v = [lo * 100, sh * 100, (th or 0.0) * 100, float(height_above_floor_m or 0.0) * 100,
         float(visible_fraction), 2.0 * float(depth_m), float(bool(doubtful))]
    v += [float(size == s) for s in SIZE_CLASSES]
    v += [min(size_cost(lo, sh, th, s), COST_CAP_M) * 100 for s in SIZE_CLASSES]
    return np.asarray(v, np.float32)


def target_region(target, shape) -> Optional[tuple[int, int, int, int]]:
    """(x0, y0, x1, y1): the region of an image of ``shape`` (H, W, ...) that a located target's
    model window reads (its box and :data:`MARGIN_PX` around it); None for a target that is not
    located (no footprint to turn the window by)."""
    corners = target.extra.get("corners_px") if target.extra else None
    if not target.ok or target.detection.mask is None or corners is None or target.footprint_m is None:
        return None
    H, W = shape[:2]
    b = target.detection.box
    return max(0, b.x - MARGIN_PX), max(0, b.y - MARGIN_PX), min(W, b.x + b.w + MARGIN_PX), min(H, b.y + b.h + MARGIN_PX)


def target_inputs(target, left: np.ndarray, floor, rig) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """(:func:`size_input`, :func:`size_scalars`) of a located target of the frame ``left``
    (BGR), on ``floor`` (:class:`~rapnet.perception.geometry.Floor`) and ``rig``; None for a
    target that is not located (:func:`target_region`)."""
    region = target_region(target, left.shape)
    if region is None:
        return None
    x0, y0, x1, y1 = region
    H, W = left.shape[:2]
    top = target.extra.get("top_mask")
    height = floor.height if floor is not None and floor.height is not None else np.full((H, W), np.nan, np.float32)
    z = float(target.centre_cam_m[2])
    image = size_input(left[y0:y1, x0:x1], height[y0:y1, x0:x1], target.detection.mask[y0:y1, x0:x1],
                       None if top is None else top[y0:y1, x0:x1], target.extra["corners_px"], z, rig.focal_px, (x0, y0))
    return image, size_scalars(target.footprint_m, target.extra.get("thickness_m"),
                               target.extra.get("height_above_floor_m"), target.visible_fraction, z,
                               bool(target.doubt), target.detection.size)


class CropModel:
    """An exported network that reads a located target's model window (:func:`turned_window`)
    and its scalars (``.onnx``; its classes and window geometry in the model's metadata), run
    with onnxruntime. :class:`SizeModel` and
    :class:`~rapnet.perception.colour_model.ColourModel` are its kinds.

    Raises:
        ConfigError: the file is missing, truncated, not such a model, or of other classes than
            ``classes`` (None: the file's own).
    """

    #: What the messages call it, the config key that names it, how to make one, the shipped file.
    kind, key, program, shipped = "crop model", "", "", ""
    n_channels, n_scalars = 0, 0

    def __init__(self, path, classes, threads: int = 1):
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise ConfigError(f"{self.kind} {self.path} not found: train one with `{self.program}` "
                              f"or leave {self.key} out of the perception config")
        try:
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.inter_op_num_threads = 1
            self._sess = ort.InferenceSession(str(self.path), opts, providers=["CPUExecutionProvider"])
        except Exception as e:  # a truncated or foreign file
            raise ConfigError(f"{self.kind} {self.path} cannot be read ({type(e).__name__}: {e}); "
                              f"re-export it or restore the shipped {self.shipped}") from e
        meta = dict(self._sess.get_modelmeta().custom_metadata_map)
        try:
            self.classes = tuple(json.loads(meta["classes"]))
            crop = int(meta["crop_px"]); ppm = float(meta["px_per_mm"])
        except (KeyError, ValueError) as e:
            raise ConfigError(f"{self.path} is not a rapnet {self.kind} (metadata {sorted(meta)})") from e
        classes = self.classes if classes is None else tuple(classes)
        if self.classes != classes or crop != CROP_PX or ppm != PX_PER_MM:
            raise ConfigError(f"{self.path}: classes {self.classes}, crop {crop} px at {ppm} px/mm do not match "
                              f"this rapnet's {classes}, {CROP_PX} px at {PX_PER_MM} px/mm")
        shapes = {i.name: i.shape for i in self._sess.get_inputs()}
        if [shapes.get("image", [None] * 4)[1:2], shapes.get("scalars", [None] * 2)[1:2]] != [[self.n_channels],
                                                                                             [self.n_scalars]]:
            raise ConfigError(f"{self.path} reads inputs {shapes}, not the {self.kind}'s {self.n_channels} image "
                              f"channels and {self.n_scalars} scalars")

    def probabilities(self, images: np.ndarray, scalars: np.ndarray, flips: bool = False) -> np.ndarray:
        """(N, len(classes)) probabilities for N image inputs and their scalars; with ``flips``,
        the mean of those of each window and its three flips (along the rows, the columns and
        both: the same brick, turned by 180 degrees or mirrored; the networks are trained with
        these flips, :func:`~rapnet.train.sizenet.train_sizenet`), in one batch."""
        images = np.ascontiguousarray(images, np.float32)
        scalars = np.ascontiguousarray(scalars, np.float32)
        C, K = self.n_channels, self.n_scalars
        if images.ndim != 4 or images.shape[1:] != (C, CROP_PX, CROP_PX) or scalars.shape != (len(images), K):
            raise ShapeError(f"{self.kind} inputs: images {images.shape}, scalars {scalars.shape}; expected "
                             f"(N, {C}, {CROP_PX}, {CROP_PX}) and (N, {K})")
        if len(images) == 0:
            return np.zeros((0, len(self.classes)), np.float32)
        n = len(images)
        if flips:
            images = np.ascontiguousarray(np.concatenate([images, images[..., ::-1], images[:, :, ::-1],
                                                          images[:, :, ::-1, ::-1]]))
            scalars = np.concatenate([scalars] * 4)
        (logits,) = self._sess.run(None, {"image": images, "scalars": scalars})
        e = np.exp(logits - logits.max(1, keepdims=True))
        p = e / e.sum(1, keepdims=True)
        return p.reshape(-1, n, p.shape[1]).mean(0) if flips else p


class SizeModel(CropModel):
    """An exported size network: :func:`size_input` and :func:`size_scalars` in, the
    probabilities of :data:`SIZE_CLASSES` and :data:`NONE` out (see :class:`CropModel`)."""

    kind, key, program, shipped = "size model", "size_model", "python train/train_sizenet.py", "rapnet/weights/sizes.onnx"
    n_channels, n_scalars = N_CHANNELS, N_SCALARS

    def __init__(self, path, threads: int = 1):
        super().__init__(path, SIZE_CLASSES + (NONE,), threads)
