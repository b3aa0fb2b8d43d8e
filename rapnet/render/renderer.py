"""Offscreen MuJoCo rendering of the two rig cameras: colour, metric depth, instance ids.

One :class:`StereoRenderer` keeps one OpenGL context for many scenes (a context costs
about 50 ms to make); each scene gets its own ``MjrContext`` (textures and meshes are
uploaded per model) which :meth:`StereoRenderer.render` frees before it returns. One pass
per camera reads colour and depth together; a third pass on the left camera reads the
segmentation ids. Close the renderer with :meth:`close` or use it as a context manager.

Depth: MuJoCo's depth buffer is read with ``mjDEPTH_ZEROFAR`` (1 at znear, 0 at zfar) and
turned into metric z (distance along the optical axis) in float64:
``z = n*f / ((f - n) * b + n)`` with n, f = znear*extent, zfar*extent. Pixels at the far
plane (no surface) are +inf.
"""

from __future__ import annotations

from dataclasses import dataclass

import time

import cv2
import numpy as np

from rapnet.errors import RenderError
from rapnet.render.gl import import_mujoco, make_gl_context

__all__ = ["StereoRenderer", "RenderedViews", "depth_buffer_to_metric"]


@dataclass
class RenderedViews:
    """Raw renders of one scene.

    Attributes:
        left_rgb, right_rgb: uint8 (H, W, 3), RGB.
        left_depth, right_depth: float32 (H, W) z in metres, +inf where nothing was hit.
        left_geom: int32 (H, W) geom id per left pixel, -1 where nothing.
    """

    left_rgb: np.ndarray
    right_rgb: np.ndarray
    left_depth: np.ndarray
    right_depth: np.ndarray
    left_geom: np.ndarray


def depth_buffer_to_metric(buf: np.ndarray, znear: float, zfar: float) -> np.ndarray:
    """Metric depth (float32, metres) of a ZEROFAR depth buffer; +inf at the far plane."""
    b = buf.astype(np.float64)
    z = (znear * zfar) / ((zfar - znear) * b + znear)
    z[b <= 0.0] = np.inf
    return z.astype(np.float32)


class StereoRenderer:
    """Renders the ``left`` and ``right`` cameras of compiled scenes.

    Args:
        width, height: image size in pixels (the rig's).
    """

    def __init__(self, width: int, height: int) -> None:
        self.mujoco = import_mujoco()
        self.width, self.height = int(width), int(height)
        self._gl = make_gl_context(self.width, self.height)
        #: seconds of the last render: "upload" (scene to the GL context: textures, meshes),
        #: "colour+depth" (one pass per camera reads both), "ids" (segmentation pass)
        self.last_times: dict = {}

    def __enter__(self) -> "StereoRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Free the OpenGL context (idempotent)."""
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def render(self, model, data, segmentation: bool = True, supersample: int = 1) -> RenderedViews:
        """Render both cameras of ``model`` at the state of ``data`` (mj_forward is called).

        With ``supersample=2`` colour is rendered at twice the size and averaged over 2x2
        blocks (centred on the pixel centres, as a sensor integrates over its pixels);
        depth and ids always come from a pass at the native size, sampled at pixel centres.
        """
        mj = self.mujoco
        if self._gl is None:
            raise RenderError("render() called after close()")
        if supersample not in (1, 2):
            raise RenderError(f"supersample must be 1 or 2, got {supersample}")
        ss = int(supersample)
        if model.vis.global_.offwidth < ss * self.width or model.vis.global_.offheight < ss * self.height:
            raise RenderError(
                f"model offscreen buffer {model.vis.global_.offwidth}x{model.vis.global_.offheight} "
                f"is smaller than the renderer's {ss * self.width}x{ss * self.height}"
            )
        self._gl.make_current()
        t0 = time.perf_counter()
        mj.mj_forward(model, data)
        ctx = mj.MjrContext(model, mj.mjtFontScale.mjFONTSCALE_50)
        t1 = time.perf_counter()
        try:
            mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
            ctx.readDepthMap = mj.mjtDepthMap.mjDEPTH_ZEROFAR
            scn = mj.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
            opt, pert, cam = mj.MjvOption(), mj.MjvPerturb(), mj.MjvCamera()
            cam.type = mj.mjtCamera.mjCAMERA_FIXED
            rect = mj.MjrRect(0, 0, self.width, self.height)
            extent = float(model.stat.extent)
            zn, zf = model.vis.map.znear * extent, model.vis.map.zfar * extent
            out = {}
            for name in ("left", "right"):
                cam.fixedcamid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_CAMERA, name)
                if cam.fixedcamid < 0:
                    raise RenderError(f"model has no camera named {name!r}")
                mj.mjv_updateScene(model, data, opt, pert, cam, mj.mjtCatBit.mjCAT_ALL, scn)
                rgb = np.empty((self.height, self.width, 3), np.uint8)
                dbuf = np.empty((self.height, self.width), np.float32)
                mj.mjr_render(rect, scn, ctx)
                mj.mjr_readPixels(rgb, dbuf, rect, ctx)
                if ss > 1:
                    big = mj.MjrRect(0, 0, ss * self.width, ss * self.height)
                    hi = np.empty((ss * self.height, ss * self.width, 3), np.uint8)
                    mj.mjr_render(big, scn, ctx)
                    mj.mjr_readPixels(hi, None, big, ctx)
                    rgb = cv2.resize(hi, (self.width, self.height), interpolation=cv2.INTER_AREA)
                out[name] = (np.flipud(rgb).copy(), depth_buffer_to_metric(np.flipud(dbuf), zn, zf))
            t2 = time.perf_counter()
            geom = np.full((self.height, self.width), -1, np.int32)
            if segmentation:
                geom = self._segment(model, data, scn, opt, pert, cam, rect, ctx)
        finally:
            ctx.free()
        self.last_times = {"upload": t1 - t0, "colour+depth": t2 - t1, "ids": time.perf_counter() - t2}
        return RenderedViews(out["left"][0], out["right"][0], out["left"][1], out["right"][1], geom)

    def _segment(self, model, data, scn, opt, pert, cam, rect, ctx) -> np.ndarray:
        mj = self.mujoco
        cam.fixedcamid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_CAMERA, "left")
        mj.mjv_updateScene(model, data, opt, pert, cam, mj.mjtCatBit.mjCAT_ALL, scn)
        scn.flags[mj.mjtRndFlag.mjRND_SEGMENT] = True
        scn.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = True
        for f in (mj.mjtRndFlag.mjRND_SHADOW, mj.mjtRndFlag.mjRND_REFLECTION):
            scn.flags[f] = False
        try:
            rgb = np.empty((self.height, self.width, 3), np.uint8)
            mj.mjr_render(rect, scn, ctx)
            mj.mjr_readPixels(rgb, None, rect, ctx)
        finally:
            scn.flags[mj.mjtRndFlag.mjRND_SEGMENT] = False
            scn.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = False
        seg = rgb.astype(np.uint32)
        segid = seg[..., 0] + (seg[..., 1] << 8) + (seg[..., 2] << 16)
        lut = np.full(scn.ngeom + 2, -1, np.int32)
        for g in scn.geoms[: scn.ngeom]:
            if g.segid != -1 and g.objtype == mj.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        segid = np.minimum(segid, lut.size - 1)
        return np.flipud(lut[segid]).copy()
