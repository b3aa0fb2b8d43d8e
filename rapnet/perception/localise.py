"""Localisation: a brick's top face in 3D from its mask and a disparity map.

For one mask: the valid disparities inside it are lifted to 3D; the top's points are those
within ``top_band_mm`` below the robust top (80th percentile of height above
the floor); a plane ``d = a*u + b*v + c`` is fitted to their sub-pixel disparities by
least squares with two rounds of outlier rejection (3 MAD). Where the matcher also gives its
cost's own winners (``unary``, a learned preset's ROI path), the plane is moved by their median
offset from it over the fitted pixels: SGM carries the floor's disparity onto a plain top, whose
learned cost is flat, and reads it low by about 0.4 px (1.5 mm at 0.4 m); the winners are noisy
but not biased. Which pixels lie on the top is still told by the regularised map. The top
face is the whole mask's outline (the colour's, sharper than any disparity edge) lifted onto
that plane by ray intersection, less the side faces the camera sees beyond the edges that face
it: a side ``t``
deep (the brick's thickness above the surface around it, at most the thickness of the face
fitted) below an edge whose distance from the camera's foot on the top plane is ``D``, seen from
``h`` above that plane, reaches ``D * t / (h + t)`` beyond the edge, about 2.5 mm for a brick
lying 10 cm off the axis of a camera 38 cm above it, a third of the step from a 1xN to a 2xN.
Its minimum-area rectangle *in metric plane coordinates* gives the top face's centre, long and
short side and yaw. The mask pixels on the plane (measured disparity within the band, or
none) make a second footprint, which takes the sides in wherever the disparity is smooth across
the edge: where it fits another size or face, the measurement carries that doubt (a pick loop
takes such a target last, when the view has cleared), and its area gives the visible fraction. The size is
the brick whose face (two of its dimensions) best fits the top face (with the sides that face's
thickness allows taken off) and whose third dimension fits the
measured thickness (top height above the surface around the mask; over a known floor, at
most the top's height above it). Over a known floor, a
brick lying on it whose measured top is below its decided thickness has its top face moved
up along the viewing ray onto that thickness (a smooth face measured low). The uncertainty comes
from the plane fit's residual spread (disparity), the pixel quantisation of the outline
and the disparity confidence where the matcher gives one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from rapnet.bricks import BRICK_H_M, STUD_H_M, body_m
from rapnet.perception.config import PerceptionConfig
from rapnet.perception.geometry import Rig, fill_holes, plane_height
from rapnet.perception.types import Status

__all__ = ["Measurement", "brick_faces", "face_outline", "decide_size", "size_cost", "measure_brick", "yaw_mod", "symmetry_rad"]

#: Over a known floor, a top lower than this is a brick lying on the floor itself (the
#: lowest brick on a brick, two 1xN on their sides, reaches 15.6 mm; a 2xN on its side 15.8).
ON_FLOOR_M = 0.0135


def brick_faces(size: str) -> list[tuple[float, float, float]]:
    """The faces a brick can show on top: (long, short, thickness) in metres, upright first.

    >>> [tuple(round(1000 * v, 1) for v in f) for f in brick_faces("1x2")]
    [(15.8, 7.8, 9.6), (15.8, 9.6, 7.8), (9.6, 7.8, 15.8)]
    """
    body = body_m(size)
    faces: list[tuple[float, float, float]] = []
    for i, j, k in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
        f = (max(body[i], body[j]), min(body[i], body[j]), body[k])
        if not any(np.allclose(f, g) for g in faces):
            faces.append(f)
    return faces


def face_outline(face) -> tuple[float, float]:
    """(long, short) metres of the outline a face shows from above: the face itself, and for a
    brick on its side or end (a face that is not the upright one) the studs along the edge of its
    top, which then point sideways and stand ``STUD_H_M`` off the face's brick-height side.

    >>> [tuple(round(1000 * v, 1) for v in face_outline(f)) for f in brick_faces("1x4")]
    [(31.8, 7.8), (31.8, 11.3), (11.3, 7.8)]
    """
    long_m, short_m, thick = face
    if abs(thick - BRICK_H_M) < 1e-6:  # upright or upside down: the studs are inside the outline
        return long_m, short_m
    if abs(short_m - BRICK_H_M) < 1e-6:
        short_m += STUD_H_M
    elif abs(long_m - BRICK_H_M) < 1e-6:
        long_m += STUD_H_M
    return max(long_m, short_m), min(long_m, short_m)


def _reading(size: Optional[str], face) -> str:
    """'1x4 on its side' and the like: a size decision and the face it rests on."""
    if size is None or face is None:
        return "no brick"
    body = sorted(v for v in face)
    pose = ("upright" if abs(face[2] - BRICK_H_M) < 1e-6 else
            "on its end" if abs(face[2] - body[-1]) < 1e-6 and body[-1] - body[-2] > 1e-6 else "on its side")
    return f"{size} {pose}"


def symmetry_rad(long_m: float, short_m: float) -> float:
    """The yaw symmetry of a face: 90 deg for a square one, 180 deg otherwise."""
    return math.pi / 2 if abs(long_m - short_m) < 1e-3 else math.pi


def yaw_mod(yaw: float, period: float) -> float:
    """``yaw`` wrapped into [-period/2, period/2)."""
    return (yaw + period / 2) % period - period / 2


def decide_size(long_m: float, short_m: float, thickness_m, sizes, tol_m: float,
                thickness_weight: float = 0.5, sides=None):
    """(size, face (long, short, thickness), footprint error m) of the best-fitting brick face.

    The cost of a face is the mean of its outline's (:func:`face_outline`) two sides' errors
    plus ``thickness_weight`` times the thickness error (1.0 where the thickness is the exact height above a known floor,
    0.5 for the noisier step to the surface around the brick). ``thickness_m`` may be None
    (unknown) or a sequence of alternatives, of which the one nearest each face counts (over
    a known floor: the step to the ring, or the whole height if the brick stands on the
    floor). Returns size None when even the best face is off by more than ``tol_m`` (mean of
    the two sides' errors).
    """
    alts = _alternatives(thickness_m)
    best = (None, None, math.inf, math.inf)
    for s in sizes:
        for f in brick_faces(s):
            lo, sh = (long_m, short_m) if sides is None else sides(f[2])
            foot, cost = _face_cost(lo, sh, alts, f, thickness_weight)
            if cost < best[3]:
                best = (s, f, foot, cost)
    size, face, foot, _ = best
    if foot > tol_m:
        return None, face, foot
    return size, face, foot


def size_cost(long_m: float, short_m: float, thickness_m, size: str, thickness_weight: float = 0.5) -> float:
    """The cost (:func:`decide_size`'s) of the best-fitting face of ``size`` for these measurements."""
    alts = _alternatives(thickness_m)
    return min(_face_cost(long_m, short_m, alts, f, thickness_weight)[1] for f in brick_faces(size))


def _alternatives(thickness_m) -> tuple:
    return () if thickness_m is None else tuple(np.atleast_1d(np.asarray(thickness_m, np.float64)))


def _face_cost(long_m: float, short_m: float, alts: tuple, face, thickness_weight: float) -> tuple[float, float]:
    """(footprint error, cost) of ``face`` (see :func:`decide_size`)."""
    ol, os_ = face_outline(face)
    foot = 0.5 * (abs(long_m - ol) + abs(short_m - os_))
    return foot, foot + (thickness_weight * min(abs(t - face[2]) for t in alts) if alts else 0.0)


@dataclass
class Measurement:
    """What :func:`measure_brick` found (positions None unless status is OK)."""

    status: Status
    reason: str = ""
    centre_cam_m: Optional[np.ndarray] = None
    yaw_cam_rad: Optional[float] = None
    long_axis_cam: Optional[np.ndarray] = None
    footprint_m: Optional[tuple[float, float]] = None
    normal_cam: Optional[np.ndarray] = None
    sigma_m: Optional[np.ndarray] = None
    size: Optional[str] = None
    height_above_floor_m: Optional[float] = None
    thickness_m: Optional[float] = None
    visible_fraction: float = 1.0
    corners_px: Optional[np.ndarray] = None
    valid_pixels: int = 0
    doubt: str = ""     # why the size is less sure than usual (the two footprints disagree)
    top_mask: Optional[np.ndarray] = None   # bool (H, W): the mask's pixels on the fitted top plane


def _plane_fit(u, v, d, rounds: int = 2):
    """Least-squares d = a*u + b*v + c with 3-MAD rejection; (coef, inliers, robust std px)."""
    A = np.stack([u, v, np.ones_like(u)], 1).astype(np.float64)
    keep = np.ones(len(d), bool)
    coef = np.zeros(3)
    for _ in range(rounds + 1):
        if keep.sum() < 3:
            break
        coef = np.linalg.lstsq(A[keep], d[keep], rcond=None)[0]
        r = d - A @ coef
        mad = float(np.median(np.abs(r[keep] - np.median(r[keep])))) * 1.4826
        keep = np.abs(r) <= max(3 * mad, 0.15)
    r = d - A @ coef
    mad = float(np.median(np.abs(r[keep]))) * 1.4826 if keep.any() else math.inf
    return coef, keep, mad


def _thickness(mask: np.ndarray, floor_height: Optional[np.ndarray], top_h: float) -> Optional[float]:
    """Top height minus the median height of a ring around the mask (lower surfaces only)."""
    if floor_height is None:
        return None
    k1, k2 = np.ones((5, 5), np.uint8), np.ones((13, 13), np.uint8)
    ring = cv2.dilate(mask.astype(np.uint8), k2).astype(bool) & ~cv2.dilate(mask.astype(np.uint8), k1).astype(bool)
    h = floor_height[ring]
    h = h[np.isfinite(h) & (h < top_h - 0.004)]
    if len(h) < 10:
        return top_h
    return float(top_h - np.median(h))


def measure_brick(mask: np.ndarray, disp: np.ndarray, rig: Rig, floor_plane, cfg: PerceptionConfig,
                  floor_height: Optional[np.ndarray] = None, confidence: Optional[np.ndarray] = None,
                  exact_floor: bool = False, unary: Optional[np.ndarray] = None) -> Measurement:
    """Locate the top face of the brick under ``mask`` (see the module docstring).

    Args:
        mask: bool (H, W) of the brick (holes are filled first).
        disp: float32 (H, W) disparity (NaN invalid); only pixels under the mask are read.
        rig: focal length, baseline, principal point.
        floor_plane: (n, c) of the tray floor in the camera frame.
        cfg: thresholds (top band, size tolerance, valid fraction, border margin, sizes).
        floor_height: optional (H, W) heights above the floor from the detection disparity
            (for the brick's thickness above what it lies on).
        confidence: optional (H, W) disparity confidence in [0, 1].
        exact_floor: ``floor_plane`` is a measurement (a cell's known tray, or the table around the
            tray raised by the floor's thickness: :attr:`Floor.exact`), not a fit to the floor: a top lower
            than ``ON_FLOOR_M`` is a brick lying on the floor, and its height above the floor
            is its thickness (exact, where the step to the surface around it is noisy).
        unary: optional (H, W) disparity of the matching cost alone (winner-take-all, sub-pixel)
            beside ``disp``'s regularised one: the top face's height is moved by the median
            difference between the two over the fitted top pixels (:func:`_unary_offset`), the
            only ones read (pixels of the mask with a valid ``disp``).
    """
    H, W = mask.shape
    m = fill_holes(mask)
    area = int(m.sum())
    if area == 0:
        return Measurement(Status.NO_DISPARITY, "empty mask")
    ys, xs = np.nonzero(m)
    b = cfg.border_margin_px
    if xs.min() < b or ys.min() < b or xs.max() >= W - b or ys.max() >= H - b:
        return Measurement(Status.CUT_BY_BORDER, f"the mask reaches the image border (within {b} px): "
                           "the footprint is unknown")
    d = disp[ys, xs]
    ok = np.isfinite(d) & (d > 0)
    n_ok = int(ok.sum())
    if n_ok < max(12, cfg.min_valid_fraction * area):
        return Measurement(Status.NO_DISPARITY, f"{n_ok} of {area} mask pixels have a disparity "
                           f"(need {100 * cfg.min_valid_fraction:.0f} % and >= 12)", valid_pixels=n_ok)
    u, v, dv = xs[ok].astype(np.float64), ys[ok].astype(np.float64), d[ok].astype(np.float64)
    pts = rig.backproject(u, v, dv)
    h = plane_height(pts, floor_plane)
    top = float(np.percentile(h, 80))
    band = h >= top - cfg.mm("top_band_mm")
    if band.sum() < 6:
        band = np.ones_like(band)
    coef, keep, spread_px = _plane_fit(u[band], v[band], dv[band])
    coef_h = coef
    if unary is not None:
        fit = np.nonzero(ok)[0][np.nonzero(band)[0][keep]]
        coef_h = coef + np.array([0.0, 0.0, _unary_offset(unary[ys[fit], xs[fit]], coef, xs[fit], ys[fit])])
    return _footprint(m, xs, ys, disp, coef, spread_px, int(keep.sum()), rig, floor_plane, cfg,
                      floor_height, confidence, n_ok, exact_floor, coef_h)


#: The unary disparities within this many pixels of the fitted top plane count (:func:`_unary_offset`).
UNARY_REACH_PX = 1.5


def _unary_offset(unary: np.ndarray, coef, xs, ys) -> float:
    """Median of ``unary`` minus the plane ``coef`` over the top's pixels, in pixels (0 if too few).

    SGM carries the disparity of the floor around a plain top onto it (the learned cost is flat
    there, so the smoothness term decides): the top reads low, towards the floor. The cost's own
    winners are noisier but unbiased; their median offset from the fitted plane, over the pixels
    within ``UNARY_REACH_PX`` of it, moves the plane back. Fewer than 12 such pixels, or under a
    third of the top's, leave it alone."""
    r = np.asarray(unary, np.float64) - (coef[0] * xs + coef[1] * ys + coef[2])
    r = r[np.isfinite(r) & (np.abs(r) <= UNARY_REACH_PX)]
    if len(r) < max(12, len(xs) / 3):
        return 0.0
    return float(np.median(r))


def _footprint(m, xs, ys, disp, coef, spread_px, n_fit, rig: Rig, floor_plane, cfg, floor_height, confidence,
               n_ok, exact_floor: bool = False, coef_h=None) -> Measurement:
    # the plane fitted to ``disp`` tells which mask pixels lie on the top; ``coef_h`` (the same plane
    # moved by the unary cost, or it) places the top in 3D
    dp_fit = coef[0] * xs + coef[1] * ys + coef[2]
    dp = dp_fit if coef_h is None else coef_h[0] * xs + coef_h[1] * ys + coef_h[2]
    if not (np.all(dp > 0) and np.all(dp_fit > 0)):
        return Measurement(Status.NO_DISPARITY, "the top-face plane leaves the valid disparities", valid_pixels=n_ok)
    # the size's footprint: the mask pixels on the plane (within the band, or without a disparity)
    d = disp[ys, xs]
    band_px = dp_fit * dp_fit / rig.fb * cfg.mm("top_band_mm")  # top_band in disparity at that depth
    on = ~np.isfinite(d) | (np.abs(d - dp_fit) <= band_px)
    foot = np.zeros_like(m)
    foot[ys[on], xs[on]] = True
    foot = cv2.morphologyEx(foot.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    if foot.sum() < 6:
        foot = m
    P = rig.backproject(xs, ys, dp)  # the whole mask on the top plane
    # the top plane's normal (towards the camera) and an in-plane basis
    centre0 = P.mean(axis=0)
    n = np.linalg.svd(P - centre0, full_matrices=False)[2][2] if len(P) >= 3 else np.array([0, 0, -1.0])
    if n @ centre0 > 0:
        n = -n
    e1 = np.array([1.0, 0, 0]) - n[0] * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    in_plane = lambda c: centre0 + (c[0] / 1000.0) * e1 + (c[1] / 1000.0) * e2

    def plane_rect(Q):  # minimum-area rectangle on the plane, mm for float precision
        return cv2.minAreaRect((np.stack([(Q - centre0) @ e1, (Q - centre0) @ e2], 1) * 1000.0).astype(np.float32))

    pix = float(centre0[2]) / rig.focal_px  # one pixel on the plane, metres (outline sits half a pixel inside)
    (qc, qs, ang) = plane_rect(P[foot[ys, xs]])  # the band's pixels are mask pixels
    long_m, short_m = max(qs) / 1000.0 + pix, min(qs) / 1000.0 + pix
    top_h = float(plane_height(in_plane(qc), floor_plane))
    on_floor = exact_floor and top_h < ON_FLOOR_M
    thick = top_h if on_floor else _thickness(m, floor_height, top_h)
    if exact_floor and thick is not None:
        # nothing lies below a known floor: a ring read lower than it (a plain floor's guessed
        # disparities) cannot make the brick thicker than its top's height above the floor
        thick = min(thick, top_h)
    # over a known floor a high top is a brick on something (the step to its ring) or a brick
    # standing on its end on the floor (its whole height): a ring of other bricks around a
    # standing brick reads a step far short of its height
    standing = exact_floor and not on_floor and thick is not None
    alts = (thick, top_h) if standing else thick
    # the band's footprint: its size is the cross-check, its area over its face the visible fraction
    band_size, band_face, _ = decide_size(long_m, short_m, alts, cfg.sizes, cfg.mm("size_tolerance_mm"),
                                          1.0 if on_floor else 0.5)
    vis = float(min(1.0, long_m * short_m / np.prod(face_outline(band_face)))) if band_face else 1.0
    # the top face: the whole mask's outline (the colour's, sharper than any disparity edge) less
    # the sides seen beyond the edges that face the camera, which reach down to the surface around
    # the brick (its thickness) and no further than the face fitted allows (each face its own depth)
    nf, cf = floor_plane
    cam_h = float(cf) - top_h  # the camera's height above the top plane
    foot_q = (-np.asarray(nf, np.float64) * cam_h - centre0) @ np.stack([e1, e2], 1) * 1000.0
    depth = max(0.0, top_h if thick is None else thick)
    outline = plane_rect(P)

    def top_face(face_thick: float):
        return _side_faces_off(outline[0], outline[1], outline[2], foot_q, 1000.0 * cam_h,
                               1000.0 * min(depth, face_thick))

    def sides(face_thick: float):
        w_, h_ = (v / 1000.0 + pix for v in top_face(face_thick)[1])
        return max(w_, h_), min(w_, h_)

    size, face, _ = decide_size(0.0, 0.0, alts, cfg.sizes, cfg.mm("size_tolerance_mm"),
                                  1.0 if on_floor else 0.5, sides=sides)
    doubt = "" if (size, face) == (band_size, band_face) else (
        f"its outline less its sides fits {_reading(size, face)}, its pixels on the top plane "
        f"{_reading(band_size, band_face)}")
    qc, qs = top_face(face[2] if face is not None else depth)
    ang = outline[2]
    w, hgt = qs[0] / 1000.0 + pix, qs[1] / 1000.0 + pix
    a = math.radians(ang)
    axis_w = math.cos(a) * e1 + math.sin(a) * e2
    axis_h = -math.sin(a) * e1 + math.cos(a) * e2
    top_long, top_short, long_ax = (w, hgt, axis_w) if w >= hgt else (hgt, w, axis_h)
    centre = in_plane(qc)
    if face is not None and standing:
        thick = min(alts, key=lambda t: abs(t - face[2]))
    if on_floor and size is not None and top_h < face[2]:
        # a brick lying on the floor has its top at its thickness above it: a lower top is the
        # matcher filling a smooth face in from the floor around it (a brick on its side), so
        # the top face is moved up along its viewing ray onto the height the brick must have
        centre = _on_height(centre, floor_plane, face[2])
        top_h = thick = face[2]
    period = symmetry_rad(face[0], face[1]) if face else math.pi
    yaw = yaw_mod(math.atan2(long_ax[1], long_ax[0]), period)
    sigma = _sigma(centre, spread_px, n_fit, rig, confidence, m)
    corners = np.array([centre + sx * top_long / 2 * long_ax + sy * top_short / 2 * np.cross(n, long_ax)
                        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    meas = Measurement(Status.OK, "", centre, yaw, long_ax, (top_long, top_short), n, sigma, size, top_h, thick, vis,
                       rig.project(corners), n_ok, doubt, foot)
    if size is None:
        meas.status, meas.reason = Status.UNKNOWN_SIZE, (
            f"footprint {1000 * top_long:.1f} x {1000 * top_short:.1f} mm fits no brick of {list(cfg.sizes)} "
            f"within {cfg.size_tolerance_mm} mm")
    elif vis < cfg.min_visible_fraction:
        meas.status, meas.reason = Status.OCCLUDED, f"only {100 * vis:.0f} % of the top face is visible"
    return meas


def _side_faces_off(qc, qs, ang: float, foot, cam_h: float, depth: float):
    """The rectangle (centre ``qc``, sides ``qs``, angle ``ang`` degrees as from
    ``cv2.minAreaRect``; top-plane coordinates, mm) less the side faces seen beyond its edges.

    An edge with the camera's foot ``foot`` (the point of the top plane below the camera) beyond
    it shows the brick's side below it, ``depth`` deep; lifted onto the top plane along the
    viewing rays, that side reaches ``D * depth / (cam_h + depth)`` beyond the edge, towards the
    foot (``D``: the foot's distance from the edge, ``cam_h``: the camera's height above the top
    plane). Edges with the foot behind them show no side.

    A 40 x 20 mm rectangle 80-120 mm from the foot, seen from 370 mm above with sides 10 mm deep,
    loses 80 * 10 / 380 = 2.1 mm on its near edge:

    >>> c, s = _side_faces_off((100.0, 0.0), (40.0, 20.0), 0.0, np.zeros(2), 370.0, 10.0)
    >>> [round(float(v), 2) for v in (c[0], s[0], s[1])]
    [101.05, 37.89, 20.0]
    """
    a = math.radians(ang)
    c = np.array(qc, np.float64)
    size = np.array(qs, np.float64)
    for k, u in enumerate((np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)]))):
        lo, hi, f = c @ u - size[k] / 2, c @ u + size[k] / 2, float(np.asarray(foot) @ u)
        if f > hi:
            hi -= (f - hi) * depth / (cam_h + depth)
        elif f < lo:
            lo += (lo - f) * depth / (cam_h + depth)
        hi = max(hi, lo + 1e-3)
        c = c + ((lo + hi) / 2 - c @ u) * u
        size[k] = hi - lo
    return tuple(c), tuple(size)


def _on_height(p: np.ndarray, floor_plane, height_m: float) -> np.ndarray:
    """The point of the viewing ray through ``p`` (camera frame) at ``height_m`` above the floor."""
    n, c = floor_plane
    return p * ((height_m - c) / float(p @ n))


def _sigma(centre, spread_px, n_fit, rig: Rig, confidence, m) -> np.ndarray:
    """One-sigma (x, y, z) of the centre: the plane's disparity error and half a pixel of outline."""
    conf = 1.0
    if confidence is not None:
        c = confidence[m]
        c = c[np.isfinite(c)]
        conf = float(np.clip(np.median(c), 0.05, 1.0)) if len(c) else 0.05
    sd = max(spread_px, 0.1) / math.sqrt(max(n_fit, 1)) * 3.0 / conf + 0.05  # px, floor for model error
    z = float(centre[2])
    sz = z * z / rig.fb * sd
    s_pix = 0.5 * z / rig.focal_px
    sx = math.hypot(abs(centre[0]) / z * sz, s_pix)
    sy = math.hypot(abs(centre[1]) / z * sz, s_pix)
    return np.array([sx, sy, sz])
