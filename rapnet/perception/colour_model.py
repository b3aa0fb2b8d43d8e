"""A learned second opinion on a located brick's plastic (ONNX, onnxruntime only).

The colour classifier (:class:`~rapnet.perception.colour.ColourClassifier`) names a brick from
two median colours, of its top face and of its sides, under the frame's camera gains. Under the
scene's lights those medians overlap between neighbouring plastics: one spot light makes light
grey look white, another makes white look grey; a highlight takes the colour out of pink or tan.
What else the picture shows (how the light falls across the brick and the floor and bricks
beside it, the highlights on its studs) the medians drop. The colour model reads it: a small
network that takes the target's model window of the left image
(:func:`~rapnet.perception.size_model.turned_window`: centred on the target, turned along its
long side, at 1 px/mm) under the frame's gains, with its mask and top face
(:func:`colour_input`), beside the classifier's own inputs and the gains (:func:`colour_scalars`),
and gives a probability per plastic.

The pipeline asks it about every located target of a known colour, after the classifier
(:func:`~rapnet.perception.pipeline.recoloured`). With the config's ``colour_model_weight``
its probabilities and the classifier's are pooled (a weighted product) and the most likely
plastic of the two stands; without it, where the model names another plastic with at least the
config's ``colour_model_confidence``, that plastic stands. It is trained on our renders
(:mod:`rapnet.train.colournet`); its card is in ``rapnet/weights/MODEL_CARD.md``.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from rapnet.errors import ConfigError, ShapeError
from rapnet.perception.colour import classifier_features
from rapnet.perception.size_model import CROP_PX, CropModel, target_region, turned_window

__all__ = ["N_CHANNELS", "N_SCALARS", "colour_input", "colour_scalars", "target_colour_inputs", "ColourModel"]

N_CHANNELS = 5
#: The classifier's top, side and clip features (15) and the log gains (3).
N_SCALARS = 18
_FEATURES = ("top", "side", "clip")


def colour_input(left: np.ndarray, mask: np.ndarray, top: Optional[np.ndarray], corners_px, depth_m: float,
                 focal_px: float, gains, origin=(0, 0)) -> np.ndarray:
    """The model's image input for one target: float32 (:data:`N_CHANNELS`, CROP_PX, CROP_PX).

    Args:
        left: (h, w, 3) uint8 BGR of the region the target's window reads (or the whole image,
            with ``origin`` (0, 0)).
        mask: bool (h, w) the target's pixels; ``top``: those of its top face (None: the mask;
            the pipeline gives :func:`~rapnet.perception.pipeline.top_face`, whose colour the
            classifier reads).
        corners_px: the top face's 4 corners in whole-image pixels; ``depth_m``, ``focal_px``:
            as :func:`~rapnet.perception.size_model.size_input`.
        gains: (3,) the frame's camera gains (B, G, R), divided out.

    Channels: B, G, R over the gains, over 255 and clipped to [0, 1] (the colours under the
    models' lighting, their level kept), the mask and the top face.
    """
    if left.ndim != 3 or left.shape[2] != 3 or left.shape[:2] != mask.shape:
        raise ShapeError(f"colour_input: left {left.shape} and mask {mask.shape} must share (h, w)")
    if not mask.any():
        raise ShapeError("colour_input: the mask is empty")
    g = np.asarray(gains, np.float64).reshape(-1)
    if g.shape != (3,) or not np.all(np.isfinite(g)) or not np.all(g > 0):
        raise ConfigError(f"colour_input: gains {g.tolist()} must be 3 positive numbers")
    if not (depth_m > 0 and focal_px > 0):
        raise ConfigError(f"colour_input: depth {depth_m} m and focal length {focal_px} px must be positive")
    top = mask if top is None or not top.any() else top
    img = np.clip(left.astype(np.float32) / (255.0 * g.astype(np.float32)), 0.0, 1.0)
    chans = [img[..., k] for k in range(3)] + [mask.astype(np.float32), top.astype(np.float32)]
    return turned_window(chans, mask, corners_px, depth_m, focal_px, origin)


def colour_scalars(top_lab, side_lab, clipped, gains) -> np.ndarray:
    """float32 (N, :data:`N_SCALARS`): the colour classifier's features of N targets' top and side
    colours (Lab under the gains) and the top's clipped channels
    (:func:`~rapnet.perception.colour.classifier_features`), then the log of the frame's gains."""
    top_lab = np.asarray(top_lab, np.float32).reshape(-1, 3)
    feats = classifier_features(_FEATURES, top_lab, side_lab, clipped)
    g = np.log(np.asarray(gains, np.float32).reshape(1, 3))
    return np.hstack([feats, np.repeat(g, len(top_lab), axis=0)]).astype(np.float32)


def target_colour_inputs(inputs, left: np.ndarray, rig, only: Optional[Sequence[bool]] = None
                         ) -> tuple[list, np.ndarray, np.ndarray]:
    """The colour model's inputs for the located targets among ``inputs``
    (:class:`~rapnet.perception.pipeline.ColourInputs` of the frame ``left``, BGR) on ``rig``;
    with ``only`` (one flag per target), for the flagged ones alone.

    Returns:
        (the indices into ``inputs.targets`` of the located ones, images (N, C, S, S), scalars (N, K)).
    """
    from rapnet.perception.pipeline import top_face

    index, images = [], []
    for i, t in enumerate(inputs.targets):
        if only is not None and not only[i]:
            continue
        region = target_region(t, left.shape)
        if region is None:
            continue
        x0, y0, x1, y1 = region
        images.append(colour_input(left[y0:y1, x0:x1], t.detection.mask[y0:y1, x0:x1],
                                   top_face(t)[y0:y1, x0:x1], t.extra["corners_px"],
                                   float(t.centre_cam_m[2]), rig.focal_px, inputs.gains, (x0, y0)))
        index.append(i)
    scalars = colour_scalars(inputs.top_lab[index], inputs.side_lab[index], inputs.clipped[index], inputs.gains)
    return index, np.asarray(images, np.float32).reshape(-1, N_CHANNELS, CROP_PX, CROP_PX), scalars


class ColourModel(CropModel):
    """An exported colour network: :func:`colour_input` and :func:`colour_scalars` in, a
    probability per plastic (its classes, which the perception config's colours must match) out
    (see :class:`~rapnet.perception.size_model.CropModel`)."""

    kind, key, program, shipped = ("colour model", "colour_model", "python train/train_sizenet.py --head colour",
                                   "rapnet/weights/colours.onnx")
    n_channels, n_scalars = N_CHANNELS, N_SCALARS

    def __init__(self, path, threads: int = 1):
        super().__init__(path, None, threads)
