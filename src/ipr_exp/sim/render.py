"""Offscreen MuJoCo rendering: one GL context and one MjrContext per process, reused.

Unlike `mujoco.Renderer`, a single segmentation pass returns both geom ids and metric depth
(the depth buffer of the id pass is the scene geometry), and colour passes skip depth reads.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np


def setup_gl_env() -> None:
    """Default to EGL and a single llvmpipe thread; must run before a GL context exists."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    os.environ.setdefault("LP_NUM_THREADS", "1")


def _gl_context_cls():
    """GLContext class for $MUJOCO_GL, chosen here so it works even if mujoco was imported
    before this package set the default."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


class SceneRenderer:
    """Renders named cameras of one model at arbitrary sizes up to the offscreen buffer."""

    def __init__(self, model: mujoco.MjModel, fog: bool = False, max_geom: int = 4000) -> None:
        setup_gl_env()
        self.model = model
        w, h = model.vis.global_.offwidth, model.vis.global_.offheight
        self._gl = _gl_context_cls()(w, h)
        self._gl.make_current()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scn = mujoco.MjvScene(model, maxgeom=max_geom)
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        f = mujoco.mjtRndFlag
        self._scn.flags[f.mjRND_SHADOW] = 1
        self._scn.flags[f.mjRND_REFLECTION] = 1
        self._scn.flags[f.mjRND_SKYBOX] = 1
        self._scn.flags[f.mjRND_FOG] = 1 if fog else 0
        self._scn.flags[f.mjRND_HAZE] = 1
        extent = model.stat.extent
        self._near = np.float32(model.vis.map.znear * extent)
        self._far = np.float32(model.vis.map.zfar * extent)

    @property
    def far(self) -> float:
        return float(self._far)

    def _update(self, data: mujoco.MjData, cam_id: int) -> None:
        self._cam.fixedcamid = cam_id
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scn)

    def rgb(self, data: mujoco.MjData, cam_id: int, width: int, height: int) -> np.ndarray:
        """Colour image HxWx3 uint8 with shadows, reflections, skybox and fog."""
        self._gl.make_current()
        self._update(data, cam_id)
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scn, self._con)
        buf = np.empty((height, width, 3), np.uint8)
        mujoco.mjr_readPixels(buf, None, rect, self._con)
        return buf[::-1]

    def seg_depth(self, data: mujoco.MjData, cam_id: int, width: int, height: int,
                  ) -> tuple[np.ndarray, np.ndarray]:
        """(geom id HxW int32, -1 = background; metric z-depth HxW float32, NaN = background)."""
        self._gl.make_current()
        self._update(data, cam_id)
        f = mujoco.mjtRndFlag
        flags = self._scn.flags.copy()
        self._scn.flags[f.mjRND_SEGMENT] = 1
        self._scn.flags[f.mjRND_IDCOLOR] = 1
        try:
            rect = mujoco.MjrRect(0, 0, width, height)
            mujoco.mjr_render(rect, self._scn, self._con)
            rgb = np.empty((height, width, 3), np.uint8)
            zb = np.empty((height, width), np.float32)
            mujoco.mjr_readPixels(rgb, zb, rect, self._con)
        finally:
            np.copyto(self._scn.flags, flags)
        segid = (rgb[..., 0].astype(np.int32) | (rgb[..., 1].astype(np.int32) << 8)
                 | (rgb[..., 2].astype(np.int32) << 16))
        n = self._scn.ngeom
        lut = np.full(n + 1, -1, np.int32)
        geom_t = int(mujoco.mjtObj.mjOBJ_GEOM)
        for g in self._scn.geoms[:n]:
            if g.segid != -1 and g.objtype == geom_t:
                lut[g.segid + 1] = g.objid
        gid = lut[np.clip(segid, 0, n)][::-1]
        depth = self.linearize(zb)[::-1]
        depth[gid < 0] = np.nan
        return np.ascontiguousarray(gid), np.ascontiguousarray(depth)

    def linearize(self, zb: np.ndarray) -> np.ndarray:
        """Depth-buffer values (reversed-z, mjDEPTH_ZEROFAR) -> metric depth along the axis.

        Same formula as `mujoco.Renderer` in depth mode."""
        zf, zn = self._far, self._near
        c = np.float32(-0.5) * (-(zf + zn) / (zf - zn)) - np.float32(0.5)
        d = np.float32(-0.5) * (-(np.float32(2) * zf * zn) / (zf - zn))
        return (d / (zb.astype(np.float64) + c)).astype(np.float32)

    def close(self) -> None:
        """Free GL resources (the context is process-local)."""
        if self._con is not None:
            self._gl.make_current()
            self._con.free()
            self._con = None
            self._gl.free()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass
