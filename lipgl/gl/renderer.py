"""The GL renderer: one headless draw call that warps and blends the m base images.

With :mod:`lipgl.gl.context` and :mod:`lipgl.gl.readback`, the only code that touches
OpenGL. A :class:`Renderer` owns a headless moderngl context and, made once:

- a texture array holding the m base images (RGBA8, linear, clamp to edge);
- a static vertex buffer with, for every mesh vertex, one texture-coordinate set
  per base image (the vertex's position in that base divided by (W, H); border
  anchors map to themselves), packed two bases per ``vec4``;
- a dynamic vertex buffer with the target positions, the only one written per frame;
- the triangles, the program, the vertex array and an offscreen framebuffer.

``render(points, weights)`` writes the positions and the weight uniform, clears,
issues ONE ``vao.render()`` and reads the framebuffer back. The projection maps
image row 0 to framebuffer row 0, so the read-back array is already top-left
origin and needs no flip. Pixel (row r, column c) is sampled at its centre
(c + 0.5, r + 0.5) in output pixels, y down.

The read-back releases Python's GIL (``glReadPixels`` through ctypes, waiting for the
rasteriser), so other threads run while a frame is drawn (:class:`GilFreeReadback`).

Limits (see :func:`gl_limits`): the number of bases m is at most

    min(2 * (MAX_VERTEX_ATTRIBS - 1),             # a_pos + one vec4 per two bases
        2 * min(MAX_VARYING_VECTORS,
                MAX_VERTEX_OUTPUT_COMPONENTS / 4,
                MAX_FRAGMENT_INPUT_COMPONENTS / 4),  # one vec4 varying per two bases
        MAX_ARRAY_TEXTURE_LAYERS,
        MAX_FRAGMENT_UNIFORM_COMPONENTS - 16)      # the weight array, some slack

which is 30 on Mesa llvmpipe and on NVIDIA (16 vertex attributes); GL 3.3
guarantees at least 16 attributes, so m = 30 wherever lipgl runs. The region
feather's alpha and the mouth factor add no attribute (``a_pos.z``, ``a_pos.w``)
but one varying vector: a context with fewer than 16 varying vectors blends at
most ``2 * (MAX_VARYING_VECTORS - 1)`` (checked; llvmpipe and NVIDIA have 32).

Regions (:meth:`Renderer.region`, :meth:`Renderer.render_region`): the same pass
over some of the triangles, with a per-vertex alpha, and only their bounding box
cleared and read back (RGBA): inside the box, every covered pixel equals the
whole-frame render's exactly. Output sizes are limited by
MAX_TEXTURE_SIZE (the framebuffer's colour is a texture), MAX_VIEWPORT_DIMS and
MAX_FRAMEBUFFER_WIDTH/HEIGHT, base images by MAX_TEXTURE_SIZE (16384 on llvmpipe).
"""

from __future__ import annotations

import contextlib
import threading
import weakref
from collections.abc import Iterator

import numpy as np

from lipgl._checks import check_colour, check_indices, check_points, check_size, check_weights
from lipgl._signals import signals_deferred
from lipgl.errors import InputError, LipglError, RenderError, errors_at
from lipgl.gl.context import choose_backend, create_context, current, gl_limits
from lipgl.gl.readback import GilFreeReadback
from lipgl.gl.shaders import FRAGMENT_SHADER, VERTEX_SHADER, load_shader, with_defines
from lipgl.model.mesh import build_mesh

__all__ = ["RenderRegion", "Renderer"]

_GL_RGBA, _GL_UNSIGNED_BYTE, _GL_PACK_ALIGNMENT = 0x1908, 0x1401, 0x0D05
_CLOSED = "this Renderer is closed; create a new one to render more frames"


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
    mouth : sequence of int, optional
        Feature points whose vertices take ``render``'s ``mouth_weights`` (a mouth
        factor of 1, 0 on every other vertex, interpolated across each triangle);
        see :mod:`lipgl.model.blend`. Default: none (one weight vector everywhere).

    Raises
    ------
    GLUnavailableError
        No OpenGL 3.3 context could be made.
    MeshError
        The base set's triangles (or its automatic mesh) are invalid; for a
        base set read from a file (``baseset.source``) the message starts with
        that file's path.
    RenderError
        The base set or the output size is beyond the context's limits (the
        message names ``baseset.source`` when there is one).

    Examples
    --------
    >>> from lipgl.testing import tiny_baseset
    >>> baseset = tiny_baseset()  # 6 bases of 64 x 64
    >>> with Renderer(baseset) as r:
    ...     frame = r.render(baseset.points[0], np.eye(baseset.m)[0])  # base 0, one-hot
    >>> frame.shape, frame.dtype, bool(np.abs(frame - baseset.images[0].astype(int)).max() <= 1)
    ((64, 64, 3), dtype('uint8'), True)
    """

    def __init__(
        self,
        baseset,
        size: tuple[int, int] | None = None,
        backend: str | None = None,
        *,
        mesh=None,
        clear_color: tuple[int, int, int] | None = None,
        mouth=None,
    ) -> None:
        # A frame being drawn and a close() from another thread take turns: freeing the
        # GL objects under a draw made moderngl fail with "InvalidObject".
        self._use = threading.RLock()
        self._closed = True  # until everything exists; close() must work on a half-built one
        self._gl = _GLState()
        # A Renderer dropped without close() frees its context when collected; the
        # finalizer holds the GL state, not the Renderer, so it does not keep it alive.
        self._finalizer = weakref.finalize(self, self._gl.release)
        # GL contexts are per thread: the Renderer belongs to the thread that made it.
        self._thread = threading.get_ident()
        self._thread_name = threading.current_thread().name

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
        self.clear_color = check_colour(
            (0, 0, 0) if clear_color is None else clear_color, "clear_color"
        )
        self.mouth = check_indices(mouth, self.n, "mouth points")

        # The mesh is built long after the base set was read: name its file in errors.
        self.source: str | None = getattr(baseset, "source", None)
        with errors_at(self.source):
            if mesh is None:
                mesh = build_mesh(base_points, (w, h), getattr(baseset, "triangles", None))
            self.mesh = mesh
            triangles = np.asarray(mesh.triangles)
            # Texture coordinates: each base's own vertex positions over (W, H). The
            # anchors are the same in every base, so they map to themselves.
            verts = [np.asarray(mesh.vertices(base_points[j]), dtype=np.float64) for j in range(m)]
            n_vertices = verts[0].shape[0]
            if not np.array_equal(verts[0][: self.n], base_points[0]):
                raise RenderError(
                    "mesh.vertices(points) must return the n points first, then anchors"
                )
            if triangles.size == 0 or triangles.min() < 0 or triangles.max() >= n_vertices:
                raise RenderError(
                    f"mesh triangles index vertices outside 0..{n_vertices - 1}; rebuild the mesh"
                )

        self.backend = choose_backend(backend)
        self._gl.backend = self.backend
        try:
            with signals_deferred():  # a Ctrl-C between the two must not strand a context
                self.ctx = self._gl.ctx = create_context(self.backend)
            with current(self.ctx, self.backend):
                self.limits = gl_limits(self.ctx)
                with errors_at(self.source):
                    self._check_limits()
                with signals_deferred():  # a signal in Mesa's shader compile: SIGSEGV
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
        # One vec4 varying per two bases, plus the region feather's alpha (a float, but
        # a varying vector of its own): binding only where fewer than 32 vectors exist.
        varyings = lim["GL_MAX_VARYING_VECTORS"]  # gl_limits always gives it
        if (self.m + 1) // 2 + 1 > varyings:
            raise RenderError(
                f"the base set has {self.m} bases; this OpenGL context ({lim['GL_RENDERER']}) "
                f"has {varyings} varying vectors, so it blends at most {2 * (varyings - 1)} "
                "in one pass; use fewer base images"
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
        # staging array; a frame copies its n points into the first rows. Column 2
        # is the vertex alpha (a region's feather; whole frames read no alpha),
        # column 3 the mouth factor (which of the two weight vectors a vertex takes).
        self._positions = np.ones((n_vertices, 4), dtype=np.float32)
        self._positions[:, :2] = verts[0]
        self._pos_buffer = self._own(ctx.buffer(self._positions.tobytes(), dynamic=True))
        self.vao = self._vertex_array(triangles)
        self.program["u_to_ndc"].value = (2.0 / w, 2.0 / h)
        self.program["u_bases"].value = 0
        self._weights_uniform = self.program["u_weights"]
        self._mouth_uniform = self.program["u_mouth_weights"]
        self.set_mouth(self.mouth)
        if self._weights_uniform.array_length != m:
            raise RenderError(
                f"the shader kept {self._weights_uniform.array_length} of {m} weights; "
                "the fragment shader is damaged"
            )

        # A texture, not a renderbuffer: render_region writes a box of it (``under``).
        self._colour = self._own(ctx.texture(self.size, 4))
        self.fbo = self._own(ctx.framebuffer(color_attachments=[self._colour]))
        # Read-back that lets other threads run meanwhile (None: moderngl's read_into).
        self._readback = GilFreeReadback.create(self.fbo, self.size)

    def _vertex_array(self, triangles: np.ndarray):
        """A vertex array drawing ``triangles`` over the shared position and uv buffers."""
        tri = np.ascontiguousarray(triangles, dtype=np.int32)
        index = self._own(self.ctx.buffer(tri.tobytes()))
        # a_uv is an array of `pairs` vec4 attributes: moderngl binds it from one
        # "(4*pairs)f" group over consecutive locations.
        uv = (self._uv_buffer, f"{4 * ((self.m + 1) // 2)}f", "a_uv")
        attributes = [(self._pos_buffer, "4f", "a_pos"), uv]
        vao = self.ctx.vertex_array(self.program, attributes, index, index_element_size=4)
        return self._own(vao)

    def _own(self, obj):
        self._gl.objects.append(obj)
        return obj

    # ------------------------------------------------------------------ public

    @property
    def max_bases(self) -> int:
        """Largest number of base images this context can blend in one pass."""
        return int(self.limits["max_bases"])

    @property
    def closed(self) -> bool:
        return self._closed

    def region(self, triangles, alpha=None) -> RenderRegion:
        """A region to draw with :meth:`render_region`: some of the mesh's triangles.

        Parameters
        ----------
        triangles : (t, 3) int
            Rows of ``mesh.triangles`` (or any triangles over the mesh's vertices).
        alpha : (n_vertices,) float in [0, 1], optional
            Blend alpha per mesh vertex, interpolated linearly across each triangle
            (a feather); default 1 everywhere.

        Returns
        -------
        RenderRegion
            Belongs to this Renderer (and its thread); freed with it.
        """
        if self._closed:
            raise RenderError(_CLOSED)
        self._check_thread()
        n_vertices = self._positions.shape[0]
        tri = np.asarray(triangles)
        if tri.ndim != 2 or tri.shape[1] != 3 or tri.shape[0] == 0:
            raise InputError(f"triangles must be a non-empty (t, 3) array, got {tri.shape}")
        if not np.issubdtype(tri.dtype, np.integer) or tri.min() < 0 or tri.max() >= n_vertices:
            raise InputError(f"triangles must index vertices 0..{n_vertices - 1}")
        a = np.ones(n_vertices) if alpha is None else np.asarray(alpha, dtype=np.float64)
        if a.shape != (n_vertices,) or not (np.isfinite(a) & (a >= 0) & (a <= 1)).all():
            raise InputError(f"alpha must be ({n_vertices},) finite values in [0, 1]")
        tri = np.ascontiguousarray(tri, dtype=np.int32)
        with current(self.ctx, self.backend):
            vao = self._vertex_array(tri)
        used = np.unique(tri)
        return RenderRegion(tri, a.astype(np.float32), used, vao, self)

    def set_mouth(self, mouth) -> None:
        """Make the vertices of these points (None: none) the ones taking the mouth weights."""
        self._check_thread()
        self.mouth = check_indices(mouth, self.n, "mouth points")
        self._positions[:, 3] = 0.0
        self._positions[list(self.mouth), 3] = 1.0
        with current(self.ctx, self.backend):
            self.program["u_mouth_on"].value = bool(self.mouth)

    def render_region(
        self, points, weights, region: RenderRegion, mouth_weights=None, under=None
    ) -> tuple[np.ndarray, tuple]:
        """Draw only ``region``'s triangles and read back only their bounding box.

        The same pass as :meth:`render` (same transform, same shaders) over the
        region's triangles only, which lie inside their box: there every pixel a
        region triangle covers equals the whole-frame render's pixel exactly, and
        the cost follows the region.

        Parameters
        ----------
        points, weights, mouth_weights :
            As for :meth:`render`.
        region : RenderRegion
            From :meth:`region` of this Renderer.
        under : (H, W, 4) uint8, optional
            A frame to draw over: the box is filled from it before the draw, so
            uncovered pixels come back as ``under``'s (default transparent black).

        Returns
        -------
        rgba : (h, w, 4) uint8
            The box; alpha is the region's interpolated vertex alpha where a
            triangle covers the pixel; where none does, ``under``'s pixel, or 0
            (colour and alpha) without it.
        box : (x0, y0, x1, y1) int
            The box in output pixels (columns x0..x1-1, rows y0..y1-1), clipped to
            the frame; empty (x1 == x0 or y1 == y0) when the region is off-frame.
        """
        if not isinstance(region, RenderRegion) or region.renderer is not self:
            raise InputError("region must come from this Renderer's region()")
        if under is not None:
            under = np.asarray(under)
            want = (self.size[1], self.size[0], 4)
            if under.shape != want or under.dtype != np.uint8:
                raise InputError(
                    f"under must be a {want} uint8 frame, got {under.shape} {under.dtype}"
                )
        self._set_points(points)
        w, w_mouth = self._check_weights(weights, mouth_weights)
        # the region's feather: only its RGBA read-back sees it (whole frames read RGB
        # and nothing blends), so render() need not set the alpha back to 1
        self._positions[:, 2] = region.alpha
        sx = self.size[0] / self.base_size[0]
        sy = self.size[1] / self.base_size[1]
        used = self._positions[region.vertices, :2].astype(np.float64)
        x0 = int(np.clip(np.floor(used[:, 0].min() * sx), 0, self.size[0]))
        x1 = int(np.clip(np.ceil(used[:, 0].max() * sx), 0, self.size[0]))
        y0 = int(np.clip(np.floor(used[:, 1].min() * sy), 0, self.size[1]))
        y1 = int(np.clip(np.ceil(used[:, 1].max() * sy), 0, self.size[1]))
        box = (x0, y0, max(x0, x1), max(y0, y1))
        out = np.zeros((box[3] - y0, box[2] - x0, 4), dtype=np.uint8)
        if out.size == 0:
            return out, box
        viewport = (x0, y0, box[2] - x0, box[3] - y0)
        with self._pass(w, w_mouth):
            # Row 0 of the framebuffer is image row 0, so the box needs no flip.
            if under is None:
                self.fbo.clear(0.0, 0.0, 0.0, 0.0, viewport=viewport)
            else:
                self._colour.write(
                    np.ascontiguousarray(under[y0 : box[3], x0 : box[2]]), viewport=viewport
                )
            region.vao.render()  # the one draw call: its triangles cover only the box
            if self._readback is not None:
                # The checked ctypes glReadPixels of whole frames, for the box in RGBA:
                # the GIL is released while the region is drawn.
                self._readback._store(_GL_PACK_ALIGNMENT, 1)
                self._readback._read(*viewport, _GL_RGBA, _GL_UNSIGNED_BYTE, out.ctypes.data)
            else:
                self.fbo.read_into(out, viewport=viewport, components=4, alignment=1)
        return out, box

    def _set_points(self, points) -> None:
        """Check the points and copy them into the staging array (``render``'s checks)."""
        if self._closed:
            raise RenderError(_CLOSED)
        self._check_thread()
        pts = check_points(points, self.n)
        # Finite float64 points beyond float32's range (huge coefficients from a fit)
        # would become inf vertices and draw garbage: refuse them like NaN.
        with np.errstate(over="ignore"):
            self._positions[: self.n, :2] = pts
        if not np.isfinite(self._positions[: self.n]).all():
            bad = np.flatnonzero(~np.isfinite(self._positions[: self.n]).all(axis=1))
            x, y = pts[bad[0]]
            raise InputError(
                f"point {bad[0]} is not finite as a 32-bit float, the GL vertex format "
                f"(({x:.3g}, {y:.3g}); |x| and |y| must stay below 3.4e38; {bad.size} such "
                "point(s)). Check the fit that produced them"
            )

    def _check_weights(self, weights, mouth_weights) -> tuple[np.ndarray, np.ndarray]:
        """Both weight vectors as float32 (the mouth's = the face's when not given)."""
        w = check_weights(weights, self.labels).astype(np.float32)
        if mouth_weights is None:
            return w, w
        return w, check_weights(mouth_weights, self.labels).astype(np.float32)

    def render(self, points, weights, mouth_weights=None) -> np.ndarray:
        """Draw one frame.

        Parameters
        ----------
        points : (n, 2) float or int
            The target positions of the base set's n feature points, in base-image
            pixels (x right, y down).
        weights : (m,) float
            Texture weights, >= 0, summing to 1 within 1e-6 (not normalised for you).
        mouth_weights : (m,) float, optional
            The same, for the vertices of the ``mouth`` points (mixed with ``weights``
            by the interpolated mouth factor); default ``weights`` (one vector).

        Returns
        -------
        (H_out, W_out, 3) uint8
            The frame, row 0 at the top. A new array each call.

        Raises
        ------
        InputError
            Points or weights of the wrong shape or dtype, not finite (points also
            as 32-bit floats), negative weights, or weights not summing to 1.
        RenderError
            The renderer is closed, or a GL call failed (the driver's message
            kept).
        """
        self._set_points(points)
        w, w_mouth = self._check_weights(weights, mouth_weights)
        out = np.empty((self.size[1], self.size[0], 3), dtype=np.uint8)
        with self._pass(w, w_mouth):
            if self._clear:
                self.fbo.clear(*self.clear_color)  # alpha unread: whole frames read RGB
            self.vao.render()  # the one draw call
            if self._readback is not None:
                self._readback(out)  # the GIL is released while the frame is drawn
            else:
                self.fbo.read_into(out, components=3, alignment=1)
        return out

    @contextlib.contextmanager
    def _pass(self, w: np.ndarray, w_mouth: np.ndarray) -> Iterator[None]:
        """Our context current (restored after), the frame's buffers written, fbo bound."""
        with self._use:
            if self._closed:  # by another thread, after this frame's checks
                raise RenderError(_CLOSED)
            with self._drawing(w, w_mouth):
                yield

    @contextlib.contextmanager
    def _drawing(self, w: np.ndarray, w_mouth: np.ndarray) -> Iterator[None]:
        try:
            with current(self.ctx, self.backend):
                self._pos_buffer.write(self._positions)
                self._weights_uniform.write(w)
                self._mouth_uniform.write(w_mouth)
                self.texture.use(location=0)
                self.fbo.use()
                yield
        except LipglError:
            raise
        except Exception as exc:  # moderngl.Error and the like: a lipgl error, so the
            # Synthesizer's loop can say which frame it was and the CLI reports it plainly
            raise RenderError(f"the GL draw failed: {type(exc).__name__}: {exc}") from exc

    def close(self) -> None:
        """Free every GL object and the context. Safe to call twice, from any thread.

        From another thread while a frame is being drawn, it waits for that frame
        (the renderer's own thread then gets a "closed" RenderError for the next).
        """
        self._closed = True
        with self._use:
            self._release_all()

    def _release_all(self) -> None:
        self._finalizer()  # runs the release once; later calls do nothing
        self.ctx = None

    def _check_thread(self) -> None:
        if threading.get_ident() != self._thread:
            raise RenderError(
                f"this Renderer was made in thread {self._thread_name!r} and is used from "
                f"thread {threading.current_thread().name!r}: an OpenGL context belongs to "
                "one thread, so make a Renderer (or Synthesizer) in each thread that renders"
            )

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"Renderer(m={self.m}, n={self.n}, size={self.size}, {state})"


class RenderRegion:
    """Some of a Renderer's triangles with a per-vertex alpha (see :meth:`Renderer.region`).

    Attributes
    ----------
    triangles : (t, 3) int32
    alpha : (n_vertices,) float32
    vertices : (u,) int
        The vertices the triangles use (they decide the bounding box).
    """

    def __init__(self, triangles, alpha, vertices, vao, renderer) -> None:
        self.triangles = triangles
        self.alpha = alpha
        self.vertices = vertices
        self.vao = vao
        self.renderer = renderer

    def __repr__(self) -> str:
        return f"RenderRegion({len(self.triangles)} triangles)"


class _GLState:
    """What a Renderer must free: its context and the GL objects made in it."""

    def __init__(self) -> None:
        self.ctx = None
        self.backend = ""
        self.objects: list = []

    def release(self) -> None:
        if self.ctx is None:
            return
        with current(self.ctx, self.backend):
            self.ctx.finish()  # nothing still drawing (llvmpipe's threads) uses what goes
            for obj in reversed(self.objects):
                obj.release()
        self.objects.clear()
        self.ctx.release()
        self.ctx = None
