"""Tests of lipgl.gl.renderer.Renderer on Mesa llvmpipe through EGL (no GPU needed).

Scenes are synthetic: jittered grid meshes with finely textured images (smooth
waves plus a 1-pixel checker, values kept in [16, 239] so the magenta clear
colour can never be produced by a blend), the hand-made mouth scenes of
make_golden.py, and the face-like base sets of lipgl.testing.
"""

from __future__ import annotations

import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from make_golden import (
    GOLDEN_DIR,
    SimpleBaseSet,
    SimpleMesh,
    golden_baseset,
    golden_scenes,
    radial_mesh,
    render_scene,
)
from PIL import Image
from reference_raster import psnr, reference_render

from lipgl.errors import GLUnavailableError, InputError, LipglError, RenderError
from lipgl.gl import context as context_mod
from lipgl.gl import renderer as render_mod
from lipgl.gl import shaders as shaders_mod
from lipgl.gl.context import current
from lipgl.gl.renderer import Renderer

MAGENTA = (255, 0, 255)


# --------------------------------------------------------------------------- scenes


def textured_images(m: int, size: tuple[int, int], seed: int = 0) -> np.ndarray:
    """Smooth random waves plus a 1-pixel checker, (m, H, W, 3) uint8 in [16, 239]."""
    w, h = size
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    checker = ((rows + cols) % 2) * 2.0 - 1.0
    out = np.empty((m, h, w, 3), dtype=np.uint8)
    for j in range(m):
        img = np.full((h, w, 3), 128.0)
        for _ in range(3):
            f = rng.uniform(0.5, 4.0, size=2) * 2 * np.pi / np.array([w, h])
            phase = rng.uniform(0, 2 * np.pi, size=3)
            img += 30.0 * np.sin((f[0] * cols + f[1] * rows)[..., None] + phase)
        img += rng.uniform(8, 20, size=3) * checker[..., None]
        out[j] = np.clip(np.rint(img), 16, 239)
    return out


def grid(w: int, h: int, nx: int, ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A regular nx x ny cell grid over [0, w] x [0, h].

    Returns (interior points (n, 2), border anchors (a, 2), triangles (t, 3) over
    the points first, then the anchors).
    """
    xs, ys = np.linspace(0, w, nx + 1), np.linspace(0, h, ny + 1)
    idx = -np.ones((ny + 1, nx + 1), dtype=np.int64)
    interior, border = [], []
    for i in range(ny + 1):
        for k in range(nx + 1):
            (border if i in (0, ny) or k in (0, nx) else interior).append((i, k))
    for number, (i, k) in enumerate(interior + border):
        idx[i, k] = number
    pts = np.array([[xs[k], ys[i]] for i, k in interior], dtype=np.float64)
    anchors = np.array([[xs[k], ys[i]] for i, k in border], dtype=np.float64)
    tris = []
    for i in range(ny):
        for k in range(nx):
            a, b, c, d = idx[i, k], idx[i, k + 1], idx[i + 1, k + 1], idx[i + 1, k]
            tris += [(a, b, c), (a, c, d)] if (i + k) % 2 else [(a, b, d), (b, c, d)]
    return pts, anchors, np.array(tris, dtype=np.int32)


def signed_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    return 0.5 * (
        (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    )


def jitter(points, anchors, triangles, amount, rng):
    """Random interior displacement that keeps every triangle's orientation."""
    ref = np.sign(signed_areas(np.concatenate([points, anchors]), triangles))
    for _ in range(100):
        moved = points + rng.uniform(-amount, amount, size=points.shape)
        area = signed_areas(np.concatenate([moved, anchors]), triangles)
        if (np.sign(area) == ref).all() and (np.abs(area) > 1.0).all():
            return moved
    raise AssertionError("could not find a valid jitter")


def grid_scene(m=4, size=(48, 40), cells=(6, 5), amount=2.5, seed=0):
    """(baseset, mesh, rng) with m jittered bases on a grid."""
    rng = np.random.default_rng(seed)
    pts, anchors, tris = grid(size[0], size[1], *cells)
    bases = np.stack([jitter(pts, anchors, tris, amount, rng) for _ in range(m)])
    labels = tuple(f"B{j}" for j in range(m))
    bs = SimpleBaseSet(textured_images(m, size, seed), bases, labels)
    return bs, SimpleMesh(tris, anchors, pts.shape[0]), rng


def random_weights(m, rng, zeros=True):
    w = rng.uniform(0.0, 1.0, size=m)
    if zeros and m > 2:
        w[rng.choice(m, size=m // 3, replace=False)] = 0.0  # exercise the skipped layers
    return w / w.sum()


@pytest.fixture(scope="module")
def scene():
    bs, mesh, _ = grid_scene()
    with Renderer(bs, mesh=mesh, clear_color=MAGENTA) as r:
        yield bs, mesh, r


# --------------------------------------------------------------------------- identity


def test_identity_every_base_grid(scene):
    bs, _, r = scene
    for j in range(bs.images.shape[0]):
        out = r.render(bs.points[j], np.eye(len(bs.labels))[j])
        assert out.shape == bs.images[j].shape and out.dtype == np.uint8
        diff = np.abs(out.astype(int) - bs.images[j].astype(int))
        assert diff.max() <= 1, f"base {j}: max diff {diff.max()}"


def test_identity_every_base_golden_mouth():
    bs = golden_baseset()
    with Renderer(bs, mesh=radial_mesh()) as r:
        for j in range(len(bs.labels)):
            out = r.render(bs.points[j], np.eye(4)[j])
            assert np.abs(out.astype(int) - bs.images[j].astype(int)).max() <= 1, bs.labels[j]


def test_identity_faces_with_default_mesh():
    """The real BaseSet and lipgl.model.mesh.build_mesh (default mesh=None) on lipgl.testing."""
    from lipgl.testing import tiny_baseset

    bs = tiny_baseset(m=6, size=(64, 64))
    with Renderer(bs) as r:
        for j in range(bs.m):
            out = r.render(bs.points[j], np.eye(bs.m)[j])
            assert np.abs(out.astype(int) - bs.images[j].astype(int)).max() <= 1, bs.labels[j]


# --------------------------------------------------------------------------- conventions


def coded_baseset(w=40, h=30):
    """One base whose red channel is the column index and green the row index."""
    rows, cols = np.mgrid[0:h, 0:w]
    img = np.stack([cols, rows, np.full_like(cols, 100)], axis=-1).astype(np.uint8)
    pts, anchors, tris = grid(w, h, 4, 3)
    return SimpleBaseSet(img[None], pts[None], ("X",)), SimpleMesh(tris, anchors, len(pts))


def test_pixel_centre_convention_y_down():
    """Pixel (r, c) samples the base at (c + 0.5, r + 0.5): it gets red c, green r."""
    bs, mesh = coded_baseset()
    with Renderer(bs, mesh=mesh) as r:
        out = r.render(bs.points[0], [1.0])
    rows, cols = np.mgrid[0:30, 0:40]
    np.testing.assert_array_equal(out[..., 0], cols)
    np.testing.assert_array_equal(out[..., 1], rows)  # row 0 is the top: no flip


def test_translation_moves_content_right_and_down():
    """Moving every point by (+2, +1) px (mesh interior only) shifts the texture there."""
    bs, mesh = coded_baseset(60, 60)
    pts, anchors, tris = grid(60, 60, 3, 3)  # interior points at 20 and 40
    bs = SimpleBaseSet(bs.images, pts[None], ("X",))
    with Renderer(bs, mesh=SimpleMesh(tris, anchors, len(pts))) as r:
        out = r.render(pts + [2.0, 1.0], [1.0])
    # pixel centre (x, y) = (22.5, 21.5) now shows base position (20.5, 20.5): texel (20, 20)
    assert tuple(out[21, 22, :2]) == (20, 20)


def test_output_size_scales_points():
    """At twice the size, output pixel (r, c) samples base point ((c+.5)/2, (r+.5)/2)."""
    bs, mesh = coded_baseset()
    with Renderer(bs, size=(80, 60), mesh=mesh) as r:
        out = r.render(bs.points[0], [1.0])
    assert out.shape == (60, 80, 3)
    rows, cols = np.mgrid[0:60, 0:80]
    # bilinear on a linear ramp is exact: texel-space u = x - 0.5, clamped at the edges
    want_r = np.clip((cols + 0.5) / 2 - 0.5, 0, 39)
    want_g = np.clip((rows + 0.5) / 2 - 0.5, 0, 29)
    assert np.abs(out[..., 0] - want_r).max() <= 0.51
    assert np.abs(out[..., 1] - want_g).max() <= 0.51


# --------------------------------------------------------------------------- reference


@pytest.mark.parametrize(
    "seed, m, size, out_size",
    [
        (1, 4, (48, 40), None),
        (2, 7, (40, 40), None),
        (3, 3, (48, 40), (72, 50)),
        (4, 5, (40, 48), (30, 36)),
    ],
)
def test_matches_reference_rasteriser(seed, m, size, out_size):
    bs, mesh, rng = grid_scene(m=m, size=size, seed=seed)
    with Renderer(bs, size=out_size, mesh=mesh, clear_color=MAGENTA) as r:
        for _ in range(3):
            target = jitter(bs.points[0], mesh.anchors, mesh.triangles, 2.5, rng)
            w = random_weights(m, rng)
            gpu = r.render(target, w)
            base_vertices = np.stack([mesh.vertices(p) for p in bs.points])
            ref = reference_render(
                bs.images, base_vertices, mesh.vertices(target), mesh.triangles, w, out_size
            )
            assert psnr(gpu, ref) >= 50.0, f"seed {seed}: PSNR {psnr(gpu, ref):.1f} dB"


#: The last base's colour (pure blue) and the others' (no blue at all): the blue of a
#: blend is the last base's share alone.
LAST_COLOUR = (0, 0, 250)
OTHER_COLOUR = (200, 40, 0)


@pytest.mark.parametrize("m", [2, 3, 4, 5])  # the last base in .xy (odd m) or .zw of its pair
def test_the_last_base_is_blended(m: int) -> None:
    """The shader's loop over the m bases reaches the last one: its colour shows by value.

    A loop that stops one base short is refused by the renderer's check of the
    weight array only when the compiler drops the unused uniform; a loop that
    keeps reading the last weight but samples another layer is not. Flat images
    make the expected pixel a hand computation, ``round(sum_j w_j * c_j)``.
    """
    bs, mesh, rng = grid_scene(m=m, size=(32, 24), cells=(4, 3), amount=1.5, seed=50 + m)
    images = np.empty_like(bs.images)
    images[:] = OTHER_COLOUR
    images[-1] = LAST_COLOUR
    flat = SimpleBaseSet(images, bs.points, bs.labels)
    weights = np.full(m, 0.6 / (m - 1))
    weights[-1] = 0.4
    target = jitter(bs.points[0], mesh.anchors, mesh.triangles, 1.5, rng)
    with Renderer(flat, mesh=mesh, clear_color=MAGENTA) as r:
        out = r.render(target, weights).astype(int)
        expected = np.rint(weights @ np.array([OTHER_COLOUR] * (m - 1) + [LAST_COLOUR], float))
        assert expected[2] == 100  # the last base alone gives the blue: 0.4 * 250
        diff = np.abs(out - expected.astype(int)).max(axis=(0, 1))
        assert (diff <= 1).all(), f"m={m}: {out[0, 0]} where {expected} is the blend"
        alone = r.render(target, np.eye(m)[-1]).astype(int)  # the last base alone
        assert np.abs(alone - np.array(LAST_COLOUR)).max() <= 1, f"m={m}: {alone[0, 0]}"


@pytest.mark.parametrize("m", [3, 4])
def test_a_heavy_last_base_matches_the_reference(m: int) -> None:
    """Textured bases, the last with the largest weight, against the numpy rasteriser."""
    bs, mesh, rng = grid_scene(m=m, size=(40, 32), seed=60 + m)
    weights = rng.uniform(0.1, 0.3, size=m)
    weights[-1] = 1.0
    weights /= weights.sum()
    target = jitter(bs.points[0], mesh.anchors, mesh.triangles, 2.5, rng)
    base_vertices = np.stack([mesh.vertices(p) for p in bs.points])
    ref = reference_render(bs.images, base_vertices, mesh.vertices(target), mesh.triangles, weights)
    with Renderer(bs, mesh=mesh, clear_color=MAGENTA) as r:
        gpu = r.render(target, weights)
    assert psnr(gpu, ref) >= 50.0, f"m={m}: PSNR {psnr(gpu, ref):.1f} dB"


def test_reference_agrees_with_identity():
    """Sanity check of the reference itself: identity reproduces the base exactly."""
    bs, mesh, _ = grid_scene(m=2, seed=5)
    verts = np.stack([mesh.vertices(p) for p in bs.points])
    ref = reference_render(bs.images, verts, verts[1], mesh.triangles, np.array([0.0, 1.0]))
    np.testing.assert_array_equal(ref, bs.images[1])


# --------------------------------------------------------------------------- coverage


def test_no_pixel_left_uncovered(scene):
    bs, mesh, r = scene
    rng = np.random.default_rng(11)
    for _ in range(10):
        target = jitter(bs.points[0], mesh.anchors, mesh.triangles, 3.0, rng)
        out = r.render(target, random_weights(len(bs.labels), rng))
        magenta = (out == np.array(MAGENTA, dtype=np.uint8)).all(axis=-1)
        assert not magenta.any(), f"{magenta.sum()} pixels uncovered"


def test_clear_colour_shows_where_mesh_does_not_cover():
    """The coverage test above could fail: a mesh with a hole leaves magenta."""
    bs, mesh, _ = grid_scene(m=1)
    holed = SimpleMesh(mesh.triangles[1:], mesh.anchors, mesh.n_points)
    with Renderer(bs, mesh=holed, clear_color=MAGENTA) as r:
        out = r.render(bs.points[0], [1.0])
    assert (out == np.array(MAGENTA, dtype=np.uint8)).all(axis=-1).sum() > 10


# --------------------------------------------------------------------------- goldens

# Tolerance for the goldens, chosen to hold across Mesa versions and GPU vendors:
# implementations differ in (1) the fill rule and subpixel precision, which can give
# a pixel on a triangle edge to the neighbouring triangle (whose affine map agrees on
# the edge, so the colour moves by less than a pixel's worth of texture gradient),
# (2) the precision of bilinear weights (8 bits on many GPUs: at most 1 grey level
# per 256 of contrast between neighbour texels) and (3) float-to-UNORM8 rounding
# (+-1). That is at most a few grey levels almost everywhere; a handful of edge
# pixels on high-contrast texture (the 2-pixel checker, lip borders) may differ more.
GOLDEN_MAX_DIFF = 3  # grey levels ...
GOLDEN_MAX_DIFF_SHARE = 0.999  # ... on at least 99.9 % of the channel values
GOLDEN_MEAN_DIFF = 0.5  # and a mean absolute difference below half a grey level


def compare_to_golden(frame: np.ndarray, golden: np.ndarray, name: str) -> None:
    assert frame.shape == golden.shape, f"{name}: shape {frame.shape} != golden {golden.shape}"
    diff = np.abs(frame.astype(int) - golden.astype(int))
    share = float((diff <= GOLDEN_MAX_DIFF).mean())
    assert share >= GOLDEN_MAX_DIFF_SHARE, f"{name}: only {share:.4%} within {GOLDEN_MAX_DIFF}"
    assert diff.mean() < GOLDEN_MEAN_DIFF, f"{name}: mean abs diff {diff.mean():.3f}"


@pytest.mark.parametrize("name", sorted(golden_scenes()))
def test_golden(name):
    path = GOLDEN_DIR / f"{name}.png"
    assert path.is_file(), f"{path} missing: run `python tests/make_golden.py` (see its docstring)"
    golden = np.asarray(Image.open(path).convert("RGB"))
    compare_to_golden(render_scene(golden_scenes()[name]), golden, name)


def test_golden_identity_is_the_base_image():
    golden = np.asarray(Image.open(GOLDEN_DIR / "identity_A.png").convert("RGB"))
    assert np.abs(golden.astype(int) - golden_baseset().images[0].astype(int)).max() <= 1


def test_golden_tolerance_catches_a_wrong_frame():
    """The comparison is not vacuous: a 1-pixel shift of the deformed mouth fails it."""
    golden = np.asarray(Image.open(GOLDEN_DIR / "deformed_mouth.png").convert("RGB"))
    with pytest.raises(AssertionError):
        compare_to_golden(np.roll(golden, 1, axis=1), golden, "shifted")


# --------------------------------------------------------------------------- contexts


def test_two_renderers_interleaved():
    bs1, mesh1, _ = grid_scene(m=3, seed=21)
    bs2 = golden_baseset()
    with (
        Renderer(bs1, mesh=mesh1) as r1,
        Renderer(bs2, mesh=radial_mesh(), size=(48, 48)) as r2,
    ):
        for step in range(6):
            j = step % 3
            out1 = r1.render(bs1.points[j], np.eye(3)[j])
            assert np.abs(out1.astype(int) - bs1.images[j].astype(int)).max() <= 1
            out2 = r2.render(bs2.points[j], np.eye(4)[j])
            assert out2.shape == (48, 48, 3)
            first = r2.render(bs2.points[j], np.eye(4)[j])
            np.testing.assert_array_equal(out2, first)
        r1.close()
        out2 = r2.render(bs2.points[0], np.eye(4)[0])  # still works after the other closed
        assert out2.shape == (48, 48, 3)


def test_renderer_beside_a_foreign_current_context():
    import moderngl

    bs, mesh, _ = grid_scene(m=2, seed=22)
    other = moderngl.create_standalone_context(backend="egl", require=330)
    try:
        with Renderer(bs, mesh=mesh) as r:
            with other:  # another library's context is current when we render
                fbo = other.simple_framebuffer((8, 8))
                fbo.use()
                fbo.clear(0.0, 1.0, 0.0, 1.0)
                out = r.render(bs.points[1], [0.0, 1.0])
                # our render neither drew into their framebuffer nor failed
                theirs = np.frombuffer(fbo.read(components=3), dtype=np.uint8).reshape(8, 8, 3)
                assert (theirs == [0, 255, 0]).all()
            assert np.abs(out.astype(int) - bs.images[1].astype(int)).max() <= 1
    finally:
        other.release()


# --------------------------------------------------------------------------- lifecycle


def test_close_is_idempotent_and_closed_renderer_refuses():
    bs, mesh, _ = grid_scene(m=2)
    r = Renderer(bs, mesh=mesh)
    assert not r.closed
    r.close()
    r.close()
    assert r.closed and r.ctx is None
    with pytest.raises(RenderError, match="closed"):
        r.render(bs.points[0], [1.0, 0.0])


def test_context_manager_closes_even_on_error():
    bs, mesh, _ = grid_scene(m=2)
    with pytest.raises(KeyError):
        with Renderer(bs, mesh=mesh) as r:
            raise KeyError("boom")
    assert r.closed


def test_thousands_of_frames_do_not_grow_memory(monkeypatch):
    bs, mesh, rng = grid_scene(m=3, size=(32, 32), cells=(4, 4), seed=30)
    targets = [jitter(bs.points[0], mesh.anchors, mesh.triangles, 1.5, rng) for _ in range(8)]
    weights = [random_weights(3, rng, zeros=False) for _ in range(8)]
    with Renderer(bs, mesh=mesh) as r:
        created = []
        for name in (
            "buffer",
            "texture",
            "texture_array",
            "renderbuffer",
            "framebuffer",
            "vertex_array",
            "program",
            "simple_framebuffer",
        ):
            original = getattr(r.ctx, name)

            def counting(*a, _orig=original, _name=name, **k):
                created.append(_name)
                return _orig(*a, **k)

            monkeypatch.setattr(r.ctx, name, counting)
        for i in range(100):  # warm up caches and allocator pools
            r.render(targets[i % 8], weights[i % 8])
        rss_before = _rss_bytes()
        tracemalloc.start()
        snap = tracemalloc.take_snapshot()
        for i in range(2000):
            frame = r.render(targets[i % 8], weights[i % 8])
        growth = sum(s.size_diff for s in tracemalloc.take_snapshot().compare_to(snap, "filename"))
        tracemalloc.stop()
        rss_after = _rss_bytes()
    assert frame.shape == (32, 32, 3)
    assert created == [], f"GL objects created per frame: {created[:5]}"
    # a leaked (32, 32, 3) frame per call alone would be 2000 * 3 KiB = 6 MiB
    assert growth < 256 * 1024, f"Python allocations grew by {growth} bytes over 2000 frames"
    assert rss_after - rss_before < 32 * 1024 * 1024, "resident memory grew by > 32 MiB"


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


# --------------------------------------------------------------------------- limits


def test_limits_reported(scene):
    _, _, r = scene
    lim = r.limits
    assert r.max_bases >= 16
    assert r.max_bases == min(
        2 * (lim["GL_MAX_VERTEX_ATTRIBS"] - 1),
        2 * lim["GL_MAX_VARYING_VECTORS"],
        lim["GL_MAX_ARRAY_TEXTURE_LAYERS"],
        lim["GL_MAX_FRAGMENT_UNIFORM_COMPONENTS"] - 16,
    )
    assert min(lim["max_output_size"]) >= 1024


def test_max_bases_renders_and_one_more_is_refused(scene):
    limit = scene[2].max_bases
    bs, mesh, _ = grid_scene(m=limit, size=(16, 16), cells=(2, 2), amount=0.5, seed=40)
    with Renderer(bs, mesh=mesh) as r:
        last = limit - 1
        out = r.render(bs.points[last], np.eye(limit)[last])  # the last layer is reachable
        assert np.abs(out.astype(int) - bs.images[last].astype(int)).max() <= 1
    bs, mesh, _ = grid_scene(m=limit + 1, size=(16, 16), cells=(2, 2), amount=0.5, seed=41)
    with pytest.raises(RenderError, match=f"at most {limit}"):
        Renderer(bs, mesh=mesh)


def test_output_size_past_limit_is_refused(scene):
    bs, mesh, r = scene
    max_w, max_h = r.limits["max_output_size"]
    with pytest.raises(RenderError, match="exceeds"):
        Renderer(bs, size=(max_w + 1, 8), mesh=mesh)
    with pytest.raises(RenderError, match="exceeds"):
        Renderer(bs, size=(8, max_h + 1), mesh=mesh)


def test_base_images_past_texture_limit_are_refused(scene, monkeypatch):
    bs, mesh, r = scene
    real = render_mod.gl_limits

    def small(ctx):
        lim = real(ctx)
        lim["max_texture_size"] = 32  # the scene's images are 48 x 40
        return lim

    monkeypatch.setattr(render_mod, "gl_limits", small)
    with pytest.raises(RenderError, match="largest texture 32x32"):
        Renderer(bs, mesh=mesh)


@pytest.mark.parametrize("size", [(0, 10), (10, -1), (10.5, 10), ("a", 3), (1, 2, 3), 7, (True, 4)])
def test_bad_size_is_refused(scene, size):
    bs, mesh, _ = scene
    with pytest.raises(InputError, match="size"):
        Renderer(bs, size=size, mesh=mesh)


# --------------------------------------------------------------------------- context errors


def test_bogus_backend_names_cause_and_fix(scene):
    bs, mesh, _ = scene
    with pytest.raises(GLUnavailableError) as info:
        Renderer(bs, backend="no-such-backend", mesh=mesh)
    msg = str(info.value)
    assert "no-such-backend" in msg and "apt-get install libegl1 libgl1-mesa-dri" in msg
    assert isinstance(info.value, RenderError) and isinstance(info.value, LipglError)


def test_env_var_selects_backend(scene, monkeypatch):
    bs, mesh, _ = scene
    monkeypatch.setenv("LIPGL_GL_BACKEND", "bogus-from-env")
    with pytest.raises(GLUnavailableError, match="bogus-from-env"):
        Renderer(bs, mesh=mesh)
    # an explicit argument wins over the variable
    with Renderer(bs, backend="egl", mesh=mesh) as r:
        assert r.render(bs.points[0], np.eye(4)[0]).shape == (40, 48, 3)


def test_failing_context_creator_is_wrapped(scene, monkeypatch):
    import moderngl

    def broken(**kwargs):
        raise Exception("eglInitialize failed: EGL_NOT_INITIALIZED")

    monkeypatch.setattr(moderngl, "create_standalone_context", broken)
    bs, mesh, _ = scene
    with pytest.raises(GLUnavailableError, match="EGL_NOT_INITIALIZED.*apt-get install"):
        Renderer(bs, mesh=mesh)


def test_missing_shader_file_is_a_clear_error(scene, monkeypatch, tmp_path):
    bs, mesh, _ = scene
    monkeypatch.setattr(shaders_mod, "shader_dirs", lambda: [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(RenderError, match="warp.vert.*not found"):
        Renderer(bs, mesh=mesh)


def test_shader_loader_finds_source_checkout_shaders():
    src = shaders_mod.load_shader("blend.frag")
    assert "u_weights[M]" in src
    out = shaders_mod.with_defines(src, {"M": 5})
    lines = out.splitlines()
    assert lines[0].startswith("#version 330") and lines[1] == "#define M 5"


# --------------------------------------------------------------------------- input errors


def test_points_of_other_real_dtypes_are_accepted(scene):
    bs, _, r = scene
    want = r.render(bs.points[0], np.eye(4)[0])
    for pts in (bs.points[0].astype(np.float32), bs.points[0].tolist()):
        np.testing.assert_array_equal(r.render(pts, np.eye(4)[0]), want)
    ints = np.rint(bs.points[0]).astype(np.int16)
    assert r.render(ints, np.eye(4)[0]).shape == want.shape
    assert r.render(bs.points[0], np.array([0, 1, 0, 0])).shape == want.shape  # int weights


@pytest.mark.parametrize(
    "points, match",
    [
        (np.zeros((3, 2)), r"shape \(3, 2\), expected \(20, 2\)"),
        (np.zeros((20, 3)), r"expected \(20, 2\)"),
        (np.zeros(40), r"expected \(20, 2\)"),
        (np.zeros((20, 2), dtype=bool), "dtype bool"),
        (np.zeros((20, 2), dtype=complex), "dtype complex"),
        (np.full((20, 2), None, dtype=object), "dtype object"),
        (np.full((20, 2), "1"), "dtype <U1"),
        ([[1, 2], [3]], "numeric array"),
    ],
)
def test_bad_points_are_refused(scene, points, match):
    _, _, r = scene
    with pytest.raises(InputError, match=match):
        r.render(points, np.eye(4)[0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_points_name_the_index(scene, bad):
    bs, _, r = scene
    pts = bs.points[0].copy()
    pts[7, 1] = bad
    with pytest.raises(InputError, match="point 7 is not finite"):
        r.render(pts, np.eye(4)[0])


@pytest.mark.parametrize(
    "weights, match",
    [
        (np.ones(3) / 3, r"shape \(3,\), expected \(4,\)"),
        (np.ones((4, 1)) / 4, r"shape \(4, 1\)"),
        (np.array([0.5, np.nan, 0.25, 0.25]), "weight 1 .*'B1'.* finite"),
        (np.array([0.5, 0.5, np.inf, 0.0]), "weight 2 .*'B2'.* finite"),
        (np.array([1.2, -0.2, 0.0, 0.0]), "weight 1 .*'B1'.* negative"),
        (np.array([0.5, 0.5, 0.5, 0.0]), "sum to 1.5"),
        (np.array([0.25, 0.25, 0.25, 0.25 - 1e-5]), "sum to 0.99999"),
        (np.zeros(4), "sum to 0"),
        (np.array([True, False, False, False]), "dtype bool"),
        (np.array([1 + 0j, 0, 0, 0]), "dtype complex"),
    ],
)
def test_bad_weights_are_refused(scene, weights, match):
    bs, _, r = scene
    with pytest.raises(InputError, match=match):
        r.render(bs.points[0], weights)


def test_weights_within_tolerance_are_accepted_unchanged(scene):
    bs, _, r = scene
    w = np.array([0.25, 0.25, 0.25, 0.25 + 5e-7])  # sum 1 + 5e-7: inside 1e-6
    assert r.render(bs.points[0], w).shape == (40, 48, 3)


def test_input_errors_are_value_errors(scene):
    bs, _, r = scene
    with pytest.raises(ValueError):
        r.render(bs.points[0][:5], np.eye(4)[0])


def test_gl_allocation_failure_is_a_render_error(scene, monkeypatch):
    """A driver error while building GL objects becomes a RenderError, context freed."""
    import moderngl

    bs, mesh, _ = scene
    made = []
    real = moderngl.create_standalone_context

    def tracking(**kwargs):
        ctx = real(**kwargs)
        made.append(ctx)

        def failing(*a, **k):
            raise moderngl.Error("GL_OUT_OF_MEMORY")

        ctx.framebuffer = failing  # the output framebuffer, the allocation the size sets
        return ctx

    monkeypatch.setattr(moderngl, "create_standalone_context", tracking)
    with pytest.raises(RenderError, match="GL_OUT_OF_MEMORY.*smaller output size"):
        Renderer(bs, mesh=mesh)
    assert len(made) == 1


@pytest.mark.parametrize("colour", [(255, 0), (0, 0, 300), "red", (0, -1, 0)])
def test_bad_clear_colour_is_refused(scene, colour):
    bs, mesh, _ = scene
    with pytest.raises(InputError, match="clear_color"):
        Renderer(bs, mesh=mesh, clear_color=colour)


def test_installed_shader_folder_wins_over_checkout(monkeypatch, tmp_path):
    """An installed lipgl/shaders/ is searched before the checkout's top-level shaders/."""
    installed, checkout = tmp_path / "lipgl" / "shaders", tmp_path / "shaders"
    installed.mkdir(parents=True)
    checkout.mkdir()
    (installed / "warp.vert").write_text("#version 330\n// installed\n")
    (checkout / "warp.vert").write_text("#version 330\n// checkout\n")
    (checkout / "blend.frag").write_text("#version 330\n// checkout only\n")
    monkeypatch.setattr(shaders_mod, "shader_dirs", lambda: [installed, checkout])
    assert "installed" in shaders_mod.load_shader("warp.vert")
    assert "checkout only" in shaders_mod.load_shader("blend.frag")


def test_default_shader_dirs_are_package_then_checkout():
    import lipgl

    package = Path(lipgl.__file__).resolve().parent
    assert shaders_mod.shader_dirs() == [package / "shaders", package.parent / "shaders"]


# --------------------------------------------------------------------------- the skipped clear


def test_default_mesh_covers_every_pixel_even_when_folded():
    """With lipgl's own mesh every target shape covers the frame, folds included.

    This is why the Renderer skips the per-frame clear for a mesh it built: the
    border anchors are fixed, so the piecewise-affine map is onto the frame.
    """
    from lipgl.testing import tiny_baseset

    bs = tiny_baseset(m=6, size=(96, 80))
    rng = np.random.default_rng(7)
    magenta = np.array(MAGENTA, dtype=np.uint8)
    with Renderer(bs, clear_color=MAGENTA) as r:
        for amount in (0.0, 2.0, 8.0, 25.0):  # 25 px on an 80-px frame folds triangles
            pts = bs.points.mean(axis=0) + rng.normal(0.0, amount, size=bs.points.shape[1:])
            out = r.render(pts, random_weights(bs.m, rng))
            assert not (out == magenta).all(axis=-1).any(), f"uncovered pixels at {amount} px"


def test_skipping_the_clear_changes_no_pixel():
    from lipgl.testing import tiny_baseset

    bs = tiny_baseset(m=6, size=(96, 80))
    rng = np.random.default_rng(8)
    frames = [
        (
            bs.points.mean(axis=0) + rng.normal(0.0, 6.0, size=bs.points.shape[1:]),
            random_weights(bs.m, rng),
        )
        for _ in range(5)
    ]
    with Renderer(bs) as fast, Renderer(bs, clear_color=MAGENTA) as cleared:
        assert not fast._clear and cleared._clear
        for pts, w in frames:
            np.testing.assert_array_equal(fast.render(pts, w), cleared.render(pts, w))


# --------------------------------------------------------------------------- mouth weights


def _mouth_scene():
    """The grid scene, a block of 2 x 3 interior points as the mouth, and its triangles."""
    bs, mesh, rng = grid_scene(seed=3)
    pts = bs.points[0]
    # interior points of rows 2..3 and columns 2..4 of the 6 x 5 grid (x 16..32, y 16..24)
    mouth = [i for i in range(len(pts)) if 12 < pts[i, 0] < 36 and 12 < pts[i, 1] < 28]
    assert len(mouth) == 6
    tri = np.asarray(mesh.triangles)
    inside = tri[np.isin(tri, mouth).all(axis=1)]
    outside = tri[~np.isin(tri, mouth).any(axis=1)]
    return bs, mesh, rng, mouth, inside, outside


def _coverage(renderer, points, weights, triangles) -> np.ndarray:
    """(H, W) bool: the pixels these triangles cover in a whole-frame render."""
    rgba, (x0, y0, x1, y1) = renderer.render_region(points, weights, renderer.region(triangles))
    mask = np.zeros((renderer.size[1], renderer.size[0]), dtype=bool)
    mask[y0:y1, x0:x1] = rgba[..., 3] > 0
    return mask


def test_mouth_weights_fill_the_mouth_triangles_and_only_those():
    bs, mesh, rng, mouth, inside, outside = _mouth_scene()
    target = bs.points[1] + rng.uniform(-1, 1, bs.points[1].shape)
    face_w = np.array([0.4, 0.3, 0.2, 0.1])
    mouth_w = np.array([0.0, 0.0, 0.0, 1.0])
    with Renderer(bs, mesh=mesh) as plain, Renderer(bs, mesh=mesh, mouth=mouth) as r:
        out = r.render(target, face_w, mouth_w).astype(int)
        face = plain.render(target, face_w).astype(int)
        alone = plain.render(target, mouth_w).astype(int)
        in_mask = _coverage(plain, target, face_w, inside)
        out_mask = _coverage(plain, target, face_w, outside)
    assert in_mask.sum() > 50 and out_mask.sum() > 500
    # inside the mouth's own triangles: the mouth weights alone; where no mouth vertex: the face's
    assert np.abs(out - alone)[in_mask].max() <= 1
    assert np.abs(out - face)[out_mask].max() <= 1
    assert np.abs(out - face)[in_mask].mean() > 5  # and the mouth did change


def test_mouth_renderer_without_mouth_weights_is_the_plain_render_exactly():
    bs, mesh, rng, mouth, _, _ = _mouth_scene()
    with Renderer(bs, mesh=mesh) as plain, Renderer(bs, mesh=mesh, mouth=mouth) as r:
        for _ in range(3):
            w = random_weights(4, rng)
            pts = bs.points[2] + rng.uniform(-1, 1, bs.points[2].shape)
            want = plain.render(pts, w)
            assert np.array_equal(r.render(pts, w), want)
            assert np.array_equal(r.render(pts, w, w), want)  # equal vectors: the same frame


def test_set_mouth_is_a_renderer_made_with_that_mouth():
    bs, mesh, rng, mouth, _, _ = _mouth_scene()
    target = bs.points[1] + rng.uniform(-1, 1, bs.points[1].shape)
    face_w, mouth_w = np.array([0.4, 0.3, 0.2, 0.1]), np.array([0.0, 0.0, 0.0, 1.0])
    with Renderer(bs, mesh=mesh) as r, Renderer(bs, mesh=mesh, mouth=mouth) as made:
        want = made.render(target, face_w, mouth_w)
        plain = r.render(target, face_w, mouth_w)  # no mouth: the face's weights everywhere
        r.set_mouth(mouth)
        assert r.mouth == tuple(mouth)
        assert np.array_equal(r.render(target, face_w, mouth_w), want)
        r.set_mouth(None)
        assert r.mouth == () and np.array_equal(r.render(target, face_w, mouth_w), plain)
        assert not np.array_equal(want, plain)
        with pytest.raises(InputError, match="mouth points"):
            r.set_mouth([len(bs.points[0])])


def test_region_render_takes_the_mouth_weights_too():
    bs, mesh, rng, mouth, inside, _ = _mouth_scene()
    face_w, mouth_w = random_weights(4, rng, zeros=False), np.array([0.0, 1.0, 0.0, 0.0])
    with Renderer(bs, mesh=mesh, mouth=mouth) as r:
        whole = r.render(bs.points[0], face_w, mouth_w)
        tri = np.asarray(mesh.triangles)
        near = tri[np.isin(tri, mouth).any(axis=1)]  # the mouth and the triangles around it
        rgba, (x0, y0, x1, y1) = r.render_region(bs.points[0], face_w, r.region(near), mouth_w)
    covered = rgba[..., 3] > 0
    assert covered.sum() > 100
    assert np.array_equal(rgba[..., :3][covered], whole[y0:y1, x0:x1][covered])


def test_bad_mouth_points_and_mouth_weights_are_refused(scene):
    bs, mesh, r = scene
    with pytest.raises(InputError, match="mouth points"):
        Renderer(bs, mesh=mesh, mouth=[0, len(bs.points[0])])
    with pytest.raises(InputError, match="sum to"):
        r.render(bs.points[0], np.eye(4)[0], np.array([0.5, 0.2, 0.0, 0.0]))
    with pytest.raises(InputError, match="negative"):
        r.render(bs.points[0], np.eye(4)[0], np.array([1.5, -0.5, 0.0, 0.0]))


# ------------------------------------------------- messages and state, pinned whole
def test_repr_and_the_closed_message():
    bs, mesh, _ = grid_scene(m=2)
    r = Renderer(bs, mesh=mesh)
    assert repr(r) == f"Renderer(m=2, n={len(bs.points[0])}, size=(48, 40), open)"
    r.close()
    assert repr(r) == f"Renderer(m=2, n={len(bs.points[0])}, size=(48, 40), closed)"
    with pytest.raises(RenderError) as info:
        r.render(bs.points[0], [1.0, 0.0])
    assert str(info.value) == "this Renderer is closed; create a new one to render more frames"


def test_points_beyond_float32_are_named_without_a_warning():
    import warnings

    bs, mesh, _ = grid_scene(m=2)
    points = bs.points[0].copy()
    points[3] = (1e39, 5.0)
    points[7] = (2.0, -1e39)
    with Renderer(bs, mesh=mesh) as r:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the float32 overflow is the message's, not numpy's
            with pytest.raises(InputError) as info:
                r.render(points, [0.5, 0.5])
        assert str(info.value) == (
            "point 3 is not finite as a 32-bit float, the GL vertex format ((1e+39, 5); |x| "
            "and |y| must stay below 3.4e38; 2 such point(s)). Check the fit that produced them"
        )
        fine = r.render(bs.points[0], [0.5, 0.5])  # the renderer is still usable
    assert fine.shape == (40, 48, 3)


def test_closing_a_renderer_keeps_the_callers_context_current():
    lib = context_mod.egl_library()
    bs, mesh, _ = grid_scene(m=2)
    first, second = Renderer(bs, mesh=mesh), Renderer(bs, mesh=mesh)
    try:
        if first.backend != "egl" or not lib:
            pytest.skip("needs the EGL backend")
        with current(first.ctx, first.backend):
            mine = lib.eglGetCurrentContext()
            second.close()
            assert lib.eglGetCurrentContext() == mine
    finally:
        first.close()
        second.close()


def test_gl_messages_are_whole(scene, tmp_path, monkeypatch):
    import threading

    bs, mesh, r = scene
    n = len(bs.points[0])
    with pytest.raises(InputError) as info:
        r.set_mouth([n])
    assert str(info.value) == f"mouth points [{n}] must be in 0..{n - 1}"
    failures = []

    def elsewhere():
        try:
            r.render(bs.points[0], np.eye(4)[0])
        except RenderError as exc:
            failures.append(str(exc))

    worker = threading.Thread(target=elsewhere, name="other")
    worker.start()
    worker.join()
    assert failures == [
        f"this Renderer was made in thread {threading.current_thread().name!r} and is used "
        "from thread 'other': an OpenGL context belongs to one thread, so make a Renderer "
        "(or Synthesizer) in each thread that renders"
    ]
    monkeypatch.setattr(shaders_mod, "shader_dirs", lambda: [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(RenderError) as info:
        shaders_mod.load_shader("nope.frag")
    assert str(info.value) == (
        f"shader 'nope.frag' not found (tried {tmp_path / 'a' / 'nope.frag'}, "
        f"{tmp_path / 'b' / 'nope.frag'}); the lipgl installation is incomplete: reinstall "
        "lipgl (`pip install --force-reinstall lipgl`), or run from a source checkout that "
        "has the top-level shaders/ folder"
    )


def test_defines_go_right_after_the_version_line():
    source = "// a comment\n  #version 330 core\nvoid main() {}\n"
    assert shaders_mod.with_defines(source, {"M": 3, "K": "2.0"}) == (
        "// a comment\n  #version 330 core\n#define M 3\n#define K 2.0\nvoid main() {}\n"
    )
    with pytest.raises(RenderError) as info:
        shaders_mod.with_defines("void main() {}\n", {"M": 3})
    assert str(info.value) == "shader source has no #version line; the shader file is damaged"


def test_a_shader_that_fails_to_compile_is_named(monkeypatch):
    bs, mesh, _ = grid_scene(m=2)
    real = shaders_mod.load_shader

    def broken(name):
        source = real(name)
        return source.replace("void main", "void mian") if name == "blend.frag" else source

    monkeypatch.setattr(render_mod, "load_shader", broken)  # the renderer's own import
    with pytest.raises(RenderError, match=r"^the lipgl shaders failed to compile or link: "):
        Renderer(bs, mesh=mesh)


# ----------------------------------------------- the limits, from a context's info by hand
_INFO = {
    "GL_RENDERER": "fake",
    "GL_VERSION": "3.3 fake",
    "GL_MAX_VERTEX_ATTRIBS": 16,  # 2 * (16 - 1) = 30 bases by attributes
    "GL_MAX_VERTEX_OUTPUT_COMPONENTS": 128,  # 32 vectors
    "GL_MAX_FRAGMENT_INPUT_COMPONENTS": 128,
    "GL_MAX_VARYING_VECTORS": 31,  # 62 bases by varyings
    "GL_MAX_ARRAY_TEXTURE_LAYERS": 256,
    "GL_MAX_FRAGMENT_UNIFORM_COMPONENTS": 1024,  # 1008 bases by uniforms
    "GL_MAX_TEXTURE_SIZE": 8192,
    "GL_MAX_RENDERBUFFER_SIZE": 4096,
    "GL_MAX_VIEWPORT_DIMS": (16384, 7000),
    "GL_MAX_FRAMEBUFFER_WIDTH": 6000,
    "GL_MAX_FRAMEBUFFER_HEIGHT": 5000,
}


class _Context:
    def __init__(self, **changes):
        self.info = {k: v for k, v in {**_INFO, **changes}.items() if v is not None}


def test_gl_limits_from_a_contexts_info():
    lim = context_mod.gl_limits(_Context())
    assert lim == {
        "GL_RENDERER": "fake",
        "GL_VERSION": "3.3 fake",
        "GL_MAX_VERTEX_ATTRIBS": 16,
        "GL_MAX_VARYING_VECTORS": 31,
        "GL_MAX_ARRAY_TEXTURE_LAYERS": 256,
        "GL_MAX_FRAGMENT_UNIFORM_COMPONENTS": 1024,
        "GL_MAX_TEXTURE_SIZE": 8192,
        "GL_MAX_RENDERBUFFER_SIZE": 4096,
        "GL_MAX_VIEWPORT_DIMS": (16384, 7000),
        "max_bases": 30,  # the attributes bind
        "max_output_size": (6000, 5000),  # the framebuffer limits bind
        "max_texture_size": 8192,
    }
    # each term of max_bases binding in turn
    assert context_mod.gl_limits(_Context(GL_MAX_VARYING_VECTORS=9))["max_bases"] == 18
    assert context_mod.gl_limits(_Context(GL_MAX_FRAGMENT_INPUT_COMPONENTS=40))["max_bases"] == 20
    assert context_mod.gl_limits(_Context(GL_MAX_VERTEX_OUTPUT_COMPONENTS=44))["max_bases"] == 22
    assert context_mod.gl_limits(_Context(GL_MAX_ARRAY_TEXTURE_LAYERS=12))["max_bases"] == 12
    assert context_mod.gl_limits(_Context(GL_MAX_FRAGMENT_UNIFORM_COMPONENTS=40))["max_bases"] == 24
    # no GL_MAX_VARYING_VECTORS (core profiles drop it): the output components say
    no_vectors = context_mod.gl_limits(_Context(GL_MAX_VARYING_VECTORS=None))
    assert no_vectors["GL_MAX_VARYING_VECTORS"] == 32
    # each side of the output size binding in turn
    size = context_mod.gl_limits(_Context(GL_MAX_TEXTURE_SIZE=3000))["max_output_size"]
    assert size == (3000, 3000)
    size = context_mod.gl_limits(_Context(GL_MAX_VIEWPORT_DIMS=(2000, 1000)))["max_output_size"]
    assert size == (2000, 1000)
    unnamed = _Context(GL_MAX_FRAMEBUFFER_WIDTH=None, GL_MAX_FRAMEBUFFER_HEIGHT=None)
    assert context_mod.gl_limits(unnamed)["max_output_size"] == (4096, 4096)  # renderbuffer
    unknown = context_mod.gl_limits(_Context(GL_RENDERER=None, GL_VERSION=None))
    assert unknown["GL_RENDERER"] == unknown["GL_VERSION"] == "?"
    for changes in (
        {},
        {"GL_MAX_VERTEX_OUTPUT_COMPONENTS": 44},
        {"GL_MAX_FRAGMENT_INPUT_COMPONENTS": 42},
    ):
        lim = context_mod.gl_limits(_Context(**changes))  # whole numbers, not 10.5 vectors
        assert type(lim["GL_MAX_VARYING_VECTORS"]) is int and type(lim["max_bases"]) is int


def test_each_limit_refusal_is_whole(scene, monkeypatch):
    bs, mesh, _ = scene  # 4 bases of 48 x 40
    real = render_mod.gl_limits

    def limited(**changes):
        def small(ctx):
            lim = real(ctx)
            lim.update(GL_RENDERER="fake", **changes)
            return lim

        monkeypatch.setattr(render_mod, "gl_limits", small)

    def refusal(**kwargs) -> str:
        with pytest.raises(RenderError) as info:
            Renderer(bs, mesh=mesh, **kwargs)
        return str(info.value)

    limited(
        max_bases=3,
        GL_MAX_VERTEX_ATTRIBS=2,
        GL_MAX_VARYING_VECTORS=5,
        GL_MAX_ARRAY_TEXTURE_LAYERS=7,
    )
    assert refusal() == (
        "the base set has 4 bases, this OpenGL context (fake) renders at most 3 in one pass "
        "(vertex attributes 2, varying vectors 5, texture layers 7); use fewer base images"
    )
    limited(GL_MAX_VARYING_VECTORS=2)  # (4 + 1) // 2 + 1 = 3 vectors needed
    assert refusal() == (
        "the base set has 4 bases; this OpenGL context (fake) has 2 varying vectors, so it "
        "blends at most 2 in one pass; use fewer base images"
    )
    limited(GL_MAX_VARYING_VECTORS=3)
    Renderer(bs, mesh=mesh).close()  # exactly enough
    limited(max_texture_size=47)
    assert refusal() == (
        "base images are 48x40, larger than this context's largest texture 47x47; "
        "downscale the base set"
    )
    limited(max_texture_size=48)
    Renderer(bs, mesh=mesh).close()
    limited(max_output_size=(100, 60))
    assert refusal(size=(101, 60)) == (
        "output size 101x60 exceeds this context's largest framebuffer 100x60; choose a "
        "smaller size"
    )
    assert refusal(size=(100, 61)).startswith("output size 100x61 exceeds")
    Renderer(bs, mesh=mesh, size=(100, 60)).close()


# ------------------------------------------------- construction: defaults, checks, failures
def test_renderer_defaults_and_whole_refusals(scene, tmp_path):
    bs, mesh, _ = scene
    with Renderer(bs, mesh=mesh) as r:
        assert r.clear_color == (0.0, 0.0, 0.0) and r.closed is False
    with pytest.raises(InputError) as info:
        Renderer(bs, mesh=mesh, size=(0, 10))
    assert str(info.value) == "size must be two positive integers (width, height), got (0, 10)"
    with pytest.raises(InputError) as info:
        Renderer(bs, mesh=mesh, clear_color=(-1, 0, 0))
    assert str(info.value) == "clear_color must be (r, g, b) in 0..255, got (-1, 0, 0)"
    with pytest.raises(InputError) as info:
        Renderer(bs, mesh=mesh, mouth=[999])
    assert str(info.value) == f"mouth points [999] must be in 0..{len(bs.points[0]) - 1}"


def _one_edge_flipped(tri, points):
    """The triangulation with one inner edge of a convex quad flipped (still a tiling)."""
    simplices = tri.simplices.copy()
    for i, neighbours in enumerate(tri.neighbors):
        for k, j in enumerate(neighbours):
            if j < 0:
                continue
            a = simplices[i][k]  # opposite the shared edge in i
            shared = [v for v in simplices[i] if v != a]
            b = next(v for v in simplices[j] if v not in shared)
            p, q = points[shared[0]], points[shared[1]]
            pa, pb = points[a], points[b]

            def side(u, v, w):
                return np.sign((v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]))

            if side(pa, pb, p) * side(pa, pb, q) < 0:  # the quad is convex: a-b crosses p-q
                simplices[i] = [a, b, shared[0]]
                simplices[j] = [a, b, shared[1]]
                return simplices
    raise AssertionError("no flippable edge")


def test_a_loaded_base_sets_file_and_triangles_are_used(tmp_path, monkeypatch):
    from lipgl.model.baseset import BaseSet
    from lipgl.model.mesh import build_mesh
    from lipgl.testing import tiny_baseset

    plain = tiny_baseset(3, (48, 40))
    from scipy.spatial import Delaunay

    mean = np.asarray(plain.points).mean(axis=0)
    own = _one_edge_flipped(Delaunay(mean), mean)  # a tiling that is not lipgl's own
    path = BaseSet(plain.images, plain.points, plain.labels, own).save(tmp_path / "set")
    loaded = BaseSet.load(path)
    with Renderer(loaded) as r:
        assert r.source == str(path)
        want = build_mesh(np.asarray(loaded.points), (48, 40), loaded.triangles)
        assert np.array_equal(np.asarray(r.mesh.triangles), np.asarray(want.triangles))
        auto = build_mesh(np.asarray(loaded.points), (48, 40))
        assert not np.array_equal(np.asarray(want.triangles), np.asarray(auto.triangles))
    real = render_mod.gl_limits

    def small(ctx):
        return {**real(ctx), "max_texture_size": 32}

    monkeypatch.setattr(render_mod, "gl_limits", small)
    with pytest.raises(RenderError) as info:
        Renderer(loaded)
    assert str(info.value) == (
        f"{path}: base images are 48x40, larger than this context's largest texture 32x32; "
        "downscale the base set"
    )


class _Mesh:
    """A stand-in mesh: the real one's vertices, chosen triangles, optionally reordered."""

    def __init__(self, mesh, triangles, anchors_first=False):
        self._mesh, self.triangles, self.anchors_first = mesh, triangles, anchors_first

    def vertices(self, points):
        v = np.asarray(self._mesh.vertices(points))
        return v[::-1] if self.anchors_first else v


def test_a_mesh_that_breaks_the_renderers_contract_is_named(scene):
    bs, mesh, _ = scene
    count = len(np.asarray(mesh.vertices(bs.points[0])))
    good = np.asarray(mesh.triangles)
    with pytest.raises(RenderError) as info:
        Renderer(bs, mesh=_Mesh(mesh, good, anchors_first=True))
    assert str(info.value) == "mesh.vertices(points) must return the n points first, then anchors"
    for bad in (np.zeros((0, 3), int), good - good.min() - 1, np.where(good == 0, count, good)):
        with pytest.raises(RenderError) as info:
            Renderer(bs, mesh=_Mesh(mesh, bad))
        assert str(info.value) == (
            f"mesh triangles index vertices outside 0..{count - 1}; rebuild the mesh"
        )
    Renderer(bs, mesh=_Mesh(mesh, np.where(good == 0, count - 1, good))).close()  # the last


def test_a_gl_allocation_failure_is_named(scene, monkeypatch):
    bs, mesh, _ = scene

    def fail(self, *args):
        raise MemoryError("out of GL memory")

    monkeypatch.setattr(Renderer, "_build", fail)
    with pytest.raises(RenderError) as info:
        Renderer(bs, mesh=mesh, size=(60, 30))
    assert str(info.value) == (
        "could not create the GL objects for 4 bases of 48x40 pixels at output size 60x30: "
        "MemoryError: out of GL memory; try a smaller output size or fewer/smaller base images"
    )


def test_create_context_asks_for_gl_3_3_and_names_what_it_got(monkeypatch):
    import moderngl

    asked = []

    class Old:
        version_code = 320
        info = {"GL_VERSION": "3.2 old"}
        released = False

        def release(self):
            Old.released = True

    def standalone(**kwargs):
        asked.append(kwargs)
        return Old()

    monkeypatch.setattr(moderngl, "create_standalone_context", standalone)
    with pytest.raises(GLUnavailableError) as info:
        context_mod.create_context("egl")
    assert asked == [{"backend": "egl", "require": 330}] and Old.released
    assert str(info.value) == (
        "the OpenGL context from backend 'egl' has version 3.2 old, lipgl needs 3.3. Fix: "
        + context_mod.GL_FIX
    )
    Old.info = {}
    with pytest.raises(GLUnavailableError, match=r"has version 320, lipgl needs 3\.3"):
        context_mod.create_context("egl")
    Old.version_code = 330
    assert isinstance(context_mod.create_context("egl"), Old)  # 3.3 itself is enough

    def broken(**kwargs):
        raise RuntimeError("no display")

    monkeypatch.setattr(moderngl, "create_standalone_context", broken)
    with pytest.raises(GLUnavailableError) as info:
        context_mod.create_context("x11")
    assert str(info.value) == (
        "could not create a headless OpenGL 3.3 context with backend 'x11': RuntimeError: "
        "no display. Fix: " + context_mod.GL_FIX
    )


def test_no_libegl_is_remembered(monkeypatch):
    monkeypatch.setattr(context_mod, "_egl_lib", None)

    def refuse(name, *args, **kwargs):
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(context_mod.ctypes, "CDLL", refuse)
    assert context_mod.egl_library() is False
    assert context_mod._egl_lib is False


def test_points_of_a_base_set_like_object_may_be_float32(scene):
    """Renderer reads any object with images, points and labels: float32 points (as a
    caller's own arrays may be) draw the same frame as their float64 values."""
    from make_golden import SimpleBaseSet

    bs, mesh, _ = scene
    narrow = SimpleBaseSet(bs.images, np.asarray(bs.points, dtype=np.float32), bs.labels)
    wide = SimpleBaseSet(bs.images, narrow.points.astype(np.float64), bs.labels)
    target = wide.points[1] * 0.5 + wide.points[2] * 0.5
    weights = np.array([0.1, 0.4, 0.4, 0.1])
    with Renderer(narrow, mesh=mesh) as a, Renderer(wide, mesh=mesh) as b:
        assert np.array_equal(a.render(target, weights), b.render(target, weights))


def test_a_shader_that_drops_a_weight_is_refused(monkeypatch):
    """The guard against a damaged fragment shader: one whose loop skips the last base
    keeps M - 1 weights in its uniform array (the compiler drops the unused one)."""
    bs, mesh, _ = grid_scene(m=4)
    real = shaders_mod.load_shader

    def short_loop(name):
        source = real(name)
        return source.replace("j < M;", "j < M - 1;") if name == "blend.frag" else source

    monkeypatch.setattr(render_mod, "load_shader", short_loop)
    with pytest.raises(RenderError) as info:
        Renderer(bs, mesh=mesh)
    assert str(info.value) == "the shader kept 3 of 4 weights; the fragment shader is damaged"


def test_a_loaded_sets_mesh_errors_name_its_file(tmp_path):
    from lipgl.errors import MeshError
    from lipgl.model.baseset import BaseSet
    from lipgl.testing import tiny_baseset

    plain = tiny_baseset(3, (48, 40))
    gappy = np.array([[0, 1, 2]])  # one triangle cannot tile the points' hull
    path = BaseSet(plain.images, plain.points, plain.labels, gappy).save(tmp_path / "set")
    with pytest.raises(MeshError) as info:
        Renderer(BaseSet.load(path))
    assert str(info.value).startswith(f"{path}: the 1 triangles cover ")


def test_any_object_with_images_points_and_labels_renders(scene):
    from types import SimpleNamespace

    bs, mesh, _ = scene
    bare = SimpleNamespace(images=bs.images, points=bs.points, labels=bs.labels)  # no triangles
    with Renderer(bare) as r, Renderer(bs) as full:
        assert r.source is None
        target, weights = bs.points[2], np.eye(4)[2]
        assert np.array_equal(r.render(target, weights), full.render(target, weights))


def test_making_a_renderer_keeps_the_callers_context_current(scene):
    bs, mesh, _ = scene
    lib = context_mod.egl_library()
    with Renderer(bs, mesh=mesh) as first:
        if first.backend != "egl" or not lib:
            pytest.skip("needs the EGL backend")
        with current(first.ctx, first.backend):
            mine = lib.eglGetCurrentContext()
            Renderer(bs, mesh=mesh).close()
            assert lib.eglGetCurrentContext() == mine
