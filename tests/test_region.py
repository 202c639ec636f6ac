"""Region rendering: only some triangles, into their bounding box, same pixels as a whole frame."""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.drive import KeyframeDriver
from lipgl.errors import InputError, RenderError
from lipgl.gl.renderer import Renderer
from lipgl.model.blend import Blend
from lipgl.settings import Settings
from lipgl.synth import Synthesizer
from lipgl.testing import synthetic_baseset


@pytest.fixture(scope="module")
def baseset():
    return synthetic_baseset((160, 128))


def _inner(renderer):
    tri = np.asarray(renderer.mesh.triangles)
    return tri[(tri < renderer.n).all(axis=1)]


def test_region_equals_whole_frame_inside(baseset):
    rng = np.random.default_rng(1)
    with Renderer(baseset) as r:
        region = r.region(_inner(r))
        for j in range(baseset.m):
            w = rng.random(baseset.m)
            w /= w.sum()
            p = baseset.points[j] + rng.normal(0, 0.7, baseset.points[j].shape)
            full = r.render(p, w)
            rgba, (x0, y0, x1, y1) = r.render_region(p, w, region)
            assert rgba.shape == (y1 - y0, x1 - x0, 4)
            covered = rgba[..., 3] > 0
            assert covered.mean() > 0.5
            # identical pixels, not merely close: same pass, same transform, a scissor
            assert np.array_equal(rgba[..., :3][covered], full[y0:y1, x0:x1][covered])
            assert (rgba[..., 3][covered] == 255).all()  # default alpha 1
            # the whole-frame path is unchanged after a region render (alpha reset)
            assert np.array_equal(r.render(p, w), full)


def test_region_over_a_frame_keeps_its_pixels_where_no_triangle_is(baseset):
    rng = np.random.default_rng(2)
    w = np.full(baseset.m, 1.0 / baseset.m)
    under = rng.integers(0, 256, (baseset.size[1], baseset.size[0], 4), dtype=np.uint8)
    under[..., 3] = 0
    with Renderer(baseset) as r:
        region = r.region(_inner(r))
        for j in range(2):
            p = baseset.points[j]
            plain, box = r.render_region(p, w, region)
            over, box2 = r.render_region(p, w, region, under=under)
            x0, y0, x1, y1 = box
            assert box2 == box
            covered = plain[..., 3] > 0
            assert covered.any() and (~covered).any()
            assert np.array_equal(over[covered], plain[covered])  # the region drawn as ever
            assert np.array_equal(over[~covered], under[y0:y1, x0:x1][~covered])
            # the next plain draw clears the box again: nothing of `under` stays behind
            assert np.array_equal(r.render_region(p, w, region)[0], plain)
        with pytest.raises(InputError, match="under must be"):
            r.render_region(baseset.points[0], w, region, under=under[..., :3])


def test_region_alpha_is_interpolated(baseset):
    with Renderer(baseset) as r:
        tri = _inner(r)
        alpha = np.zeros(r.mesh.n_vertices)
        alpha[: r.n] = np.linspace(0.0, 1.0, r.n)
        region = r.region(tri, alpha)
        w = np.full(baseset.m, 1.0 / baseset.m)
        rgba, _ = r.render_region(baseset.points[0], w, region)
        a = rgba[..., 3][rgba[..., 3] > 0]
        assert a.min() < 60 and a.max() > 200 and len(np.unique(a)) > 50


def test_region_bad_input(baseset):
    with Renderer(baseset) as r, Renderer(baseset) as other:
        with pytest.raises(InputError, match="triangles"):
            r.region(np.zeros((0, 3), int))
        with pytest.raises(InputError, match="alpha"):
            r.region(_inner(r), alpha=np.full(r.mesh.n_vertices, 2.0))
        foreign = other.region(_inner(other))
        w = np.full(baseset.m, 1.0 / baseset.m)
        with pytest.raises(InputError, match="this Renderer"):
            r.render_region(baseset.points[0], w, foreign)


def test_region_off_frame_is_empty(baseset):
    with Renderer(baseset) as r:
        region = r.region(_inner(r))
        w = np.full(baseset.m, 1.0 / baseset.m)
        rgba, box = r.render_region(baseset.points[0] + 1000.0, w, region)
        assert rgba.size == 0 and box[0] == box[2]


def test_synthesizer_region_auto(baseset):
    driver = KeyframeDriver([(0.0, baseset.labels[0]), (0.3, baseset.labels[1])], fps=25)
    with Synthesizer(baseset) as full, Synthesizer(baseset, region="auto") as auto:
        steps = list(full.render_steps(full.motion(driver)))
        frames = list(auto.frames(driver))
    assert len(frames) == len(steps) > 3
    assert np.array_equal(frames[0], steps[0].frame)  # the still background, drawn whole
    with Renderer(baseset) as r:
        reg = r.region(_inner(r))
        for step, frame in zip(steps[1:], frames[1:], strict=True):
            rgba, (x0, y0, x1, y1) = r.render_region(step.shape, step.weights, reg)
            covered = rgba[..., 3] > 0
            # inside the face region: the whole-frame render's pixels exactly
            assert np.array_equal(frame[y0:y1, x0:x1][covered], step.frame[y0:y1, x0:x1][covered])
            outside = np.ones(frame.shape[:2], bool)
            outside[y0:y1, x0:x1][covered] = False
            assert np.array_equal(frame[outside], frames[0][outside])  # the still background


def test_synthesizer_region_auto_keeps_a_mouth_blend(baseset):
    # A blend with mouth weights of their own draws the same region pixels either way.
    blend = Blend(mouth=tuple(range(8)), mouth_top=1)
    driver = KeyframeDriver([(0.0, baseset.labels[0]), (0.2, baseset.labels[2])], fps=25)
    with Synthesizer(baseset, settings=Settings(blend=blend)) as full:
        steps = list(full.render_steps(full.motion(driver)))
    with Synthesizer(baseset, settings=Settings(blend=blend), region="auto") as auto:
        frames = list(auto.frames(driver))
    assert steps[1].mouth_weights is not None and len(frames) == len(steps)
    with Renderer(baseset, mouth=blend.mouth) as r:
        reg = r.region(_inner(r))
        for step, frame in zip(steps[1:], frames[1:], strict=True):
            w, mouth = step.weights, step.mouth_weights
            rgba, (x0, y0, x1, y1) = r.render_region(step.shape, w, reg, mouth)
            covered = rgba[..., 3] > 0
            assert np.array_equal(frame[y0:y1, x0:x1][covered], step.frame[y0:y1, x0:x1][covered])


def test_synthesizer_region_bad_value(baseset):
    with pytest.raises(InputError, match="region"):
        Synthesizer(baseset, region="face")


def test_cli_render_region_auto(tmp_path):
    import json

    from lipgl.cli.main import main
    from lipgl.demo import demo_dir
    from lipgl.video import read_frames

    data = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"][:5]
    track = tmp_path / "t.json"
    track.write_text(json.dumps(data))
    out, ref = tmp_path / "auto.mp4", tmp_path / "whole.mp4"
    face = str(demo_dir() / "face_a")
    assert main(["-q", "render", face, str(track), "-o", str(out), "--region", "auto"]) == 0
    assert main(["-q", "render", face, str(track), "-o", str(ref)]) == 0
    a, b = list(read_frames(out)), list(read_frames(ref))
    assert len(a) == len(b) == 5
    # The same pictures up to x264 (whose rate control looks ahead at the other frames).
    assert max(np.abs(x.astype(int) - y).mean() for x, y in zip(a, b, strict=True)) < 2.0


# ------------------------------------------------------------ pinned: box, read, refusals
def _expected_box(points, vertices, scale, size):
    """floor / ceil of the region's vertices (as the GL's 32-bit floats), scaled, clipped."""
    used = np.asarray(points, dtype=np.float32)[vertices].astype(np.float64)
    (sx, sy), (w, h) = scale, size
    x0 = int(np.clip(np.floor(used[:, 0].min() * sx), 0, w))
    x1 = int(np.clip(np.ceil(used[:, 0].max() * sx), 0, w))
    y0 = int(np.clip(np.floor(used[:, 1].min() * sy), 0, h))
    y1 = int(np.clip(np.ceil(used[:, 1].max() * sy), 0, h))
    return x0, y0, max(x0, x1), max(y0, y1)


@pytest.mark.parametrize("shift", [(0.0, 0.0), (-40.0, -30.0), (45.0, 50.0), (-50.0, 40.0)])
def test_region_box_is_its_vertices_bounding_box(baseset, shift):
    """At an output size scaled unequally (0.75 wide, 0.625 high), inside the frame and
    cut by each of its edges; uncovered pixels of the box are transparent black."""
    w = np.full(baseset.m, 1.0 / baseset.m)
    with Renderer(baseset, size=(120, 80)) as r:
        tri = _inner(r)
        region = r.region(tri)
        points = baseset.points[1] + np.asarray(shift)
        rgba, box = r.render_region(points, w, region)
        assert box == _expected_box(points, np.unique(tri), (0.75, 0.625), (120, 80))
        assert rgba.shape == (box[3] - box[1], box[2] - box[0], 4)
        covered = rgba[..., 3] > 0
        assert covered.any() and (~covered).any()
        assert (rgba[~covered] == 0).all()
        full = r.render(points, w)
        x0, y0, x1, y1 = box
        assert np.array_equal(rgba[..., :3][covered], full[y0:y1, x0:x1][covered])


def test_region_reads_the_same_without_the_fast_read_back(baseset):
    """A box away from the origin, read by moderngl and by the ctypes glReadPixels."""
    w = np.full(baseset.m, 1.0 / baseset.m)
    with Renderer(baseset) as r:
        region = r.region(_inner(r))
        points = baseset.points[2] + (9.0, 13.0)
        fast, box = r.render_region(points, w, region)
        assert box[0] > 0 and box[1] > 0 and r._readback is not None
        saved, r._readback = r._readback, None
        try:
            slow, box2 = r.render_region(points, w, region)
        finally:
            r._readback = saved
    assert box2 == box and np.array_equal(fast, slow)


def test_region_refusals_are_whole(baseset):
    w = np.full(baseset.m, 1.0 / baseset.m)
    r = Renderer(baseset)
    with r, Renderer(baseset) as other:
        n_vertices = r.mesh.n_vertices
        tri = _inner(r)
        for bad in (np.zeros((0, 3), int), np.zeros((4, 2), int), np.zeros(3, int)):
            with pytest.raises(InputError) as info:
                r.region(bad)
            assert str(info.value) == (
                f"triangles must be a non-empty (t, 3) array, got {bad.shape}"
            )
        for bad in (tri + 0.0, tri - tri.min() - 1, tri * 0 + n_vertices):
            with pytest.raises(InputError) as info:
                r.region(bad)
            assert str(info.value) == f"triangles must index vertices 0..{n_vertices - 1}"
        r.region(tri * 0 + n_vertices - 1)  # the last vertex is a vertex
        for bad in (
            np.full(n_vertices, 1.001),
            np.full(n_vertices, -0.001),
            np.full(n_vertices, np.nan),
            np.ones(n_vertices - 1),
        ):
            with pytest.raises(InputError) as info:
                r.region(tri, alpha=bad)
            assert str(info.value) == f"alpha must be ({n_vertices},) finite values in [0, 1]"
        r.region(tri, alpha=np.linspace(0.0, 1.0, n_vertices))  # both ends allowed
        with pytest.raises(InputError) as info:
            r.render_region(baseset.points[0], w, other.region(_inner(other)))
        assert str(info.value) == "region must come from this Renderer's region()"
        with pytest.raises(InputError) as info:
            r.render_region(
                baseset.points[0], w, r.region(tri), under=np.zeros((2, 2, 4), np.uint8)
            )
        h, wd = baseset.size[1], baseset.size[0]
        assert str(info.value) == f"under must be a ({h}, {wd}, 4) uint8 frame, got (2, 2, 4) uint8"
    with pytest.raises(RenderError) as info:
        r.region(tri)
    assert str(info.value) == "this Renderer is closed; create a new one to render more frames"


def test_region_off_frame_boxes_stay_on_the_frame(baseset):
    """Wholly right of / below the frame: the empty box at (W, H); left of / above it: at 0."""
    w = np.full(baseset.m, 1.0 / baseset.m)
    width, height = baseset.size
    with Renderer(baseset) as r:
        region = r.region(_inner(r))
        assert r.render_region(baseset.points[0] + 1000.0, w, region)[1] == (
            width,
            height,
            width,
            height,
        )
        rgba, box = r.render_region(baseset.points[0] - 1000.0, w, region)
        assert box == (0, 0, 0, 0) and rgba.shape == (0, 0, 4)


def test_region_repr_and_the_callers_context(baseset):
    from lipgl.gl.context import current, egl_library

    first, second = Renderer(baseset), Renderer(baseset)
    with first, second:
        tri = _inner(second)
        assert repr(second.region(tri)) == f"RenderRegion({len(tri)} triangles)"
        lib = egl_library()
        if first.backend != "egl" or not lib:
            pytest.skip("needs the EGL backend")
        with current(first.ctx, first.backend):
            mine = lib.eglGetCurrentContext()
            second.region(tri)  # made in its own context, then the caller's is back
            assert lib.eglGetCurrentContext() == mine
