"""Offscreen MuJoCo rendering of the two rig cameras: colour, metric depth, instance ids.

One :class:`StereoRenderer` keeps one OpenGL context for many scenes (a context is slow
to make); each scene gets its own ``MjrContext`` (textures and meshes are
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
            p = _Passes(mj, model, data, ctx, self.width, self.height)
            geom = np.full((self.height, self.width), -1, np.int32)
            if ss == 1:  # one lit pass per camera gives colour and depth; ids from a flat pass
                (lrgb, ld), (rrgb, rd) = p.lit("left", 1, True), p.lit("right", 1, True)
                t2 = time.perf_counter()
                if segmentation:
                    geom = p.ids("left")[0]
                t_ids = time.perf_counter() - t2
            else:  # depth (and ids) from flat native passes, colour from lit 2x passes
                geom, ld = p.ids("left")
                t_ids = time.perf_counter() - t1
                rd = p.ids("right")[1]
                lrgb, rrgb = p.lit("left", ss, False)[0], p.lit("right", ss, False)[0]
        finally:
            ctx.free()
        total = time.perf_counter() - t1
        self.last_times = {"upload": t1 - t0, "colour+depth": total - t_ids, "ids": t_ids}
        return RenderedViews(lrgb, rrgb, ld, rd, geom)

    def render_camera(self, model, data, camera: str) -> np.ndarray:
        """Colour (uint8 RGB, H x W of the renderer) of any fixed camera of ``model``, e.g. an
        overview camera beside the rig (mj_forward is called)."""
        mj = self.mujoco
        if self._gl is None:
            raise RenderError("render_camera() called after close()")
        self._gl.make_current()
        mj.mj_forward(model, data)
        ctx = mj.MjrContext(model, mj.mjtFontScale.mjFONTSCALE_50)
        try:
            mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
            return _Passes(mj, model, data, ctx, self.width, self.height).lit(camera, 1, False)[0]
        finally:
            ctx.free()


class _Passes:
    """Render passes of one scene in one MjrContext (images top row first)."""

    def __init__(self, mj, model, data, ctx, width: int, height: int) -> None:
        self.mj, self.model, self.data, self.ctx = mj, model, data, ctx
        self.w, self.h = width, height
        self.scn = mj.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
        self.opt, self.pert, self.cam = mj.MjvOption(), mj.MjvPerturb(), mj.MjvCamera()
        self.cam.type = mj.mjtCamera.mjCAMERA_FIXED
        extent = float(model.stat.extent)
        self.zn, self.zf = model.vis.map.znear * extent, model.vis.map.zfar * extent

    def _update(self, name: str) -> None:
        mj = self.mj
        self.cam.fixedcamid = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_CAMERA, name)
        if self.cam.fixedcamid < 0:
            raise RenderError(f"model has no camera named {name!r}")
        mj.mjv_updateScene(self.model, self.data, self.opt, self.pert, self.cam, mj.mjtCatBit.mjCAT_ALL, self.scn)

    def lit(self, name: str, ss: int, with_depth: bool):
        """Colour (uint8 RGB, averaged over ss x ss blocks) and, if asked, metric depth."""
        mj = self.mj
        self._update(name)
        rect = mj.MjrRect(0, 0, ss * self.w, ss * self.h)
        rgb = np.empty((ss * self.h, ss * self.w, 3), np.uint8)
        dbuf = np.empty((self.h, self.w), np.float32) if with_depth else None
        mj.mjr_render(rect, self.scn, self.ctx)
        mj.mjr_readPixels(rgb, dbuf, rect, self.ctx)
        if ss > 1:
            rgb = cv2.resize(rgb, (self.w, self.h), interpolation=cv2.INTER_AREA)
        depth = depth_buffer_to_metric(np.flipud(dbuf), self.zn, self.zf) if with_depth else None
        return np.flipud(rgb).copy(), depth

    def ids(self, name: str):
        """Geom ids (int32, -1 = nothing) and metric depth from a flat (unlit) native pass."""
        mj = self.mj
        self._update(name)
        scn = self.scn
        scn.flags[mj.mjtRndFlag.mjRND_SEGMENT] = True
        scn.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = True
        saved = {f: scn.flags[f] for f in (mj.mjtRndFlag.mjRND_SHADOW, mj.mjtRndFlag.mjRND_REFLECTION)}
        for f in saved:
            scn.flags[f] = False
        rect = mj.MjrRect(0, 0, self.w, self.h)
        rgb = np.empty((self.h, self.w, 3), np.uint8)
        dbuf = np.empty((self.h, self.w), np.float32)
        try:
            mj.mjr_render(rect, scn, self.ctx)
            mj.mjr_readPixels(rgb, dbuf, rect, self.ctx)
        finally:
            scn.flags[mj.mjtRndFlag.mjRND_SEGMENT] = False
            scn.flags[mj.mjtRndFlag.mjRND_IDCOLOR] = False
            for f, v in saved.items():
                scn.flags[f] = v
        seg = rgb.astype(np.uint32)
        segid = seg[..., 0] + (seg[..., 1] << 8) + (seg[..., 2] << 16)
        lut = np.full(scn.ngeom + 2, -1, np.int32)
        for g in scn.geoms[: scn.ngeom]:
            if g.segid != -1 and g.objtype == mj.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        segid = np.minimum(segid, lut.size - 1)
        return np.flipud(lut[segid]).copy(), depth_buffer_to_metric(np.flipud(dbuf), self.zn, self.zf)
