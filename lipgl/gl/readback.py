"""Reading a framebuffer back without holding Python's GIL (ctypes glReadPixels)."""

from __future__ import annotations

import ctypes
from ctypes.util import find_library

import numpy as np

from lipgl.gl.context import egl_library

__all__ = ["GilFreeReadback"]

_GL_RGB, _GL_UNSIGNED_BYTE, _GL_PACK_ALIGNMENT = 0x1907, 0x1401, 0x0D05
_gl_read_functions = None


def _gl_read_functions_or_none():
    """(glPixelStorei, glReadPixels) as ctypes functions, or None where unavailable.

    They are taken from the same library glcontext resolves GL functions from
    (``libGL``, else ``eglGetProcAddress``), so they dispatch to the current context
    exactly as moderngl's calls do.
    """
    global _gl_read_functions
    if _gl_read_functions is None:
        _gl_read_functions = False
        try:
            c_int, c_uint, c_void_p = ctypes.c_int, ctypes.c_uint, ctypes.c_void_p
            store_t = ctypes.CFUNCTYPE(None, c_uint, c_int)
            read_t = ctypes.CFUNCTYPE(None, c_int, c_int, c_int, c_int, c_uint, c_uint, c_void_p)
            name = find_library("GL")
            lib = ctypes.CDLL(name) if name else None
            if lib is not None and hasattr(lib, "glReadPixels") and hasattr(lib, "glPixelStorei"):
                store = store_t(ctypes.cast(lib.glPixelStorei, c_void_p).value)
                read = read_t(ctypes.cast(lib.glReadPixels, c_void_p).value)
                _gl_read_functions = (store, read)
            elif egl_library():
                lib = egl_library()
                lib.eglGetProcAddress.restype = c_void_p
                lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
                store_p = lib.eglGetProcAddress(b"glPixelStorei")
                read_p = lib.eglGetProcAddress(b"glReadPixels")
                if store_p and read_p:
                    _gl_read_functions = (store_t(store_p), read_t(read_p))
        except (OSError, AttributeError, TypeError, ValueError):
            _gl_read_functions = False
    return _gl_read_functions or None


class GilFreeReadback:
    """Reads the bound framebuffer into a uint8 ``(H, W, 3)`` array without the GIL.

    ctypes releases the GIL for the duration of a foreign call, so the wait for the
    rasteriser inside ``glReadPixels`` no longer blocks other Python threads. The
    call is the one moderngl's ``fbo.read_into(out, components=3, alignment=1)``
    makes (whole framebuffer from (0, 0), GL_RGB, GL_UNSIGNED_BYTE, pack alignment
    1; the Renderer binds no pixel-pack buffer), and :meth:`create` checks that both
    give the same bytes before it is used.
    """

    def __init__(self, store, read, size: tuple[int, int]) -> None:
        self._store, self._read, self._size = store, read, size

    @classmethod
    def create(cls, fbo, size: tuple[int, int]) -> GilFreeReadback | None:
        """A checked reader for ``fbo`` (the context current), or None to use moderngl."""
        funcs = _gl_read_functions_or_none()
        if funcs is None:
            return None
        reader = cls(*funcs, size)
        w, h = size
        try:
            fbo.use()
            # A frame with distinct rows and columns, so a wrong origin, stride or
            # channel order shows; clears of two rectangles draw it without any shader.
            fbo.clear(0.2, 0.4, 0.6, 1.0)
            fbo.clear(0.8, 0.1, 0.3, 1.0, viewport=(0, 0, max(1, w // 3), max(1, h // 2)))
            expected = np.empty((h, w, 3), dtype=np.uint8)
            fbo.read_into(expected, components=3, alignment=1)
            got = np.zeros((h, w, 3), dtype=np.uint8)
            reader(got)
        except Exception:  # any failure: keep moderngl's read-back, which is known good
            return None
        return reader if np.array_equal(got, expected) else None

    def __call__(self, out: np.ndarray) -> None:
        w, h = self._size
        self._store(_GL_PACK_ALIGNMENT, 1)
        self._read(0, 0, w, h, _GL_RGB, _GL_UNSIGNED_BYTE, out.ctypes.data)
