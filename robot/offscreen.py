"""Offscreen OpenGL for MuJoCo's renderer: which platform works on this machine (EGL, else
OSMesa; no window, display or GPU needed, Mesa renders in software) and a render context on it.
Each platform is tried once, in a child process, so a broken driver cannot take the caller down.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from collections.abc import Callable, Mapping
from typing import Any

import mujoco
import numpy as np

BACKENDS = ("egl", "osmesa")
"""Offscreen OpenGL platforms, in the order tried (MuJoCo's ``MUJOCO_GL`` names)."""


DEBIAN_PACKAGES = {"egl": "libegl1 libgl1-mesa-dri libopengl0", "osmesa": "libosmesa6"}


#: Seconds a child process may take to open a context before its backend counts as broken.
PROBE_TIMEOUT_S = 60.0


_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=".1"/></worldbody></mujoco>')
r = mujoco.Renderer(m, 16, 16)
r.update_scene(mujoco.MjData(m))
assert r.render().shape == (16, 16, 3)
"""


class RenderError(ValueError):
    """A trace, an option or a machine a video cannot be made from; the message is one
    sentence."""


def choose_backend(works: Callable[[str], bool], env: Mapping[str, str]) -> str:
    """The first offscreen backend that ``works``: the one ``PYOPENGL_PLATFORM`` or
    ``MUJOCO_GL`` names if either does (and only that one), else egl, then osmesa.

    Raises:
        RenderError: none works; the message names the Debian packages to install.
    """
    for var in ("PYOPENGL_PLATFORM", "MUJOCO_GL"):
        asked = env.get(var, "").strip().lower()
        if var == "PYOPENGL_PLATFORM" and asked and asked not in BACKENDS:
            raise RenderError(
                f"PYOPENGL_PLATFORM={asked}: rendering offscreen needs egl or osmesa; unset it"
            )
        if asked in BACKENDS:
            if works(asked):
                return asked
            raise RenderError(
                f"{var}={asked}, but {asked.upper()} does not work on this machine: install "
                f"Debian's {DEBIAN_PACKAGES[asked]}, or unset {var}"
            )
    for backend in BACKENDS:
        if works(backend):
            return backend
    raise RenderError(
        "no offscreen OpenGL for MuJoCo on this machine (neither EGL nor OSMesa works): "
        f"install Debian's {DEBIAN_PACKAGES['egl']} (apt-get install "
        f"{DEBIAN_PACKAGES['egl']}), or {DEBIAN_PACKAGES['osmesa']}"
    )


def _works(backend: str) -> bool:
    # A child process: a backend that fails in this one would leave PyOpenGL bound to it.
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            timeout=PROBE_TIMEOUT_S,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


@functools.cache
def gl_backend() -> str:
    """The offscreen OpenGL backend of this machine (see :func:`choose_backend`), found once
    per process by opening a context in a child process."""
    return choose_backend(_works, os.environ)


class _Offscreen:
    """An offscreen OpenGL context with MuJoCo's render context in it: what
    ``mujoco.Renderer`` holds, with the backend chosen here rather than by ``MUJOCO_GL``
    when ``mujoco`` was first imported."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, backend: str) -> None:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
        except ImportError as exc:
            raise RenderError(
                f"cannot use {backend.upper()}: {' '.join(str(exc).split())}"
            ) from None
        # The offscreen framebuffer is sized from the model when the render context is made.
        model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(height, model.vis.global_.offheight)
        self._gl: Any = None
        try:
            self._gl = GLContext(width, height)
            self._gl.make_current()
        except Exception as exc:  # the child process could, this one cannot (a driver's error)
            raise RenderError(
                f"cannot open an offscreen {backend.upper()} context: {' '.join(str(exc).split())}"
            ) from None
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def draw(self, scene: mujoco.MjvScene, label: tuple[str, str] | None) -> np.ndarray:
        """The scene as RGB pixels (height, width, 3), top row first (a new array)."""
        self._gl.make_current()
        mujoco.mjr_render(self.rect, scene, self.context)
        if label is not None:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL,
                mujoco.mjtGridPos.mjGRID_TOPLEFT,
                self.rect,
                label[0],
                label[1],
                self.context,
            )
        mujoco.mjr_readPixels(self._pixels, None, self.rect, self.context)
        return self._pixels[::-1].copy()

    def close(self) -> None:
        if self._gl is None:
            return
        self._gl.make_current()
        self.context.free()
        self._gl.free()
        self._gl = None
