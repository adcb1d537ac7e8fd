"""A layered framebuffer for the camera: colour and depth 2D array textures, one layer each.

moderngl has no depth texture arrays, so :class:`Layers` makes them with raw OpenGL calls,
through the function addresses of moderngl's own loader (glcontext's ``load``), else EGL's
``eglGetProcAddress``. :class:`cildrive.sim.camera.Renderer` draws camera k into layer k
and reads every layer back with one ``glGetTexImage``.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

import moderngl
import numpy as np

from cildrive.core.errors import RendererError

__all__ = ["Layers"]


_GL_FUNCTIONS = {  # name: argument types (all return void but glCheckFramebufferStatus)
    "glGenTextures": (ctypes.c_int, ctypes.c_void_p),
    "glDeleteTextures": (ctypes.c_int, ctypes.c_void_p),
    "glBindTexture": (ctypes.c_uint, ctypes.c_uint),
    "glTexStorage3D": (ctypes.c_uint, ctypes.c_int, ctypes.c_uint, ctypes.c_int,
                       ctypes.c_int, ctypes.c_int),
    "glGenFramebuffers": (ctypes.c_int, ctypes.c_void_p),
    "glDeleteFramebuffers": (ctypes.c_int, ctypes.c_void_p),
    "glBindFramebuffer": (ctypes.c_uint, ctypes.c_uint),
    "glFramebufferTexture": (ctypes.c_uint, ctypes.c_uint, ctypes.c_uint, ctypes.c_int),
    "glCheckFramebufferStatus": (ctypes.c_uint,),
    "glPixelStorei": (ctypes.c_uint, ctypes.c_int),
    "glGetTexImage": (ctypes.c_uint, ctypes.c_int, ctypes.c_uint, ctypes.c_uint,
                      ctypes.c_void_p),
}


def _gl_loader(ctx: moderngl.Context) -> Callable[[str], int | None]:
    """name -> OpenGL function address: glcontext's own loader (any platform), else EGL's."""
    glcontext: Any = getattr(ctx.mglo, "_context", None)  # glcontext's untyped backend
    if hasattr(glcontext, "load"):
        load: Callable[[str], int | None] = glcontext.load
        return load
    proc = ctypes.CDLL("libEGL.so.1").eglGetProcAddress
    proc.restype, proc.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
    return lambda name: proc(name.encode())


class Layers:
    """A framebuffer of ``count`` colour and depth layers (2D array textures), made with
    raw OpenGL calls: moderngl has no depth texture arrays. Layer k is camera k's image."""

    def __init__(self, ctx: moderngl.Context, width: int, height: int, count: int) -> None:
        load = _gl_loader(ctx)
        self._fn: dict[str, Any] = {}  # name -> ctypes function (signatures differ)
        for name, args in _GL_FUNCTIONS.items():
            address = load(name)
            if not address:
                raise RendererError(f"the OpenGL driver lacks {name}")
            result = ctypes.c_uint if name == "glCheckFramebufferStatus" else None
            self._fn[name] = ctypes.CFUNCTYPE(result, *args)(address)
        gl = self._fn
        self.textures = (ctypes.c_uint * 2)()
        gl["glGenTextures"](2, self.textures)
        for tex, fmt in zip(self.textures, (0x8058, 0x81A6), strict=True):  # RGBA8, DEPTH24
            gl["glBindTexture"](0x8C1A, tex)  # GL_TEXTURE_2D_ARRAY
            gl["glTexStorage3D"](0x8C1A, 1, fmt, width, height, count)
        gl["glBindTexture"](0x8C1A, 0)
        self.name = ctypes.c_uint()
        gl["glGenFramebuffers"](1, ctypes.byref(self.name))
        gl["glBindFramebuffer"](0x8D40, self.name.value)  # GL_FRAMEBUFFER
        gl["glFramebufferTexture"](0x8D40, 0x8CE0, self.textures[0], 0)  # COLOR_ATTACHMENT0
        gl["glFramebufferTexture"](0x8D40, 0x8D00, self.textures[1], 0)  # DEPTH_ATTACHMENT
        status = gl["glCheckFramebufferStatus"](0x8D40)
        self.fbo = ctx.detect_framebuffer(self.name.value)
        _ = ctx.error  # detect_framebuffer's queries of texture attachments leave an error
        if status != 0x8CD5:  # GL_FRAMEBUFFER_COMPLETE
            self.release()
            raise RendererError(f"layered framebuffer incomplete (status {status:#x})")
        self.fbo.viewport = (0, 0, width, height)

    def read_into(self, out: np.ndarray) -> None:
        """Every layer as RGB bytes into the C-contiguous ``out`` (count, H, W, 3)."""
        gl = self._fn
        gl["glPixelStorei"](0x0D05, 1)  # GL_PACK_ALIGNMENT
        gl["glBindTexture"](0x8C1A, self.textures[0])
        gl["glGetTexImage"](0x8C1A, 0, 0x1907, 0x1401, out.ctypes.data)  # RGB, UNSIGNED_BYTE
        gl["glBindTexture"](0x8C1A, 0)

    def release(self) -> None:
        self._fn["glDeleteFramebuffers"](1, ctypes.byref(self.name))
        self._fn["glDeleteTextures"](2, self.textures)
