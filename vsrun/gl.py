"""The OpenGL platform MuJoCo renders with (``MUJOCO_GL``), chosen before MuJoCo is imported.

MuJoCo reads ``MUJOCO_GL`` once, when it is imported; unset, it renders through GLFW, which needs a
display. On Linux without one (a server over SSH, CI, a container) :func:`choose_gl` sets the first
headless platform available here: EGL (with a device, the way MuJoCo's EGL context opens its display),
then OSMesa. ``import vsrun`` calls it, so every entry point (the CLI, a library user, campaign and sweep
workers, which import vsrun before anything renders) gets it. A value the user set is kept, and so is the
choice of a process that imported MuJoCo before vsrun (too late to change it).
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import MutableMapping

__all__ = ["HEADLESS", "choose_gl", "egl_works", "osmesa_works"]

HEADLESS = ("egl", "osmesa")  # in the order they are tried
_MAX_DEVICES = 16


def egl_works() -> bool:
    """libEGL has the entry points MuJoCo's EGL context opens its display with (EGL_EXT_device_enumeration,
    EGL_EXT_platform_device) and at least one device. Initialising a display is left to MuJoCo (Mesa loads
    its rasteriser then, which costs more than the enumeration); either is paid once per process tree
    (workers inherit the variable)."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return False
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_address = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    display_address = egl.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
    if not query_address or not display_address:
        return False
    query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                             ctypes.POINTER(ctypes.c_int))(query_address)
    devices, count = (ctypes.c_void_p * _MAX_DEVICES)(), ctypes.c_int(0)
    return bool(query(_MAX_DEVICES, devices, ctypes.byref(count))) and count.value > 0


def osmesa_works() -> bool:
    """The OSMesa library loads (software rendering without any display or device)."""
    for name in ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"):
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def choose_gl(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Set ``MUJOCO_GL`` to a headless platform that works when there is no display and it is unset;
    returns the platform MuJoCo will use (None: its own default, GLFW, or nothing works here)."""
    chosen = environ.get("MUJOCO_GL", "").strip().lower()
    if chosen or "mujoco" in sys.modules or not sys.platform.startswith("linux"):
        return chosen or None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    # PyOpenGL's platform, when the user chose one, must match MuJoCo's (MuJoCo refuses a mismatch).
    wanted = environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    for name, works in (("egl", egl_works), ("osmesa", osmesa_works)):
        if (not wanted or wanted == name) and works():
            environ["MUJOCO_GL"] = name
            return name
    return None
