"""Synthetic checkerboard views of a known rig, for tests with exact answers.

Each view is rendered by inverse mapping: every output pixel is split into
``supersample x supersample`` samples; each sample is undistorted to a ray
(``cv2.undistortPoints`` with tight iteration criteria), the ray is intersected with the
board plane, and the board pattern (black/white squares, a white quiet zone, a grey
background) is read at the hit point. Averaging the samples anti-aliases the edges; a
small Gaussian blur stands in for the lens and noise and 8-bit quantisation for the
sensor. The rays depend only on the camera, so they are computed once per camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from rapnet.calib.corners import Board
from rapnet.errors import ValueRangeError
from rapnet.types import StereoCalibration

__all__ = ["SyntheticRig", "SyntheticViews", "pixel_rays", "render_board_view", "random_board_poses",
           "render_stereo_views"]

_UNDIST_CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)


def _rodrigues(rvec) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))[0]


@dataclass(frozen=True)
class SyntheticRig:
    """A stereo rig with known intrinsics, distortion and extrinsics.

    Attributes:
        calib: the true calibration (unrectified: K1 D1 K2 D2 R T image_size).
        gain2, offset2: photometric response of the right camera relative to the left
            (right = gain2 * left + offset2, in grey levels).
    """

    calib: StereoCalibration
    gain2: float = 1.0
    offset2: float = 0.0

    @classmethod
    def default(cls, width: int = 320, height: int = 240, baseline_m: float = 0.06,
                gain2: float = 1.0, offset2: float = 0.0) -> "SyntheticRig":
        """A plausible small rig: ~60 deg cameras, moderate barrel distortion, a slight
        toe-in and height offset of the right camera."""
        s = width / 320.0
        K1 = np.array([[280.0 * s, 0, 163.0 * s], [0, 281.5 * s, 118.5 * s], [0, 0, 1]])
        K2 = np.array([[283.0 * s, 0, 157.5 * s], [0, 284.0 * s, 121.0 * s], [0, 0, 1]])
        D1 = np.array([-0.12, 0.05, 0.0008, -0.0005, 0.0])
        D2 = np.array([-0.10, 0.03, -0.0006, 0.0004, 0.0])
        R = _rodrigues([0.006, -0.02, 0.004])
        T = np.array([-baseline_m, 0.0012, 0.0008])
        calib = StereoCalibration(K1, D1, K2, D2, R, T, (width, height))
        return cls(calib, gain2, offset2)


@dataclass
class SyntheticViews:
    """Rendered views and their ground truth.

    Attributes:
        left, right: lists of uint8 (H, W) images.
        rvecs, tvecs: board poses in the left camera frame (board -> left camera).
        corners_left, corners_right: true projections of the inner corners, (N, 2) each.
    """

    left: list = field(default_factory=list)
    right: list = field(default_factory=list)
    rvecs: list = field(default_factory=list)
    tvecs: list = field(default_factory=list)
    corners_left: list = field(default_factory=list)
    corners_right: list = field(default_factory=list)


def pixel_rays(K: np.ndarray, D: np.ndarray, image_size: tuple[int, int], supersample: int) -> np.ndarray:
    """Normalised rays (x, y) of the samples of every pixel of a distorted camera.

    Returns:
        float64 (H, W, S*S, 2): for each pixel, its sample rays ``(x/z, y/z)``; pixel
        centres are at integer coordinates (OpenCV's convention).
    """
    w, h = image_size
    s = int(supersample)
    off = (np.arange(s) + 0.5) / s - 0.5
    oy, ox = np.meshgrid(off, off, indexing="ij")
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pu = u[:, :, None] + ox.ravel()[None, None]
    pv = v[:, :, None] + oy.ravel()[None, None]
    pts = np.stack([pu.ravel(), pv.ravel()], axis=1).reshape(-1, 1, 2)
    rays = cv2.undistortPoints(pts, K, D, criteria=_UNDIST_CRIT)
    return rays.reshape(h, w, s * s, 2)


def _board_value(px: np.ndarray, py: np.ndarray, board: Board, margin_sq: float) -> np.ndarray:
    """Reflectance at board coordinates (metres): squares, white quiet zone, grey outside."""
    sq = board.square_m
    a = np.floor(px / sq)
    b = np.floor(py / sq)
    black = ((a + b) % 2) == 0
    on_squares = (a >= -1) & (a <= board.cols - 1) & (b >= -1) & (b <= board.rows - 1)
    lo_x, hi_x = -(1 + margin_sq) * sq, (board.cols + margin_sq) * sq
    lo_y, hi_y = -(1 + margin_sq) * sq, (board.rows + margin_sq) * sq
    on_board = (px >= lo_x) & (px <= hi_x) & (py >= lo_y) & (py <= hi_y)
    val = np.full(px.shape, 0.4)
    val[on_board] = 0.9
    val[on_squares & black] = 0.08
    return val


def render_board_view(rays: np.ndarray, R_cb: np.ndarray, t_cb: np.ndarray, board: Board, *,
                      gain: float = 1.0, offset: float = 0.0, blur_sigma: float = 0.4,
                      noise_sigma: float = 1.0, rng: np.random.Generator | None = None,
                      margin_sq: float = 0.8) -> np.ndarray:
    """Render one view of ``board`` posed at (R_cb, t_cb) (board -> camera).

    Args:
        rays: (H, W, S, 2) sample rays from :func:`pixel_rays`.
        R_cb, t_cb: rotation (3, 3) and translation (3,) metres of the board in the camera.
        gain, offset: grey level = gain * 255 * reflectance + offset.
        blur_sigma: Gaussian blur in pixels after supersampling (0 = none).
        noise_sigma: additive Gaussian noise in grey levels (0 = none).

    Returns:
        uint8 (H, W) image.
    """
    h, w, s, _ = rays.shape
    r = np.concatenate([rays, np.ones((h, w, s, 1))], axis=-1)
    n = R_cb[:, 2]
    denom = r @ n
    depth = np.where(np.abs(denom) > 1e-12, float(n @ t_cb) / np.where(denom == 0, 1, denom), -1.0)
    hit = depth[..., None] * r - t_cb
    local = hit @ R_cb  # R_cb^T (X - t) for row vectors
    val = _board_value(local[..., 0], local[..., 1], board, margin_sq)
    val[depth <= 0] = 0.4
    img = val.mean(axis=2) * 255.0
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    img = gain * img + offset
    if noise_sigma > 0:
        rng = rng or np.random.default_rng(0)
        img = img + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _corners_inside(pts: np.ndarray, image_size: tuple[int, int], margin: float) -> bool:
    w, h = image_size
    return bool(np.all((pts[:, 0] >= margin) & (pts[:, 0] <= w - 1 - margin)
                       & (pts[:, 1] >= margin) & (pts[:, 1] <= h - 1 - margin)))


def random_board_poses(rig: SyntheticRig, board: Board, n: int, rng: np.random.Generator, *,
                       z_range: tuple[float, float] = (0.3, 0.55), max_tilt_deg: float = 35.0,
                       margin_px: float = 6.0, max_tries: int = 5000) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random board poses (rvec, tvec) in the left camera frame, fully seen by both cameras.

    The board is tilted up to ``max_tilt_deg`` about x and y (tilt makes the focal length
    observable), rolled up to 25 degrees, at depths in ``z_range`` metres; the whole
    board including its quiet zone projects inside both images with ``margin_px``.
    """
    c = rig.calib
    outline = np.array([[-1.8, -1.8], [board.cols + 0.8, -1.8], [board.cols + 0.8, board.rows + 0.8],
                        [-1.8, board.rows + 0.8]]) * board.square_m
    outline = np.hstack([outline, np.zeros((4, 1))])
    centre = np.array([(board.cols - 1) / 2.0, (board.rows - 1) / 2.0, 0.0]) * board.square_m
    poses = []
    for _ in range(max_tries):
        if len(poses) == n:
            break
        tilt = np.radians(rng.uniform(-max_tilt_deg, max_tilt_deg, 2))
        roll = np.radians(rng.uniform(-25, 25))
        R_cb = _rodrigues([tilt[0], tilt[1], 0.0]) @ _rodrigues([0.0, 0.0, roll])
        z = rng.uniform(*z_range)
        xy = rng.uniform(-0.5, 0.5, 2) * z * np.array([c.image_size[0] / c.K1[0, 0], c.image_size[1] / c.K1[1, 1]]) * 0.6
        t_cb = np.array([xy[0], xy[1], z]) - R_cb @ centre
        pts = np.vstack([board.object_points().astype(np.float64), outline])
        rv = cv2.Rodrigues(R_cb)[0]
        pl = cv2.projectPoints(pts, rv, t_cb, c.K1, c.D1)[0].reshape(-1, 2)
        R_r, t_r = c.R @ R_cb, c.R @ t_cb + c.T
        pr = cv2.projectPoints(pts, cv2.Rodrigues(R_r)[0], t_r, c.K2, c.D2)[0].reshape(-1, 2)
        if _corners_inside(pl, c.image_size, margin_px) and _corners_inside(pr, c.image_size, margin_px):
            poses.append((rv.ravel(), t_cb))
    if len(poses) < n:
        raise ValueRangeError(f"found only {len(poses)} of {n} board poses seen by both cameras; "
                              f"widen z_range or shrink the board")
    return poses


def render_stereo_views(rig: SyntheticRig, board: Board, n: int, seed: int = 0, *,
                        supersample: int = 4, noise_sigma: float = 1.0, blur_sigma: float = 0.4,
                        z_range: tuple[float, float] = (0.3, 0.55), max_tilt_deg: float = 35.0) -> SyntheticViews:
    """Render ``n`` stereo views of ``board`` in random poses, with their true corners."""
    rng = np.random.default_rng(seed)
    c = rig.calib
    rays1 = pixel_rays(c.K1, c.D1, c.image_size, supersample)
    rays2 = pixel_rays(c.K2, c.D2, c.image_size, supersample)
    out = SyntheticViews()
    obj = board.object_points().astype(np.float64)
    for rv, t_cb in random_board_poses(rig, board, n, rng, z_range=z_range, max_tilt_deg=max_tilt_deg):
        R_cb = _rodrigues(rv)
        R_r, t_r = c.R @ R_cb, c.R @ t_cb + c.T
        out.left.append(render_board_view(rays1, R_cb, t_cb, board, noise_sigma=noise_sigma,
                                          blur_sigma=blur_sigma, rng=rng))
        out.right.append(render_board_view(rays2, R_r, t_r, board, gain=rig.gain2, offset=rig.offset2,
                                           noise_sigma=noise_sigma, blur_sigma=blur_sigma, rng=rng))
        out.rvecs.append(rv)
        out.tvecs.append(t_cb)
        out.corners_left.append(cv2.projectPoints(obj, rv, t_cb, c.K1, c.D1)[0].reshape(-1, 2))
        out.corners_right.append(
            cv2.projectPoints(obj, cv2.Rodrigues(R_r)[0], t_r, c.K2, c.D2)[0].reshape(-1, 2))
    return out
