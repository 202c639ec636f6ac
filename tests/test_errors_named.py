"""Errors found while rendering name where they come from: the frame and the base-set file.

A video of a few hundred frames that fails at frame 217 must say so, and a base
set whose triangles fail only when the renderer meshes them must name its
``baseset.json``. Library messages name Python parameters, never CLI flags.
"""

from __future__ import annotations

import json
import re

import moderngl
import numpy as np
import pytest
from scipy.spatial import Delaunay

from lipgl.drive import Motion
from lipgl.errors import InputError, MeshError, RenderError, TrackError, errors_at
from lipgl.gl import renderer as render_mod
from lipgl.gl.renderer import Renderer
from lipgl.model.baseset import JSON_NAME, BaseSet
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.synth import Synthesizer
from lipgl.testing import tiny_baseset

SIZE = (48, 48)


@pytest.fixture(scope="module")
def tiny() -> BaseSet:
    return tiny_baseset(size=SIZE)


@pytest.fixture
def saved(tiny, tmp_path) -> tuple[BaseSet, str]:
    """``tiny`` saved and read back: (the loaded base set, its json path)."""
    path = tiny.save(tmp_path / "face")
    return BaseSet.load(path.parent), str(path)


def _motion(baseset: BaseSet, bad_frame: int | None = None, T: int = 4) -> Motion:
    """T frames at the bases' own coefficients; ``bad_frame`` is finite but overflows Eq. 3."""
    model = ShapeModel.from_baseset(baseset, method="joint")
    coeffs = model.base_coeffs[np.arange(T) % baseset.m].copy()
    if bad_frame is not None:
        coeffs[bad_frame] = np.finfo(np.float64).max  # finite, but mean + A c is inf
    return Motion(model, coeffs, fps=25)


def _saved_with(tiny, tmp_path, points=None, triangles=None) -> tuple[BaseSet, str]:
    pts = tiny.points if points is None else points
    path = BaseSet(tiny.images, pts, tiny.labels, triangles).save(tmp_path / "bad")
    return BaseSet.load(path.parent), str(path)


# --------------------------------------------------------------------------- BaseSet.source


def test_load_records_the_json_path_outside_equality_and_the_file(tiny, saved, tmp_path):
    loaded, path = saved
    assert loaded.source == path
    assert tiny.source is None  # the constructor works without it
    assert loaded == tiny  # where it was read is not part of the base set
    doc = json.loads((tmp_path / "face" / JSON_NAME).read_text())
    assert "source" not in doc
    again = loaded.save(tmp_path / "copy")
    assert "source" not in json.loads(again.read_text())
    assert BaseSet(tiny.images, tiny.points, tiny.labels, source=tmp_path).source == str(tmp_path)
    with pytest.raises(InputError, match="source must be a path"):
        BaseSet(tiny.images, tiny.points, tiny.labels, source=3)


# --------------------------------------------------------------------------- frames


def test_a_frame_whose_shape_is_not_finite_names_the_frame_and_the_file(saved):
    baseset, path = saved
    with Synthesizer(baseset) as synth:
        frames = synth.frames(_motion(baseset, bad_frame=2))
        next(frames), next(frames)  # frames 0 and 1 are fine
        with pytest.raises(InputError) as info:
            next(frames)
    message = str(info.value)
    assert message.startswith(f"{path}, frame 2: point ")
    assert "is not finite" in message


def test_a_shape_that_overflows_to_inf_names_the_frame_and_the_file(saved):
    """Eq. 3 of finite but huge "paper" coefficients is inf in float64 already."""
    baseset, path = saved
    model = ShapeModel.from_baseset(baseset, method="paper")
    basis = model._basis  # (2n, 2k)
    row = int(np.abs(basis).sum(axis=1).argmax())  # the coordinate that overflows first
    coeffs = np.tile(model.base_coeffs[:1], (3, 1))
    coeffs[1] = np.finfo(np.float64).max * np.sign(basis[row])
    motion = Motion(model, coeffs, fps=25)
    with np.errstate(over="ignore"):
        assert not np.isfinite(model.reconstruct(coeffs[1])).all()
    with Synthesizer(baseset) as synth, np.errstate(over="ignore"):
        with pytest.raises(InputError, match=rf"^{re.escape(path)}, frame 1: point \d+ is not"):
            list(synth.frames(motion))


def test_a_frame_error_without_a_file_names_the_frame(tiny):
    with Synthesizer(tiny) as synth:
        with pytest.raises(InputError, match=r"^frame 3: point \d+ is not finite"):
            list(synth.frames(_motion(tiny, bad_frame=3)))


def test_invalid_weights_name_the_frame_and_the_file(saved, monkeypatch):
    baseset, path = saved
    motion = _motion(baseset)
    good = motion.model.texture_weights

    def weights(c, power=1.0):
        w = good(c, power=power)
        return np.full_like(w, np.nan) if np.array_equal(c, motion.coeffs[1]) else w

    monkeypatch.setattr(motion.model, "texture_weights", weights)
    with Synthesizer(baseset) as synth:
        with pytest.raises(InputError) as info:
            list(synth.frames(motion))
    assert str(info.value).startswith(f"{path}, frame 1: weight 0 (base 'A')")


def test_a_gl_error_is_a_render_error_naming_the_frame(saved):
    baseset, path = saved
    with Synthesizer(baseset) as synth:
        steps = synth.render_steps(_motion(baseset))
        next(steps)
        vao = synth.renderer.vao

        class Failing:
            def render(self):
                raise moderngl.Error("GL_OUT_OF_MEMORY")

            def __getattr__(self, name):
                return getattr(vao, name)

        synth.renderer.vao = Failing()
        try:
            with pytest.raises(RenderError) as info:
                next(steps)
        finally:
            synth.renderer.vao = vao
    message = str(info.value)
    assert message.startswith(f"{path}, frame 1: the GL draw failed: Error: ")
    assert "GL_OUT_OF_MEMORY" in message
    assert isinstance(info.value.__cause__, moderngl.Error)


def test_valid_frames_are_unchanged_by_the_naming(saved, tiny):
    """The loaded base set (with a source) draws the same frames as the one in memory."""
    baseset, _ = saved
    with Synthesizer(baseset) as a, Synthesizer(tiny) as b:
        ours, plain = a.frames(_motion(baseset)), b.frames(_motion(tiny))
        for x, y in zip(ours, plain, strict=True):
            np.testing.assert_array_equal(x, y)


def test_points_beyond_float32_are_refused_not_drawn_as_inf(tiny):
    """1e39 is a finite float64 but an inf GL vertex: refused like NaN, not drawn."""
    points = tiny.points[0].copy()
    points[3] = (1e39, 10.0)
    with Renderer(tiny) as renderer:
        with pytest.raises(InputError, match=r"^point 3 is not finite as a 32-bit float"):
            renderer.render(points, np.eye(tiny.m)[0])
        np.testing.assert_array_equal(  # the refused frame leaves nothing behind
            renderer.render(tiny.points[0], np.eye(tiny.m)[0]),
            Renderer(tiny).render(tiny.points[0], np.eye(tiny.m)[0]),
        )


def test_a_context_limit_names_the_file(saved, monkeypatch):
    baseset, path = saved
    real = render_mod.gl_limits

    def small(ctx):
        limits = real(ctx)
        limits["max_texture_size"] = 32  # the images are 48 x 48
        return limits

    monkeypatch.setattr(render_mod, "gl_limits", small)
    with pytest.raises(RenderError, match=rf"^{re.escape(path)}: base images are 48x48"):
        Renderer(baseset)


def test_errors_at_keeps_the_class_and_leaves_other_errors_alone():
    with pytest.raises(MeshError, match=r"^here: bad$"):
        with errors_at("here"):
            raise MeshError("bad")
    with pytest.raises(MeshError, match=r"^bad$"):
        with errors_at(None):
            raise MeshError("bad")
    with pytest.raises(KeyError):
        with errors_at("here"):
            raise KeyError("not lipgl's")


# --------------------------------------------------------------------------- meshes


def test_user_triangles_that_fail_at_render_time_name_the_file(tiny, tmp_path):
    baseset, path = _saved_with(tiny, tmp_path, triangles=[[0, 1, 2]])  # leaves gaps
    with pytest.raises(MeshError) as info:
        Renderer(baseset)
    assert str(info.value).startswith(f"{path}: the 1 triangles cover ")
    with Synthesizer(baseset) as synth:
        with pytest.raises(MeshError, match=re.escape(path)):
            synth.frames(_motion(baseset))


def test_overlapping_triangles_name_the_file(tiny, tmp_path):
    tri = Delaunay(tiny.points.mean(axis=0)).simplices
    baseset, path = _saved_with(tiny, tmp_path, triangles=np.concatenate([tri, tri[:1]]))
    with pytest.raises(MeshError, match=rf"^{re.escape(path)}: triangles 0 and \d+ overlap"):
        Renderer(baseset)


def test_an_automatic_mesh_that_fails_names_the_file(tiny, tmp_path):
    points = tiny.points.copy()
    points[:, 1] = points[:, 0]  # points 0 and 1 coincide in every base
    baseset, path = _saved_with(tiny, tmp_path, points=points)
    with pytest.raises(MeshError, match=rf"^{re.escape(path)}: mean points 0 and 1 coincide"):
        Renderer(baseset)


def test_a_base_set_in_memory_keeps_the_plain_mesh_message(tiny):
    bad = BaseSet(tiny.images, tiny.points, tiny.labels, [[0, 1, 2]])
    with pytest.raises(MeshError, match=r"^the 1 triangles cover "):
        Renderer(bad)


# --------------------------------------------------------------------------- parameters


def test_track_size_message_names_the_parameter_not_the_flag(tiny):
    track = Track.from_shapes(tiny.points[:2], np.arange(tiny.n), fps=25, image_size=(96, 96))
    with pytest.raises(TrackError) as info:
        track.check_baseset(tiny)
    message = str(info.value)
    assert "align=True" in message
    assert "--" not in message
