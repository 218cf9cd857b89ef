"""Offscreen MuJoCo rendering for the teacher's frames.

One :class:`FrameRenderer` per environment owns its GL context, its
``MjrContext`` and its scene.  Compared with the renderer Gymnasium gives
Meta-World it

* applies fast settings (no shadow map, no multisampling, no reflections or
  skybox), about 8x faster on a CPU rasteriser; the quality settings only take
  effect when set before the ``MjrContext`` exists, so they are set here;
* makes its own GL context current before *every* render, so several
  environments in one process each get their own frames (Gymnasium only does
  it when the context is created: Metaworld issue 448, Gymnasium issue 736);
* frees its ``MjrContext`` with its own context current, then the context.
  Freeing it while another env's context is current makes every later env
  render black; freeing at interpreter exit after EGL is terminated raises
  ``EGLError`` noise, so live renderers are closed by an ``atexit`` hook that
  runs before MuJoCo's EGL teardown;
* hides the Sawyer (transparent / fingertips only / ghost / visible) and the marker sites.
"""

from __future__ import annotations

import atexit
import os
import weakref
from typing import Optional, Sequence, Union

_GL_BACKEND = os.environ.setdefault("MUJOCO_GL", "egl")  # headless by default
if _GL_BACKEND in ("egl", "osmesa"):
    os.environ.setdefault("PYOPENGL_PLATFORM", _GL_BACKEND)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from rankrl.envs.tasks import FreeCamera  # noqa: E402
from rankrl.errors import ConfigError  # noqa: E402

ROBOT_ALPHA = {"transparent": 0.0, "fingertips": 0.0, "ghost": 0.25, "visible": None}
"""Geom alpha of the robot per visibility mode (``None``: the model's own colours)."""

FINGERTIP_BODIES = ("rightclaw", "rightpad", "leftclaw", "leftpad")
"""The gripper's white and cyan fingers, which ``fingertips`` mode keeps opaque."""

ROBOT_ROOT_BODY = "base"
_SHOWN_SITE_GROUP = 5
_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
_SLOW_SCENE_FLAGS = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
)

_LIVE: "weakref.WeakSet[FrameRenderer]" = weakref.WeakSet()
_ATEXIT_REGISTERED = False


def _close_all_at_exit() -> None:
    for renderer in list(_LIVE):
        renderer.close()


def _register_atexit() -> None:
    # atexit runs handlers last-in first-out.  Registering after the first GL
    # context exists (which is when mujoco.egl registers eglTerminate) makes
    # this hook run before EGL is torn down.
    global _ATEXIT_REGISTERED
    if not _ATEXIT_REGISTERED:
        atexit.register(_close_all_at_exit)
        _ATEXIT_REGISTERED = True


def _gl_context_class() -> type:
    """The GL context class named by ``MUJOCO_GL`` now (``mujoco.GLContext`` is fixed when mujoco is imported)."""
    backend = os.environ.get("MUJOCO_GL", "egl").lower()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend == "glfw":
        from mujoco.glfw import GLContext
    else:
        raise RuntimeError(f"MUJOCO_GL={backend!r}: rankrl renders with 'egl' (headless), 'osmesa' or 'glfw'")
    return GLContext


def apply_fast_quality(model: mujoco.MjModel) -> None:
    """No shadow map and no multisampling.  Must run before any ``MjrContext`` is made for ``model``."""
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0


def robot_geom_ids(model: mujoco.MjModel, root_body: str = ROBOT_ROOT_BODY) -> np.ndarray:
    """Ids of every geom on a body whose kinematic tree root is ``root_body`` (the Sawyer: arm, hand, claws)."""
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root_body)
    if root < 0:
        raise ValueError(f"the model has no body named {root_body!r}")
    robot_bodies = np.flatnonzero(np.asarray(model.body_rootid) == model.body_rootid[root])
    return np.flatnonzero(np.isin(np.asarray(model.geom_bodyid), robot_bodies))


def set_robot_visibility(model: mujoco.MjModel, mode: str, original_rgba: Optional[np.ndarray] = None) -> np.ndarray:
    """Set the robot's geom alpha for ``mode``; returns the robot geoms' original RGBA (pass it back to undo).

    A geom with a material and MuJoCo's default ``rgba`` is drawn in the
    material's colour; its colour is copied from the material so a ghost keeps
    its look rather than turning grey.

    Args:
        model: the MuJoCo model (changed in place).
        mode: ``env.robot``: ``transparent``, ``fingertips``, ``ghost`` or ``visible``.
        original_rgba: the colours a previous call returned, to start from.
    """
    if mode not in ROBOT_ALPHA:
        raise ConfigError("env.robot", mode, f"one of {list(ROBOT_ALPHA)}")
    ids = robot_geom_ids(model)
    if original_rgba is None:
        original_rgba = np.array(model.geom_rgba[ids], dtype=np.float32)
    rgba = original_rgba.copy()
    matid = np.asarray(model.geom_matid)[ids]
    uses_material = (matid >= 0) & np.all(np.isclose(rgba, _DEFAULT_GEOM_RGBA), axis=1)
    alpha = ROBOT_ALPHA[mode]
    if alpha is not None:
        rgba[uses_material] = np.asarray(model.mat_rgba)[matid[uses_material]]
        rgba[:, 3] = alpha
    if mode == "fingertips":
        body_names = [model.body(b).name for b in np.asarray(model.geom_bodyid)[ids]]
        rgba[np.isin(body_names, FINGERTIP_BODIES), 3] = 1.0
    model.geom_rgba[ids] = rgba
    return original_rgba


def camera_id(model: mujoco.MjModel, name: str) -> int:
    """Id of an XML camera; :class:`ConfigError` listing the model's cameras if there is none by that name."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cid < 0:
        names = ["task"] + [model.camera(i).name for i in range(model.ncam)]
        raise ConfigError("env.camera", name, f"one of {names}")
    return int(cid)


def camera_up_points_down(model: mujoco.MjModel, data: mujoco.MjData, cid: int) -> bool:
    """Whether an XML camera's image up-vector (its local +y axis) points below the horizon.

    Args:
        model: the MuJoCo model.
        data: its state (camera poses).
        cid: the camera's id.
    """
    return bool(np.asarray(data.cam_xmat[cid]).reshape(3, 3)[2, 1] < 0.0)


class FrameRenderer:
    """Renders RGB frames of one MuJoCo model/data pair from one camera.

    Args:
        model, data: the simulation (the renderer keeps references, not copies).
        width, height: frame size in pixels.
        camera: a :class:`~rankrl.envs.tasks.FreeCamera` or the id of an XML camera.
        rotation: degrees (0/90/180/270, counter-clockwise) applied to every frame.
        fast: rankrl's fast settings; ``False`` keeps the model's own.
        hide_sites: hide every site (goal markers, fingertip and button-start spheres) ...
        visible_sites: ... except these (moved to their own site group, which stays visible).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        width: int,
        height: int,
        camera: Union[FreeCamera, int],
        rotation: int = 0,
        fast: bool = True,
        hide_sites: bool = True,
        visible_sites: Sequence[str] = (),
    ) -> None:
        if rotation % 90 != 0:
            raise ConfigError("env.rotation", rotation, "one of [0, 90, 180, 270]")
        self.model, self.data = model, data
        self.width, self.height = int(width), int(height)
        self._rot_k = (rotation // 90) % 4
        if fast:
            apply_fast_quality(model)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)

        self.scene = mujoco.MjvScene(model, maxgeom=2000)
        if fast:
            for flag in _SLOW_SCENE_FLAGS:
                self.scene.flags[flag] = 0
        self.option = mujoco.MjvOption()
        if hide_sites:
            self.option.sitegroup[:] = 0
            for name in visible_sites:
                sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
                if sid < 0:
                    raise ValueError(f"the model has no site named {name!r}")
                model.site_group[sid] = _SHOWN_SITE_GROUP
            self.option.sitegroup[_SHOWN_SITE_GROUP] = 1
        self.camera = mujoco.MjvCamera()
        self.set_camera(camera)

        self._gl: Optional[object] = _gl_context_class()(self.width, self.height)
        self._gl.make_current()
        self._con: Optional[mujoco.MjrContext] = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)
        _LIVE.add(self)
        _register_atexit()

    def set_camera(self, camera: Union[FreeCamera, int]) -> None:
        """Switch to a free camera preset or an XML camera id."""
        if isinstance(camera, FreeCamera):
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            self.camera.fixedcamid = -1
            self.camera.lookat[:] = camera.lookat
            self.camera.distance = camera.distance
            self.camera.azimuth = camera.azimuth
            self.camera.elevation = camera.elevation
        else:
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self.camera.fixedcamid = int(camera)

    @property
    def closed(self) -> bool:
        return self._con is None

    def render(self) -> np.ndarray:
        """The current state as a new uint8 array [height, width, 3] (rotated as configured)."""
        if self._con is None:
            raise RuntimeError("render() called on a closed FrameRenderer")
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self.model, self.data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene
        )
        mujoco.mjr_render(self._rect, self.scene, self._con)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._con)
        # OpenGL rows start at the bottom; flip to image order, then rotate.
        frame = self._pixels[::-1]
        if self._rot_k:
            frame = np.rot90(frame, self._rot_k)
        return np.ascontiguousarray(frame)

    def close(self) -> None:
        """Free the MjrContext with this renderer's own GL context current, then the context.  Idempotent."""
        if self._con is None:
            return
        try:
            self._gl.make_current()
            self._con.free()
        finally:
            self._con = None
            gl, self._gl = self._gl, None
            gl.free()
            _LIVE.discard(self)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
