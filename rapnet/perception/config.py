"""The perception stage's configuration: colour models and thresholds, from YAML.

``rapnet/configs/perception/bricks.yaml`` is the shipped file (written by ``rapnet
perception fit``). Lengths are millimetres in the file (``*_mm``), metres inside
(:class:`PerceptionConfig` properties convert); depth ranges are metres.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml

from rapnet.config_build import build_dataclass
from rapnet.errors import ConfigError
from rapnet.io.yamlfile import read_yaml_mapping
from rapnet.perception.colour import ColourClassifier, ColourModel

__all__ = ["PerceptionConfig", "BRICK_SIZES", "default_config_path", "load_perception_config",
           "save_perception_config"]

BRICK_SIZES = ("1x2", "1x4", "2x2", "2x4", "2x6")


@dataclass(frozen=True)
class PerceptionConfig:
    """Detection and localisation settings.

    Attributes:
        colours: the colour models (name -> Lab Gaussian).
        max_colour_distance: Mahalanobis distance beyond which a pixel has no colour.
        z_range_m: reachable depths (metres); gives the disparity search range d = f*B/z.
        detection_method: stereo preset of the full-frame disparity used for detection.
        min_height_mm: pixels at least this far above the tray floor are objects.
        recheck_height_mm: a blob of a known brick colour that the detection disparity puts on
            the floor is kept when the median of its finer (ROI stereo) heights reaches this
            (None: ``min_height_mm``). Lower than ``min_height_mm``: a brick lying on its side
            shows a smooth face whose ROI heights come out low (the matcher fills it in from the
            floor around it), where a shadow or a floor mark matches the floor itself.
        wall_height_mm: pixels this far above the dominant plane are tray walls.
        floor_colour_distance: where the tray floor is plain (its Lab spread below
            ``floor_max_std`` on every axis), candidates must also be at least this many
            sigma from the floor's colour (weakly textured floors give noisy heights).
        floor_max_std: see ``floor_colour_distance``.
        floor_edge: on a plain floor, a brick of the floor's own colour shows only its outline:
            its studs and shaded sides. Lab gradients (Sobel, largest over L, a, b) above this
            on the floor, closed into groups, become candidate blobs (their convex hulls). These
            are kept only when ROI stereo lifts them by ``recheck_height_mm``. None: off.
        tray_floor_mm: the tray floor's height above the surface the tray stands on (the
            bundled trays: 6 mm); the floor plane is then that surface's (textured, well
            matched) plane raised by it. None: fit the floor to the disparities inside the
            tray (only sound where the floor is textured).
        merge_delta_e: neighbouring colour pieces of one blob closer than this (CIE76 Delta E
            of their median Lab) are one brick.
        step_mm: height steps larger than this between neighbours split blobs.
        min_area_px: blobs smaller than this are dropped.
        open_px: morphological opening radius of each colour's mask.
        border_margin_px: a blob this close to the image border is ``cut_by_border``.
        sizes: brick sizes that may be reported.
        size_tolerance_mm: the largest footprint mismatch of a size decision.
        min_valid_fraction: fewer valid disparities inside a mask -> ``no_disparity``.
        min_visible_fraction: a smaller part of the decided brick's top face -> ``occluded``.
        top_band_mm: points this far below the robust top of a blob belong to its top face.
        unary_top: with a learned (``luo-onnx``) ROI preset, a top face's height is corrected by
            the matching cost's own sub-pixel winners (``measure_brick``'s ``unary``): SGM pulls a
            plain top towards the floor around it. Classical presets are not affected.
        balance_prior: the camera's exposure and white balance are estimated per frame from the
            detected blobs against the colour models (:func:`~rapnet.perception.colour.palette_gains`),
            and the blobs' colours are decided under the models' lighting; this is the spread
            (of log gains) a camera drifts by. None: colours as the camera gives them.
        colour_classifier: names each object's plastic from its colour under the models'
            lighting (:class:`~rapnet.perception.colour.ColourClassifier`, one output per colour
            model; a located brick's top face, its sides and the top's clipped channels, see
            :func:`~rapnet.perception.pipeline.colour_inputs`), where the Gaussians only gate (an object farther than
            ``max_colour_distance`` from every model stays of unknown colour). None: the
            nearest Gaussian names it. In the file: the path of its ``.npz``, relative to the
            YAML.
        size_model: a learned second opinion on each located brick's size
            (:class:`~rapnet.perception.size_model.SizeModel`): where it names another size with at
            least ``size_model_confidence``, the brick is measured again as that size, which stands
            where the footprint fits. None: the footprint rule alone. In the file: the path of its
            ``.onnx``, relative to the YAML.
        size_model_confidence: the size model's probability that overrules the footprint rule.
        size_model_none: with a size model, the probability of its ``none`` output (a distractor,
            the tray, a mask of several objects) at which a located target is no brick (status
            ``not_a_brick``: not picked, not a claim of a brick). None: the model only sizes.
        size_model_loose: with a size model, the probability at which the model's size is taken
            where the footprint fits it within twice ``size_tolerance_mm``
            (:data:`~rapnet.perception.pipeline.LOOSE_TOLERANCE`) but not within the tolerance: a
            target that fits no size within the tolerance (else ``unknown_size``), and a located
            one that the model gives another size (else the rule's size stays). Such a target is
            located with a doubt. None: the tolerance alone.
        size_model_relabel: with a size model, the probability at which a located target whose
            footprint fits the model's size neither within the tolerance nor within twice it takes
            that size anyway: its position stays the footprint's, with a doubt
            (:func:`~rapnet.perception.pipeline.relabelled`). None: the rule's size stays.
        size_model_unknown: with a size model, the probability at which a target of no size
            within the tolerance (``unknown_size``) that the looser fit does not locate as the
            model's size (it fits no size within twice the tolerance, or another one) is located
            as the model's size: measured as the size its footprint fits best, with a doubt.
            None: it stays ``unknown_size``, with no position.
        colour_model: a learned second opinion on each located brick's plastic
            (:class:`~rapnet.perception.colour_model.ColourModel`, one output per colour model):
            where it names another plastic than the classifier with at least
            ``colour_model_confidence``, that plastic stands. None: the classifier alone. In the
            file: the path of its ``.onnx``, relative to the YAML.
        colour_model_confidence: the colour model's probability that overrules the classifier
            (where ``colour_model_weight`` is None).
        colour_model_weight: with a colour model and a colour classifier, the weight w in (0, 1)
            of the model's opinion: a located target takes the plastic of the model's
            probabilities to the power w times the classifier's to the power 1 - w
            (:func:`~rapnet.perception.pipeline.pooled_colour`), and ``colour_model_confidence``
            is not used. None: the model overrules the classifier where it is that confident.
        crop_model_flips: the size and colour models read each target's window and its three
            flips (mirrored along the rows, the columns, and both) and their probabilities are
            averaged (test-time augmentation, 4 times the models' work). False: the window alone.
    """

    colours: tuple = ()
    max_colour_distance: float = 5.0
    z_range_m: tuple = (0.3, 0.5)
    detection_method: str = "census-sgm"
    min_height_mm: float = 4.5
    recheck_height_mm: Optional[float] = None
    wall_height_mm: float = 18.0
    tray_floor_mm: Optional[float] = 6.0
    step_mm: float = 4.0
    merge_delta_e: float = 14.0
    floor_colour_distance: float = 4.0
    floor_max_std: float = 8.0
    floor_edge: Optional[float] = None
    min_area_px: int = 60
    open_px: int = 1
    border_margin_px: int = 2
    sizes: tuple = BRICK_SIZES
    size_tolerance_mm: float = 5.0
    min_valid_fraction: float = 0.25
    min_visible_fraction: float = 0.3
    top_band_mm: float = 3.0
    unary_top: bool = True
    balance_prior: Optional[float] = 0.3
    colour_classifier: Optional[ColourClassifier] = None
    size_model: Optional[object] = None
    size_model_confidence: float = 0.7
    size_model_none: Optional[float] = None
    size_model_loose: Optional[float] = None
    size_model_relabel: Optional[float] = None
    size_model_unknown: Optional[float] = None
    colour_model: Optional[object] = None
    colour_model_confidence: float = 0.5
    colour_model_weight: Optional[float] = None
    crop_model_flips: bool = False
    notes: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not all(isinstance(c, ColourModel) for c in self.colours):
            raise ConfigError("colours: expected ColourModel entries")
        names = [c.name for c in self.colours]
        if len(set(names)) != len(names):
            raise ConfigError(f"colours: duplicate names in {names}")
        if len(self.z_range_m) != 2 or not 0 < self.z_range_m[0] < self.z_range_m[1]:
            raise ConfigError(f"z_range_m: expected [z_min, z_max] with 0 < z_min < z_max, got {list(self.z_range_m)}")
        for k in ("max_colour_distance", "floor_colour_distance", "floor_max_std", "merge_delta_e", "min_height_mm",
                  "wall_height_mm", "step_mm", "size_tolerance_mm", "top_band_mm"):
            if not float(getattr(self, k)) > 0:
                raise ConfigError(f"{k}: expected a positive number, got {getattr(self, k)}")
        for k in ("min_valid_fraction", "min_visible_fraction"):
            if not 0 <= float(getattr(self, k)) <= 1:
                raise ConfigError(f"{k}: expected a fraction in [0, 1], got {getattr(self, k)}")
        for k in ("min_area_px", "open_px", "border_margin_px"):
            if int(getattr(self, k)) < 0:
                raise ConfigError(f"{k}: expected a non-negative integer, got {getattr(self, k)}")
        if self.recheck_height_mm is not None and not 0 < float(self.recheck_height_mm) <= float(self.min_height_mm):
            raise ConfigError(f"recheck_height_mm: expected null or a height in (0, min_height_mm] mm, "
                              f"got {self.recheck_height_mm}")
        for k in ("unary_top", "crop_model_flips"):
            if not isinstance(getattr(self, k), bool):
                raise ConfigError(f"{k}: expected true or false, got {getattr(self, k)!r}")
        if self.balance_prior is not None and not float(self.balance_prior) > 0:
            raise ConfigError(f"balance_prior: expected null or a positive spread of log gains, got {self.balance_prior}")
        if self.floor_edge is not None and not float(self.floor_edge) > 0:
            raise ConfigError(f"floor_edge: expected null or a positive Lab gradient, got {self.floor_edge}")
        if self.tray_floor_mm is not None and not 0 <= float(self.tray_floor_mm) < 100:
            raise ConfigError(f"tray_floor_mm: expected null or a height in [0, 100) mm, got {self.tray_floor_mm}")
        if self.colour_classifier is not None:
            if not isinstance(self.colour_classifier, ColourClassifier):
                raise ConfigError("colour_classifier: expected a ColourClassifier")
            if sorted(self.colour_classifier.names) != sorted(names):
                raise ConfigError(f"colour_classifier: its colours {sorted(self.colour_classifier.names)} are not the "
                                  f"colour models' {sorted(names)}; refit it with `rapnet perception fit --classifier`")
        for key, kind in (("size_model", "SizeModel"), ("colour_model", "ColourModel")):
            if getattr(self, key) is not None and not hasattr(getattr(self, key), "probabilities"):
                raise ConfigError(f"{key}: expected a {kind} (in the file: the path of its .onnx)")
            if not 0 < float(getattr(self, f"{key}_confidence")) <= 1:
                raise ConfigError(f"{key}_confidence: expected a probability in (0, 1], "
                                  f"got {getattr(self, f'{key}_confidence')}")
        for key in ("size_model_none", "size_model_loose", "size_model_relabel", "size_model_unknown"):
            if getattr(self, key) is not None and not 0 < float(getattr(self, key)) <= 1:
                raise ConfigError(f"{key}: expected null or a probability in (0, 1], got {getattr(self, key)}")
        if self.colour_model_weight is not None and not 0 < float(self.colour_model_weight) < 1:
            raise ConfigError(f"colour_model_weight: expected null or a weight in (0, 1), got {self.colour_model_weight}")
        if self.colour_model is not None:
            if sorted(self.colour_model.classes) != sorted(names):
                raise ConfigError(f"colour_model: its colours {sorted(self.colour_model.classes)} are not the colour "
                                  f"models' {sorted(names)}; train one for these colours or leave colour_model out")
        bad = [s for s in self.sizes if s not in BRICK_SIZES]
        if bad or not self.sizes:
            raise ConfigError(f"sizes: expected a non-empty subset of {list(BRICK_SIZES)}, got {list(self.sizes)}")

    @property
    def colour_names(self) -> list[str]:
        return [c.name for c in self.colours]

    def mm(self, key: str) -> float:
        """A ``*_mm`` setting in metres."""
        return float(getattr(self, key)) / 1000.0


def default_config_path() -> Path:
    return Path(__file__).resolve().parent.parent / "configs" / "perception" / "bricks.yaml"


def load_perception_config(path: str | os.PathLike | None = None) -> PerceptionConfig:
    """The perception config at ``path`` (default: the shipped ``bricks.yaml``).

    Raises:
        ConfigError: missing file, bad YAML, unknown keys or bad values.
    """
    p = Path(path) if path is not None else default_config_path()
    if not p.is_file():
        raise ConfigError(f"perception config not found: {p} (write one with `rapnet perception fit`)")
    raw = dict(read_yaml_mapping(p, ConfigError, "a perception config mapping"))
    colours = raw.pop("colours", {}) or {}
    if not isinstance(colours, dict):
        raise ConfigError(f"{p}: colours: expected a mapping name -> {{lab: [L, a, b], cov: 3x3}}")
    models = []
    for name, spec in colours.items():
        if not isinstance(spec, dict) or set(spec) - {"lab", "cov", "pixels"} or "lab" not in spec or "cov" not in spec:
            raise ConfigError(f"{p}: colours.{name}: expected {{lab: [L, a, b], cov: [[..], [..], [..]]}}")
        models.append(ColourModel(str(name), tuple(spec["lab"]), tuple(map(tuple, spec["cov"]))))
    clf = raw.pop("colour_classifier", None)
    if clf is not None:
        if not isinstance(clf, str):
            raise ConfigError(f"{p}: colour_classifier: expected the path of a .npz (relative to the YAML), got {clf!r}")
        clf = ColourClassifier.load(p.parent / clf)
    from rapnet.perception.colour_model import ColourModel as LearnedColours
    from rapnet.perception.size_model import SizeModel
    onnx = {}
    for key, kind in (("size_model", SizeModel), ("colour_model", LearnedColours)):
        path = raw.pop(key, None)
        if path is not None and not isinstance(path, str):
            raise ConfigError(f"{p}: {key}: expected the path of a .onnx (relative to the YAML), got {path!r}")
        onnx[key] = None if path is None else kind(p.parent / path)
    return build_dataclass(PerceptionConfig, {**raw, "colours": tuple(models), "colour_classifier": clf, **onnx}, str(p))


def save_perception_config(path: str | os.PathLike, cfg: PerceptionConfig, header: str = "") -> None:
    """Write ``cfg`` as YAML (atomically), in the layout :func:`load_perception_config` reads; a colour
    classifier goes beside it as ``<stem>.colour.npz`` (written first, also atomically)."""
    from rapnet.io import atomic_write_text

    out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.__dict__.items()
           if k not in ("colours", "colour_classifier", "size_model", "colour_model")}
    if cfg.colour_classifier is not None:  # beside the YAML, which names it
        name = Path(path).with_suffix(".colour.npz").name
        cfg.colour_classifier.save(Path(path).parent / name)
        out["colour_classifier"] = name
    for key in ("size_model", "colour_model"):  # a model stays where it is; the YAML names it relative to itself
        if getattr(cfg, key) is not None:
            out[key] = os.path.relpath(Path(getattr(cfg, key).path).resolve(), Path(path).resolve().parent)
    out["colours"] = {c.name: {"lab": [round(v, 3) for v in c.mean],
                               "cov": [[round(v, 4) for v in row] for row in c.cov]} for c in cfg.colours}
    text = yaml.safe_dump(out, sort_keys=False, default_flow_style=None, width=120)
    atomic_write_text(path, (header + "\n" if header else "") + text)
