"""Region rendering: only some triangles, into their bounding box, same pixels as a whole frame."""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.drive import KeyframeDriver
from lipgl.errors import InputError
from lipgl.gl.renderer import Renderer
from lipgl.model.blend import Blend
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
    with Synthesizer(baseset, blend=blend) as full:
        steps = list(full.render_steps(full.motion(driver)))
    with Synthesizer(baseset, blend=blend, region="auto") as auto:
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
