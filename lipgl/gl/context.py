"""The platform: a headless OpenGL context (backend choice), EGL save/restore, limits."""

from __future__ import annotations

import ctypes
import os
from contextlib import contextmanager
from typing import Any

from lipgl.errors import GLUnavailableError

__all__ = [
    "DEFAULT_BACKEND",
    "GL_FIX",
    "choose_backend",
    "create_context",
    "current",
    "egl_library",
    "gl_limits",
]

#: Backend used when neither the ``backend`` argument nor ``LIPGL_GL_BACKEND`` is set.
DEFAULT_BACKEND = "egl"

#: What to install when no context can be made (Debian / Ubuntu package names).
GL_FIX = (
    "install a headless OpenGL driver (on Debian/Ubuntu: `apt-get install libegl1 "
    "libgl1-mesa-dri`), or choose another moderngl backend with the `backend` argument "
    "or the LIPGL_GL_BACKEND environment variable"
)


def choose_backend(backend: str | None = None) -> str:
    """The moderngl backend to use: ``backend``, else ``LIPGL_GL_BACKEND``, else ``"egl"``."""
    return backend or os.environ.get("LIPGL_GL_BACKEND") or DEFAULT_BACKEND


def create_context(backend: str | None = None):
    """Create a headless moderngl context with OpenGL >= 3.3.

    Parameters
    ----------
    backend : str, optional
        moderngl standalone backend (``"egl"``, ``"x11"``, ...). Default: the
        ``LIPGL_GL_BACKEND`` environment variable, else ``"egl"``.

    Raises
    ------
    GLUnavailableError
        If no context can be made; the message has the underlying cause and the fix.
    """
    chosen = choose_backend(backend)
    # Creating a context makes it current: put back the caller's (as current() does).
    saved = _current_egl(egl_library() if chosen == "egl" else False)
    try:
        return _new_context(chosen)
    finally:
        if saved is not None:
            egl_library().eglMakeCurrent(*saved)


def _new_context(chosen: str):
    try:
        import moderngl

        ctx = moderngl.create_standalone_context(backend=chosen, require=330)
    except Exception as exc:  # moderngl raises plain Exception/ValueError/ImportError
        raise GLUnavailableError(
            f"could not create a headless OpenGL 3.3 context with backend {chosen!r}: "
            f"{type(exc).__name__}: {exc}. Fix: {GL_FIX}"
        ) from exc
    if ctx.version_code < 330:
        version = ctx.info.get("GL_VERSION", ctx.version_code)
        ctx.release()
        raise GLUnavailableError(
            f"the OpenGL context from backend {chosen!r} has version {version}, lipgl needs "
            f"3.3. Fix: {GL_FIX}"
        )
    return ctx


# glcontext's EGL backend leaves NO context current when `with ctx:` exits, instead
# of the one that was current before. A caller with its own GL context (another
# library, or a GUI) would then find its context gone after our render, so around
# each call we save the current EGL context and put it back.
_EGL_DRAW, _EGL_READ = 0x3059, 0x305A
_egl_lib = None


def egl_library():
    global _egl_lib
    if _egl_lib is None:
        try:
            lib = ctypes.CDLL("libEGL.so.1")
            for name in ("eglGetCurrentContext", "eglGetCurrentDisplay", "eglGetCurrentSurface"):
                getattr(lib, name).restype = ctypes.c_void_p
            lib.eglGetCurrentSurface.argtypes = [ctypes.c_int]
            lib.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
            lib.eglMakeCurrent.restype = ctypes.c_uint
            _egl_lib = lib
        except (OSError, AttributeError):
            _egl_lib = False
    return _egl_lib


def _current_egl(lib) -> tuple | None:
    """(display, draw, read, context) of the current EGL context, or None (no EGL, none)."""
    if not lib or not lib.eglGetCurrentContext():
        return None
    return (
        lib.eglGetCurrentDisplay(),
        lib.eglGetCurrentSurface(_EGL_DRAW),
        lib.eglGetCurrentSurface(_EGL_READ),
        lib.eglGetCurrentContext(),
    )


@contextmanager
def current(ctx, backend: str):
    """Make ``ctx`` current for the block, then restore the previously current EGL context."""
    lib = egl_library() if backend == "egl" else False
    saved = _current_egl(lib)
    try:
        with ctx:
            yield ctx
    finally:
        if saved is not None:
            lib.eglMakeCurrent(*saved)


def gl_limits(ctx) -> dict[str, Any]:
    """The context's limits that bound the renderer, and what they allow.

    Returns
    -------
    dict
        The raw GL values, plus ``max_bases`` (largest m), ``max_output_size``
        ``(W, H)`` (largest framebuffer) and ``max_texture_size`` (largest base image side).
    """
    info = ctx.info
    attribs = int(info["GL_MAX_VERTEX_ATTRIBS"])
    vertex_out = int(info["GL_MAX_VERTEX_OUTPUT_COMPONENTS"])
    fragment_in = int(info["GL_MAX_FRAGMENT_INPUT_COMPONENTS"])
    varyings = min(int(info.get("GL_MAX_VARYING_VECTORS", vertex_out // 4)), vertex_out // 4)
    varyings = min(varyings, fragment_in // 4)
    layers = int(info["GL_MAX_ARRAY_TEXTURE_LAYERS"])
    uniforms = int(info["GL_MAX_FRAGMENT_UNIFORM_COMPONENTS"])
    texture = int(info["GL_MAX_TEXTURE_SIZE"])
    renderbuffer = int(info["GL_MAX_RENDERBUFFER_SIZE"])
    viewport = tuple(int(v) for v in info["GL_MAX_VIEWPORT_DIMS"])
    fb_w = int(info.get("GL_MAX_FRAMEBUFFER_WIDTH", renderbuffer))
    fb_h = int(info.get("GL_MAX_FRAMEBUFFER_HEIGHT", renderbuffer))
    return {
        "GL_RENDERER": info.get("GL_RENDERER", "?"),
        "GL_VERSION": info.get("GL_VERSION", "?"),
        "GL_MAX_VERTEX_ATTRIBS": attribs,
        "GL_MAX_VARYING_VECTORS": varyings,
        "GL_MAX_ARRAY_TEXTURE_LAYERS": layers,
        "GL_MAX_FRAGMENT_UNIFORM_COMPONENTS": uniforms,
        "GL_MAX_TEXTURE_SIZE": texture,
        "GL_MAX_RENDERBUFFER_SIZE": renderbuffer,
        "GL_MAX_VIEWPORT_DIMS": viewport,
        "max_bases": min(2 * (attribs - 1), 2 * varyings, layers, uniforms - 16),
        # The output framebuffer's colour attachment is a texture (Renderer._build).
        "max_output_size": (min(texture, viewport[0], fb_w), min(texture, viewport[1], fb_h)),
        "max_texture_size": texture,
    }
