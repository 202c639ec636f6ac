"""The GL renderer: one headless draw call that warps and blends the m base images.

This is the only module that touches OpenGL. A :class:`Renderer` owns a headless
moderngl context and, made once at construction:

- a texture array holding the m base images (RGBA8, linear, clamp to edge);
- a static vertex buffer with, for every mesh vertex, one texture-coordinate set
  per base image (the vertex's position in that base divided by (W, H); border
  anchors map to themselves), packed two bases per ``vec4``;
- a dynamic vertex buffer with the target positions, the only buffer written
  per frame;
- an index buffer with the triangles, the program, the vertex array and an
  offscreen framebuffer of the output size.

``render(points, weights)`` writes the positions and the weight uniform, clears,
issues ONE ``vao.render()`` and reads the framebuffer back. The projection maps
image row 0 to framebuffer row 0, so the read-back array is already top-left
origin and needs no flip. Pixel (row r, column c) is sampled at its centre
(c + 0.5, r + 0.5) in output pixels, y down.

The read-back releases Python's GIL: moderngl holds it in every call, including
``glReadPixels``, which is where the calling thread waits for the rasteriser (on
llvmpipe, most of a frame). lipgl calls ``glReadPixels`` through ctypes, which
releases the GIL, so another Python thread (``lipgl.video.write_video``'s
encoder) runs while a frame is drawn. See :class:`_GilFreeReadback`; where it is
unavailable or fails its self-test the renderer uses moderngl's ``read_into``.

Limits (see :func:`gl_limits`): the number of bases m is at most

    min(2 * (MAX_VERTEX_ATTRIBS - 1),             # a_pos + one vec4 per two bases
        2 * min(MAX_VARYING_VECTORS,
                MAX_VERTEX_OUTPUT_COMPONENTS / 4,
                MAX_FRAGMENT_INPUT_COMPONENTS / 4),  # one vec4 varying per two bases
        MAX_ARRAY_TEXTURE_LAYERS,
        MAX_FRAGMENT_UNIFORM_COMPONENTS - 16)      # the weight array, some slack

which is 30 on Mesa llvmpipe and on NVIDIA (16 vertex attributes); GL 3.3
guarantees at least 16 attributes, so m = 30 wherever lipgl runs. Output sizes are
limited by MAX_RENDERBUFFER_SIZE, MAX_VIEWPORT_DIMS and MAX_FRAMEBUFFER_WIDTH/HEIGHT,
base images by MAX_TEXTURE_SIZE (16384 on llvmpipe).
"""

from __future__ import annotations

import ctypes
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import lipgl
from lipgl.errors import GLUnavailableError, InputError, LipglError, RenderError

#: Backend used when neither the ``backend`` argument nor ``LIPGL_GL_BACKEND`` is set.
DEFAULT_BACKEND = "egl"

#: What to install when no context can be made (Debian / Ubuntu package names).
GL_FIX = (
    "install a headless OpenGL driver (on Debian/Ubuntu: `apt-get install libegl1 "
    "libgl1-mesa-dri`), or choose another moderngl backend with the `backend` argument "
    "or the LIPGL_GL_BACKEND environment variable"
)

#: Tolerance on the sum of the texture weights.
WEIGHT_SUM_TOL = 1e-6

VERTEX_SHADER = "warp.vert"
FRAGMENT_SHADER = "blend.frag"


# --------------------------------------------------------------------------- shaders


def shader_dirs() -> list[Path]:
    """Folders searched for shader files, in order.

    The installed wheel ships them as ``lipgl/shaders/``; a source checkout keeps
    them in the top-level ``shaders/`` next to the ``lipgl`` package.
    """
    package = Path(lipgl.__file__).resolve().parent
    return [package / "shaders", package.parent / "shaders"]


def load_shader(name: str) -> str:
    """Return the source of shader file ``name`` (e.g. ``"warp.vert"``).

    Raises
    ------
    RenderError
        If no folder of :func:`shader_dirs` has the file.
    """
    dirs = shader_dirs()
    for folder in dirs:
        path = folder / name
        if path.is_file():
            return path.read_text(encoding="utf-8")
    tried = ", ".join(str(d / name) for d in dirs)
    raise RenderError(
        f"shader {name!r} not found (tried {tried}); the lipgl installation is incomplete: "
        "reinstall lipgl (`pip install --force-reinstall lipgl`), or run from a source "
        "checkout that has the top-level shaders/ folder"
    )


def with_defines(source: str, defines: dict[str, int]) -> str:
    """Insert ``#define NAME VALUE`` lines right after the ``#version`` line of ``source``.

    GLSL requires ``#version`` to come first, so the compile-time constants
    (the number of bases M) cannot simply be prepended.
    """
    lines = source.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.lstrip().startswith("#version"):
            block = "".join(f"#define {k} {v}\n" for k, v in defines.items())
            return "".join(lines[: i + 1]) + block + "".join(lines[i + 1 :])
    raise RenderError("shader source has no #version line; the shader file is damaged")


# --------------------------------------------------------------------------- context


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
    chosen = backend or os.environ.get("LIPGL_GL_BACKEND") or DEFAULT_BACKEND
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


def _egl():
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


@contextmanager
def current(ctx, backend: str):
    """Make ``ctx`` current for the block, then restore the previously current EGL context."""
    lib = _egl() if backend == "egl" else False
    saved = None
    if lib and lib.eglGetCurrentContext():
        saved = (
            lib.eglGetCurrentDisplay(),
            lib.eglGetCurrentSurface(_EGL_DRAW),
            lib.eglGetCurrentSurface(_EGL_READ),
            lib.eglGetCurrentContext(),
        )
    try:
        with ctx:
            yield ctx
    finally:
        if saved is not None:
            lib.eglMakeCurrent(*saved)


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
            from ctypes.util import find_library

            c_int, c_uint, c_void_p = ctypes.c_int, ctypes.c_uint, ctypes.c_void_p
            store_t = ctypes.CFUNCTYPE(None, c_uint, c_int)
            read_t = ctypes.CFUNCTYPE(None, c_int, c_int, c_int, c_int, c_uint, c_uint, c_void_p)
            name = find_library("GL")
            lib = ctypes.CDLL(name) if name else None
            if lib is not None and hasattr(lib, "glReadPixels") and hasattr(lib, "glPixelStorei"):
                store = store_t(ctypes.cast(lib.glPixelStorei, c_void_p).value)
                read = read_t(ctypes.cast(lib.glReadPixels, c_void_p).value)
                _gl_read_functions = (store, read)
            elif _egl():
                lib = _egl()
                lib.eglGetProcAddress.restype = c_void_p
                lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
                store_p = lib.eglGetProcAddress(b"glPixelStorei")
                read_p = lib.eglGetProcAddress(b"glReadPixels")
                if store_p and read_p:
                    _gl_read_functions = (store_t(store_p), read_t(read_p))
        except (OSError, AttributeError, TypeError, ValueError):
            _gl_read_functions = False
    return _gl_read_functions or None


class _GilFreeReadback:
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
    def create(cls, fbo, size: tuple[int, int]) -> _GilFreeReadback | None:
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
        "max_output_size": (
            min(renderbuffer, viewport[0], fb_w),
            min(renderbuffer, viewport[1], fb_h),
        ),
        "max_texture_size": texture,
    }


# --------------------------------------------------------------------------- input checks


def _real_array(value, what: str) -> np.ndarray:
    """``value`` as a float64 array; only real floating or integer data is accepted."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{what} could not be read as a numeric array: {exc}") from exc
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise InputError(
            f"{what} has dtype {arr.dtype}; pass real floating-point or integer numbers "
            "(bool, complex, object and string arrays are refused)"
        )
    return arr.astype(np.float64, copy=False)


def check_points(points, n: int) -> np.ndarray:
    """Validate target points: ``(n, 2)`` real, finite. Returns float64 ``(n, 2)``."""
    pts = _real_array(points, "points")
    if pts.shape != (n, 2):
        raise InputError(
            f"points have shape {pts.shape}, expected ({n}, 2): the base set's {n} feature "
            "points as (x, y) in base-image pixels (border anchors are added by the mesh)"
        )
    bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"point {i} is not finite ({pts[i].tolist()}); {bad.size} point(s) are NaN or "
            "infinite. Check the fit that produced them"
        )
    return pts


def check_weights(weights, labels: tuple[str, ...]) -> np.ndarray:
    """Validate texture weights: ``(m,)`` real, finite, >= 0, summing to 1 within 1e-6.

    Weights that do not sum to 1 are refused rather than normalised: a wrong sum
    usually means the caller passed the wrong array (base weights c_j of Eq. 2,
    which may be negative, instead of texture weights), and a silent rescale would
    hide that.
    """
    m = len(labels)
    w = _real_array(weights, "weights")
    if w.shape != (m,):
        raise InputError(f"weights have shape {w.shape}, expected ({m},): one per base {labels}")
    for j in range(m):
        if not np.isfinite(w[j]):
            raise InputError(f"weight {j} (base {labels[j]!r}) is {w[j]}; weights must be finite")
        if w[j] < 0:
            raise InputError(
                f"weight {j} (base {labels[j]!r}) is negative ({w[j]:.6g}); texture weights "
                "must be >= 0 (use ShapeModel.texture_weights, not base_weights)"
            )
    total = float(w.sum())
    if abs(total - 1.0) > WEIGHT_SUM_TOL:
        raise InputError(
            f"weights sum to {total:.9g}, expected 1 within {WEIGHT_SUM_TOL:g}; lipgl does not "
            "normalise them silently: divide by their sum yourself if that is what you mean"
        )
    return w


def check_size(size, what: str = "size") -> tuple[int, int]:
    """``size`` as (width, height) of positive ints, else InputError."""
    try:
        w, h = size
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be (width, height), got {size!r}") from exc
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise InputError(f"{what} must be two positive integers (width, height), got {size!r}")
    return int(w), int(h)


# --------------------------------------------------------------------------- renderer


class Renderer:
    """Draws frames from a base set with one GL pass each.

    Parameters
    ----------
    baseset : BaseSet
        The m base images ``(m, H, W, 3)`` uint8 and their points ``(m, n, 2)``.
    size : (W_out, H_out), optional
        Output size; default the base image size. Points stay in base-image pixels
        and are scaled by ``(W_out / W, H_out / H)``.
    backend : str, optional
        moderngl backend; default ``LIPGL_GL_BACKEND`` or ``"egl"``.
    mesh : Mesh, optional
        Triangulation to draw with (the n points first, then border anchors);
        default ``build_mesh(baseset.points, baseset.size, baseset.triangles)``.
    clear_color : (r, g, b) uint8, optional
        Colour of pixels no triangle covers. Given, every frame is cleared to it
        first (the coverage tests use this). Default None: the frame is cleared
        (to black) only for a caller's ``mesh``; a mesh from ``build_mesh`` tiles
        the frame with its border anchors fixed, so every target shape covers
        every pixel (a piecewise-affine map that fixes the frame's border is onto
        the frame, folds included, and culling is off) and a clear would be a
        wasted full-frame write (about 3 % of a 512x512 frame on llvmpipe).

    Raises
    ------
    GLUnavailableError
        No OpenGL 3.3 context could be made.
    RenderError
        The base set or the output size is beyond the context's limits.

    Examples
    --------
    >>> with Renderer(baseset) as r:                                # doctest: +SKIP
    ...     frame = r.render(baseset.points[0], np.eye(baseset.m)[0])  # (H, W, 3) uint8
    """

    def __init__(
        self,
        baseset,
        size: tuple[int, int] | None = None,
        backend: str | None = None,
        *,
        mesh=None,
        clear_color: tuple[int, int, int] | None = None,
    ) -> None:
        self._closed = True  # until everything exists; close() must work on a half-built one
        self._objects: list = []
        self.ctx = None

        images = np.asarray(baseset.images)
        base_points = np.asarray(baseset.points, dtype=np.float64)
        m, h, w = images.shape[0], images.shape[1], images.shape[2]
        self.labels: tuple[str, ...] = tuple(baseset.labels)
        self.m = m
        self.n = base_points.shape[1]
        self.base_size = (w, h)
        self.size = (w, h) if size is None else check_size(size, "size")
        # Clear only where it can matter: an explicit colour, or a mesh lipgl did not build.
        self._clear = clear_color is not None or mesh is not None
        colour = np.asarray((0, 0, 0) if clear_color is None else clear_color)
        if (
            colour.shape != (3,)
            or not np.issubdtype(colour.dtype, np.number)
            or not ((colour >= 0) & (colour <= 255)).all()
        ):
            raise InputError(f"clear_color must be (r, g, b) in 0..255, got {clear_color!r}")
        self.clear_color = tuple(float(c) / 255.0 for c in colour)

        if mesh is None:
            from lipgl.mesh import build_mesh

            mesh = build_mesh(base_points, (w, h), getattr(baseset, "triangles", None))
        self.mesh = mesh
        triangles = np.asarray(mesh.triangles)
        # Texture coordinates: each base's own vertex positions over (W, H). The
        # anchors are the same in every base, so they map to themselves.
        verts = [np.asarray(mesh.vertices(base_points[j]), dtype=np.float64) for j in range(m)]
        n_vertices = verts[0].shape[0]
        if not np.array_equal(verts[0][: self.n], base_points[0]):
            raise RenderError("mesh.vertices(points) must return the n points first, then anchors")
        if triangles.size == 0 or triangles.min() < 0 or triangles.max() >= n_vertices:
            raise RenderError(
                f"mesh triangles index vertices outside 0..{n_vertices - 1}; rebuild the mesh"
            )

        self.backend = backend or os.environ.get("LIPGL_GL_BACKEND") or DEFAULT_BACKEND
        self.ctx = create_context(self.backend)
        try:
            with current(self.ctx, self.backend):
                self.limits = gl_limits(self.ctx)
                self._check_limits()
                self._build(images, verts, triangles)
        except LipglError:
            self._release_all()
            raise
        except Exception as exc:  # a GL allocation failed (out of memory, driver bug)
            self._release_all()
            raise RenderError(
                f"could not create the GL objects for {m} bases of {w}x{h} pixels at output "
                f"size {self.size[0]}x{self.size[1]}: {type(exc).__name__}: {exc}; try a "
                "smaller output size or fewer/smaller base images"
            ) from exc
        except BaseException:
            self._release_all()
            raise
        self._closed = False

    # ------------------------------------------------------------------ setup

    def _check_limits(self) -> None:
        lim = self.limits
        if self.m > lim["max_bases"]:
            raise RenderError(
                f"the base set has {self.m} bases, this OpenGL context ({lim['GL_RENDERER']}) "
                f"renders at most {lim['max_bases']} in one pass (vertex attributes "
                f"{lim['GL_MAX_VERTEX_ATTRIBS']}, varying vectors {lim['GL_MAX_VARYING_VECTORS']}, "
                f"texture layers {lim['GL_MAX_ARRAY_TEXTURE_LAYERS']}); use fewer base images"
            )
        tex = lim["max_texture_size"]
        if max(self.base_size) > tex:
            raise RenderError(
                f"base images are {self.base_size[0]}x{self.base_size[1]}, larger than this "
                f"context's largest texture {tex}x{tex}; downscale the base set"
            )
        max_w, max_h = lim["max_output_size"]
        if self.size[0] > max_w or self.size[1] > max_h:
            raise RenderError(
                f"output size {self.size[0]}x{self.size[1]} exceeds this context's largest "
                f"framebuffer {max_w}x{max_h}; choose a smaller size"
            )

    def _build(self, images: np.ndarray, verts: list[np.ndarray], triangles: np.ndarray) -> None:
        ctx = self.ctx
        m, (w, h) = self.m, self.base_size
        pairs = (m + 1) // 2
        defines = {"M": m}
        vert = with_defines(load_shader(VERTEX_SHADER), defines)
        frag = with_defines(load_shader(FRAGMENT_SHADER), defines)
        try:
            self.program = self._own(ctx.program(vertex_shader=vert, fragment_shader=frag))
        except Exception as exc:
            raise RenderError(f"the lipgl shaders failed to compile or link: {exc}") from exc

        rgba = np.empty((m, h, w, 4), dtype=np.uint8)
        rgba[..., :3] = images
        rgba[..., 3] = 255
        self.texture = self._own(ctx.texture_array((w, h, m), 4, data=rgba.tobytes()))
        self.texture.filter = (ctx.LINEAR, ctx.LINEAR)
        self.texture.repeat_x = False  # clamp to edge
        self.texture.repeat_y = False

        n_vertices = verts[0].shape[0]
        uv = np.zeros((n_vertices, 2 * pairs, 2), dtype=np.float32)
        uv[:, :m, :] = np.stack(verts, axis=1) / np.array([w, h], dtype=np.float64)
        self._uv_buffer = self._own(ctx.buffer(uv.reshape(n_vertices, 4 * pairs).tobytes()))

        # Positions: the anchors never move, so they are written once into this
        # staging array; a frame copies its n points into the first rows.
        self._positions = verts[0].astype(np.float32)
        self._pos_buffer = self._own(ctx.buffer(self._positions.tobytes(), dynamic=True))
        index = np.ascontiguousarray(triangles, dtype=np.int32)
        self._index_buffer = self._own(ctx.buffer(index.tobytes()))

        self.vao = self._own(
            ctx.vertex_array(
                self.program,
                [
                    (self._pos_buffer, "2f", "a_pos"),
                    # a_uv is an array of `pairs` vec4 attributes: moderngl binds it
                    # from one "(4*pairs)f" group over consecutive locations.
                    (self._uv_buffer, f"{4 * pairs}f", "a_uv"),
                ],
                index_buffer=self._index_buffer,
                index_element_size=4,
            )
        )
        self.program["u_to_ndc"].value = (2.0 / w, 2.0 / h)
        self.program["u_bases"].value = 0
        self._weights_uniform = self.program["u_weights"]
        if self._weights_uniform.array_length != m:
            raise RenderError(
                f"the shader kept {self._weights_uniform.array_length} of {m} weights; "
                "the fragment shader is damaged"
            )

        self._renderbuffer = self._own(ctx.renderbuffer(self.size, components=4))
        self.fbo = self._own(ctx.framebuffer(color_attachments=[self._renderbuffer]))
        # Read-back that lets other threads run meanwhile (None: moderngl's read_into).
        self._readback = _GilFreeReadback.create(self.fbo, self.size)

    def _own(self, obj):
        self._objects.append(obj)
        return obj

    # ------------------------------------------------------------------ public

    @property
    def max_bases(self) -> int:
        """Largest number of base images this context can blend in one pass."""
        return int(self.limits["max_bases"])

    @property
    def closed(self) -> bool:
        return self._closed

    def render(self, points, weights) -> np.ndarray:
        """Draw one frame.

        Parameters
        ----------
        points : (n, 2) float or int
            The target positions of the base set's n feature points, in base-image
            pixels (x right, y down).
        weights : (m,) float
            Texture weights, >= 0, summing to 1 within 1e-6 (not normalised for you).

        Returns
        -------
        (H_out, W_out, 3) uint8
            The frame, row 0 at the top. A new array each call.

        Raises
        ------
        InputError
            Points or weights of the wrong shape or dtype, not finite, negative
            weights, or weights not summing to 1.
        RenderError
            The renderer is closed.
        """
        if self._closed:
            raise RenderError("this Renderer is closed; create a new one to render more frames")
        pts = check_points(points, self.n)
        w = check_weights(weights, self.labels)
        self._positions[: self.n] = pts
        out = np.empty((self.size[1], self.size[0], 3), dtype=np.uint8)
        # make our context current (another one may be), restore the previous one after
        with current(self.ctx, self.backend):
            self._pos_buffer.write(self._positions)
            self._weights_uniform.write(w.astype(np.float32))
            self.texture.use(location=0)
            self.fbo.use()
            if self._clear:
                self.fbo.clear(*self.clear_color, 1.0)
            self.vao.render()  # the one draw call
            if self._readback is not None:
                self._readback(out)  # the GIL is released while the frame is drawn
            else:
                self.fbo.read_into(out, components=3, alignment=1)
        return out

    def close(self) -> None:
        """Free every GL object and the context. Safe to call twice."""
        self._closed = True
        self._release_all()

    def _release_all(self) -> None:
        if self.ctx is None:
            return
        with current(self.ctx, self.backend):
            for obj in reversed(self._objects):
                obj.release()
        self._objects.clear()
        self.ctx.release()
        self.ctx = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"Renderer(m={self.m}, n={self.n}, size={self.size}, {state})"
