"""Colour models of brick plastics in CIE Lab, and per-pixel colour classification.

Each colour is a Gaussian in Lab (OpenCV's float Lab: L in [0, 100], a and b about
[-127, 127]) fitted to labelled pixels of rendered or photographed bricks; a pixel takes
the colour of smallest Mahalanobis distance, or none when even that one is farther than
a threshold. Lab has no hue angle, so red needs no wrap-around handling (in HSV red sits
at both ends of the hue axis); :func:`hue_distance_deg` gives the wrapped hue difference
for callers who threshold in HSV.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rapnet.errors import ConfigError, ShapeError

__all__ = ["ColourModel", "ColourClassifier", "to_lab", "balanced_lab", "chromaticity", "classify_pixels", "fit_colour_model",
           "fit_colour_classifier", "classifier_features", "hue_distance_deg", "palette_gains", "same_plastic",
           "clipped_channels", "top_and_side", "PLASTIC_CHROMATICITY", "BALANCE_MIN_OBJECTS", "CLASSIFIER_INPUTS",
           "CLIP_LEVEL", "MIN_FACE_PX"]

#: Chromaticity (each of r, g, b over their sum) within this of a plastic's is that plastic, lit or
#: in shade: shade scales the channels, their ratios stay.
PLASTIC_CHROMATICITY = 0.03


@dataclass(frozen=True)
class ColourModel:
    """A plastic's colour: a Gaussian in Lab.

    Attributes:
        name: colour name (e.g. ``'bright_red'``).
        mean: (3,) Lab mean.
        cov: (3, 3) Lab covariance (symmetric positive definite).
    """

    name: str
    mean: tuple
    cov: tuple

    def __post_init__(self) -> None:
        m = np.asarray(self.mean, np.float64)
        c = np.asarray(self.cov, np.float64)
        if m.shape != (3,) or c.shape != (3, 3) or not (np.all(np.isfinite(m)) and np.all(np.isfinite(c))):
            raise ConfigError(f"colour {self.name!r}: expected a 3-vector mean and 3x3 covariance, "
                              f"got shapes {m.shape} and {c.shape}")
        if not np.allclose(c, c.T, atol=1e-6) or np.linalg.eigvalsh(c).min() <= 0:
            raise ConfigError(f"colour {self.name!r}: covariance must be symmetric positive definite")
        object.__setattr__(self, "mean", tuple(float(v) for v in m))
        object.__setattr__(self, "cov", tuple(tuple(float(v) for v in row) for row in c))

    @property
    def inv_cov(self) -> np.ndarray:
        return np.linalg.inv(np.asarray(self.cov, np.float64))


def to_lab(image: np.ndarray) -> np.ndarray:
    """Lab (float32, H x W x 3) of a BGR uint8 image (OpenCV channel order)."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ShapeError(f"colour detection needs a BGR image (H, W, 3), got shape {image.shape}")
    img = image.astype(np.float32) / (255.0 if image.dtype == np.uint8 else 1.0)
    return cv2.cvtColor(img, cv2.COLOR_BGR2Lab)


def balanced_lab(bgr: np.ndarray, gains) -> np.ndarray:
    """Lab (float32, same leading shape) of BGR values (0-255, (..., 3): an image or a list of
    colours) under the colour models' lighting: the camera's channel ``gains``
    (:func:`palette_gains`) divided out, clipped to the 8-bit range."""
    bgr = np.asarray(bgr)
    shape = bgr.shape
    img = (np.clip(bgr.reshape(1, -1, 3) / np.asarray(gains, np.float64), 0, 255) / 255.0).astype(np.float32)
    return to_lab(img).reshape(shape)


def chromaticity(image: np.ndarray) -> np.ndarray:
    """float32 (..., 3): each pixel's channels over their sum (unchanged by shading)."""
    rgb = image.astype(np.float32)
    return rgb / np.maximum(rgb.sum(axis=-1, keepdims=True), 1.0)


def same_plastic(a, b, tol: float = PLASTIC_CHROMATICITY) -> np.ndarray:
    """Whether chromaticities ``a`` and ``b`` (..., 3, broadcast against each other;
    :func:`chromaticity`) are of one plastic: within ``tol`` on every channel."""
    return np.all(np.abs(np.asarray(a) - np.asarray(b)) < tol, axis=-1)


def classify_pixels(lab: np.ndarray, models: list[ColourModel], max_distance: float,
                    where: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Nearest colour model of each pixel by Mahalanobis distance.

    Args:
        lab: float32 (H, W, 3) Lab image.
        models: the colour models (index i in the result = ``models[i]``).
        max_distance: pixels farther than this from every model get label -1.
        where: optional bool (H, W): classify only these pixels (others get -1).

    Returns:
        (labels int16 (H, W), -1 = none; distance float32 (H, W) to the nearest model,
        +inf where not classified).
    """
    H, W = lab.shape[:2]
    labels = np.full((H, W), -1, np.int16)
    dist = np.full((H, W), np.inf, np.float32)
    sel = np.ones((H, W), bool) if where is None else where.astype(bool)
    if not models or not sel.any():
        return labels, dist
    px = lab[sel].astype(np.float64)
    d2 = np.empty((len(models), len(px)))
    for i, m in enumerate(models):
        diff = px - np.asarray(m.mean)
        d2[i] = np.einsum("ni,ij,nj->n", diff, m.inv_cov, diff)
    best = d2.argmin(axis=0)
    bd = np.sqrt(d2[best, np.arange(len(px))])
    labels[sel] = np.where(bd <= max_distance, best, -1).astype(np.int16)
    dist[sel] = bd.astype(np.float32)
    return labels, dist


#: Fewer objects than this say too little about the camera's gains: :func:`palette_gains` keeps 1.
BALANCE_MIN_OBJECTS = 3


def _nearest_d2(bgr: np.ndarray, models: list[ColourModel]) -> np.ndarray:
    """(...,) squared Mahalanobis distance of each BGR colour (..., 3; 0..255) to its nearest model."""
    shape = bgr.shape[:-1]
    lab = cv2.cvtColor((np.clip(bgr, 0, 255) / 255).astype(np.float32).reshape(1, -1, 3), cv2.COLOR_BGR2Lab)[0]
    best = np.full(lab.shape[0], np.inf, np.float32)
    for m in models:  # whitened: |L^T (x - mean)|^2 with inv_cov = L L^T
        w = np.linalg.cholesky(m.inv_cov).astype(np.float32)
        y = (lab - np.asarray(m.mean, np.float32)) @ w
        np.minimum(best, np.einsum("ni,ni->n", y, y), out=best)
    return best.reshape(shape)


def palette_gains(colours_bgr: np.ndarray, models: list[ColourModel], prior_sigma: float = 0.3,
                  cap_sigma: float = 3.0, min_objects: int = BALANCE_MIN_OBJECTS) -> np.ndarray:
    """The camera's per-channel gains (B, G, R), from objects whose plastics are in the palette.

    Exposure and white balance scale the three channels (a camera's gain sits before its
    gamma), so one scene's bricks are all off the models by one factor per channel, and a
    plastic can pass for its neighbour (yellow for orange, light grey for sand blue). The
    gains ``g`` are those under which the objects' colours, divided by ``g``, lie nearest the
    models:

        sum_i min(D_i(c_i / g)^2, cap_sigma^2) + |log g|^2 / prior_sigma^2

    with ``D_i`` the Mahalanobis distance of object i to its nearest model; the cap keeps an
    object of no plastic (a distractor, a mixed blob) from pulling the rest. The minimum is
    searched on a grid of log gains (+-0.6 in steps of 0.15), refined twice around the best
    (steps of 0.05, then 0.025).

    Args:
        colours_bgr: (N, 3) each object's colour (e.g. the median over its mask), BGR 0..255.
        models: the palette.
        prior_sigma: spread of the log gains a camera drifts by.
        cap_sigma: the distance (sigma) beyond which an object counts as no plastic.
        min_objects: with fewer objects the gains are 1.

    Returns:
        float64 (3,) gains: ``colour / gains`` is the colour under the models' lighting.
    """
    c = np.asarray(colours_bgr, np.float64).reshape(-1, 3)
    if len(c) < max(min_objects, 1) or not models or not np.all(np.isfinite(c)):
        return np.ones(3)
    best = np.zeros(3)
    for half, step in ((0.6, 0.15), (0.15, 0.05), (0.05, 0.025)):
        ax = np.arange(-half, half + 1e-9, step)
        G = best + np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
        d2 = _nearest_d2(c[None] / np.exp(G)[:, None, :], models)
        cost = np.minimum(d2, cap_sigma ** 2).sum(axis=1) + (G ** 2).sum(axis=1) / prior_sigma ** 2
        best = G[int(np.argmin(cost))]
    return np.exp(best)


def fit_colour_model(name: str, lab_pixels: np.ndarray, min_std: float = 1.0) -> ColourModel:
    """A Gaussian fitted to (N, 3) Lab pixels; each axis' std is at least ``min_std``.

    Raises:
        ConfigError: fewer than 10 pixels.
    """
    px = np.asarray(lab_pixels, np.float64).reshape(-1, 3)
    if len(px) < 10:
        raise ConfigError(f"colour {name!r}: {len(px)} labelled pixels are too few to fit (need >= 10)")
    cov = np.cov(px.T) + np.eye(3) * min_std ** 2
    return ColourModel(name, tuple(px.mean(axis=0)), tuple(map(tuple, cov)))


def hue_distance_deg(h1, h2):
    """Hue difference in degrees on the colour circle (0..180), wrapping at 360."""
    d = np.abs(np.asarray(h1, np.float64) - np.asarray(h2, np.float64)) % 360.0
    return np.minimum(d, 360.0 - d)


#: The inputs a :class:`ColourClassifier` may read, in the order its features stack them.
CLASSIFIER_INPUTS = ("top", "side", "clip")

#: How many features each input gives (:func:`classifier_features`).
_INPUT_WIDTH = {"top": 6, "side": 6, "clip": 3}

#: An object's median raw channel value at or above this is clipped by the sensor.
CLIP_LEVEL = 253.0


def _lab_features(lab: np.ndarray) -> np.ndarray:
    """(N, 6): Lab / 50 and the log of the BGR values over 255 of (N, 3) Lab colours."""
    lab = np.asarray(lab, np.float32).reshape(-1, 3)
    bgr = np.clip(cv2.cvtColor(lab[None], cv2.COLOR_Lab2BGR)[0], 1.0 / 255.0, 1.0)
    return np.hstack([lab / 50.0, np.log(bgr)]).astype(np.float32)


def classifier_features(inputs, lab: np.ndarray, side: np.ndarray | None = None,
                        clipped: np.ndarray | None = None) -> np.ndarray:
    """(N, F) float32 features of N objects for a classifier reading ``inputs``
    (:attr:`ColourClassifier.inputs`).

    Args:
        lab: (N, 3) top colours (OpenCV float Lab).
        side: (N, 3) side colours; None reads the top's (an object with no side seen).
        clipped: (N, 3) bool, the top's clipped channels (B, G, R); None: none clipped.
    """
    lab = np.asarray(lab, np.float32).reshape(-1, 3)
    parts = [_lab_features(lab)]
    if "side" in inputs:
        parts.append(_lab_features(lab if side is None else np.asarray(side, np.float32).reshape(-1, 3)))
    if "clip" in inputs:
        parts.append(np.zeros((len(lab), 3), np.float32) if clipped is None
                     else np.asarray(clipped, np.float32).reshape(-1, 3))
    return np.hstack(parts)


@dataclass(frozen=True, eq=False)
class ColourClassifier:
    """Names the plastic of one object's colour: a small ReLU network fitted on labelled bricks.

    The Gaussians (:class:`ColourModel`) score a colour by its distance to each plastic's
    mean alone; where two plastics overlap under the scene's light (white, light grey and
    tan; orange, yellow and lime) the best boundary between them is not the Gaussians'. This
    one is learned from the colours of many labelled bricks (:func:`fit_colour_classifier`).

    Its ``inputs`` say what it reads of an object, each under the models' lighting (the frame's
    gains divided out):

    - ``top``: the median colour of the top face, as Lab (always read);
    - ``side``: the median colour of the rest of the object's mask (its sides, which the lights
      and highlights strike differently: a second look at the same plastic), as Lab;
    - ``clip``: which channels (B, G, R) of the top's median the sensor clipped (raw value at
      least ``CLIP_LEVEL``): a clipped channel says only that the plastic is at least that bright
      there, and the network learns what the others still tell (orange with its red clipped
      looks yellow in Lab).

    Each Lab colour gives Lab / 50 and the log of the BGR values over 255; the clip flags are
    0 or 1.

    Attributes:
        names: the plastics, one per output.
        mean, std: feature normalisation (:attr:`n_features`,).
        layers: ((W (in, out), b (out,)), ...), ReLU between them.
        inputs: which of ``CLASSIFIER_INPUTS`` it reads (``('top',)`` for files without the field).
    """

    names: tuple
    mean: np.ndarray
    std: np.ndarray
    layers: tuple
    inputs: tuple = ("top",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(str(v) for v in self.inputs))
        if (not self.inputs or self.inputs[0] != "top" or any(v not in CLASSIFIER_INPUTS for v in self.inputs)
                or list(self.inputs) != sorted(self.inputs, key=CLASSIFIER_INPUTS.index)
                or len(set(self.inputs)) != len(self.inputs)):
            raise ConfigError(f"colour classifier: inputs {list(self.inputs)} must start with 'top' and take the others "
                              f"at most once, in the order {list(CLASSIFIER_INPUTS)}")
        n = self.n_features
        dims = [n] + [int(np.shape(b)[0]) for _, b in self.layers]
        ok = (len(self.layers) >= 1 and np.shape(self.mean) == (n,) and np.shape(self.std) == (n,)
              and all(np.shape(W) == (dims[i], dims[i + 1]) for i, (W, _) in enumerate(self.layers))
              and dims[-1] == len(self.names) and len(set(self.names)) == len(self.names))
        if not ok:
            raise ConfigError(f"colour classifier: layer shapes {[np.shape(W) for W, _ in self.layers]} do not chain "
                              f"from {n} features (inputs {list(self.inputs)}) to {len(self.names)} names")
        arrays = [self.mean, self.std] + [a for layer in self.layers for a in layer]
        if not all(np.all(np.isfinite(a)) for a in arrays) or not np.all(np.asarray(self.std) > 0):
            raise ConfigError("colour classifier: weights must be finite and std positive")

    @property
    def n_features(self) -> int:
        return sum(_INPUT_WIDTH[v] for v in self.inputs)

    def features(self, lab: np.ndarray, side: np.ndarray | None = None,
                 clipped: np.ndarray | None = None) -> np.ndarray:
        """(N, :attr:`n_features`) float32 features of N objects (:func:`classifier_features`)."""
        return classifier_features(self.inputs, lab, side, clipped)

    def probabilities(self, lab: np.ndarray, side: np.ndarray | None = None,
                      clipped: np.ndarray | None = None) -> np.ndarray:
        """(N, len(names)) softmax over the plastics of N objects (see :meth:`features`)."""
        x = (self.features(lab, side, clipped) - self.mean) / self.std
        for i, (W, b) in enumerate(self.layers):
            x = x @ W + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        x = x - x.max(axis=1, keepdims=True)
        e = np.exp(x)
        return e / e.sum(axis=1, keepdims=True)

    def save(self, path) -> None:
        """Write as ``.npz`` (atomically)."""
        import io

        from rapnet.io import atomic_write_bytes

        arrays = {"names": np.array(self.names), "mean": self.mean, "std": self.std, "inputs": np.array(self.inputs)}
        for i, (W, b) in enumerate(self.layers):
            arrays[f"W{i}"], arrays[f"b{i}"] = W, b
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path) -> "ColourClassifier":
        """Read a file :meth:`save` wrote.

        Raises:
            ConfigError: missing, truncated or not such a file.
        """
        import zipfile
        from pathlib import Path

        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"colour classifier not found: {p} (write one with `rapnet perception fit --classifier`)")
        try:
            with np.load(p, allow_pickle=False) as z:
                n = sum(1 for k in z.files if k.startswith("W"))
                layers = tuple((z[f"W{i}"].astype(np.float32), z[f"b{i}"].astype(np.float32)) for i in range(n))
                inputs = tuple(str(v) for v in z["inputs"]) if "inputs" in z.files else ("top",)
                return cls(tuple(str(v) for v in z["names"]), z["mean"].astype(np.float32),
                           z["std"].astype(np.float32), layers, inputs)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as e:
            raise ConfigError(f"colour classifier {p} is unreadable ({type(e).__name__}: {e}); "
                              f"refit it with `rapnet perception fit --classifier`") from None


def clipped_channels(bgr: np.ndarray) -> np.ndarray:
    """bool (..., 3): which channels of raw BGR colours (0-255) the sensor clipped (``CLIP_LEVEL``)."""
    return np.asarray(bgr, np.float64) >= CLIP_LEVEL


#: A face or side of fewer pixels than this has no median of its own (:func:`top_and_side`).
MIN_FACE_PX = 10


def top_and_side(image: np.ndarray, top: np.ndarray, whole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median BGR (float64 (3,)) of an object's ``top`` face pixels and of the rest of its
    ``whole`` mask beyond the top's 2-pixel rim (its sides); the top's for the side where the
    rest has fewer than ``MIN_FACE_PX`` pixels. The colour classifier's ``top`` and ``side``
    inputs, before the gains (:class:`ColourClassifier`)."""
    top_bgr = np.median(image[top].astype(np.float64), axis=0)
    rest = whole & ~cv2.dilate(top.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    if int(rest.sum()) < MIN_FACE_PX:
        return top_bgr, top_bgr
    return top_bgr, np.median(image[rest].astype(np.float64), axis=0)


def fit_colour_classifier(lab: np.ndarray, labels, hidden: int = 64, epochs: int = 800, seed: int = 0,
                          names=None, side: np.ndarray | None = None,
                          clipped: np.ndarray | None = None) -> ColourClassifier:
    """A :class:`ColourClassifier` fitted to N objects' colours and their plastics' names.

    ``lab`` (N, 3) are the top colours; ``side`` (N, 3 Lab) and ``clipped`` (N, 3 bool), where
    given, become inputs too (:attr:`ColourClassifier.inputs`). Two hidden layers of ``hidden``
    ReLUs, full-batch Adam (lr 3e-3, weight decay 1e-4) on the cross entropy for ``epochs``
    steps, seeded: the same data give the same weights. ``names`` (default: the labels' own,
    sorted) fixes the outputs; a name without samples still gets one (it is never the most
    probable).

    Raises:
        ConfigError: fewer than 10 colours, or labels and inputs of different lengths.
    """
    import torch

    lab = np.asarray(lab, np.float32).reshape(-1, 3)
    labels = [str(v) for v in labels]
    extra = {k: v for k, v in (("side", side), ("clip", clipped)) if v is not None}
    if len(labels) != len(lab) or len(lab) < 10 or any(len(np.reshape(v, (-1, 3))) != len(lab) for v in extra.values()):
        raise ConfigError(f"colour classifier: {len(lab)} colours and {len(labels)} labels"
                          f"{''.join(f', {len(np.reshape(v, (-1, 3)))} {k}' for k, v in extra.items())}; "
                          "need >= 10 of each, paired")
    names = tuple(sorted(set(labels)) if names is None else names)
    unknown = sorted(set(labels) - set(names))
    if unknown:
        raise ConfigError(f"colour classifier: labels {unknown} are not among the names {list(names)}")
    inputs = ("top",) + tuple(extra)
    x = classifier_features(inputs, lab, side, clipped)
    sizes = (x.shape[1], hidden, hidden, len(names))
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
    y = torch.tensor([names.index(v) for v in labels])
    xt = torch.tensor((x - mean) / std)
    gen = torch.Generator().manual_seed(seed)
    lin = [torch.nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:])]
    with torch.no_grad():
        for m in lin:
            bound = 1.0 / np.sqrt(m.in_features)
            m.weight.uniform_(-bound, bound, generator=gen)
            m.bias.uniform_(-bound, bound, generator=gen)
    net = torch.nn.Sequential(lin[0], torch.nn.ReLU(), lin[1], torch.nn.ReLU(), lin[2])
    opt = torch.optim.Adam(net.parameters(), 3e-3, weight_decay=1e-4)
    for _ in range(int(epochs)):
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(net(xt), y)
        loss.backward()
        opt.step()
    layers = tuple((m.weight.detach().numpy().T.astype(np.float32).copy(), m.bias.detach().numpy().astype(np.float32))
                   for m in lin)
    return ColourClassifier(names, mean.astype(np.float32), std.astype(np.float32), layers, inputs)
