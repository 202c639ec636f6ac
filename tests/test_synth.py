"""Tests of lipgl.synth.Synthesizer: fit -> reconstruct -> weights -> one GL pass per frame."""

from __future__ import annotations

import types
import warnings

import numpy as np
import pytest
from reference_raster import psnr, reference_render

from lipgl.drive.base import Motion
from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver
from lipgl.errors import FitError, InputError, LipglWarning, RenderError, TrackError
from lipgl.gl import renderer as render_mod
from lipgl.model.baseset import BaseSet
from lipgl.model.blend import Blend, blend_weights, gap_distances, inverse_distance, keep_top
from lipgl.model.mesh import build_mesh
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.settings import Settings
from lipgl.synth import Synthesizer, motion_steps
from lipgl.testing import LIP_INDICES, tiny_baseset
from lipgl.video import probe


@pytest.fixture(scope="module")
def face_a():
    return tiny_baseset(m=6, size=(64, 64), seed=0)


@pytest.fixture(scope="module")
def face_b():
    return tiny_baseset(m=6, size=(48, 56), n=40, seed=1)  # another person, size, n


def max_diff(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.abs(a.astype(int) - b.astype(int)).max())


def weights_of(synth: Synthesizer, source) -> np.ndarray:
    """(T, m) the face weights the Synthesizer draws ``source`` with, without drawing it."""
    motion = synth.motion(source)
    rule = synth.blend if synth.blend is not None else motion.blend
    return np.stack([step[3] for step in motion_steps(motion, synth.power, rule)])


def test_track_of_the_bases_reproduces_every_base_image(face_a):
    """10 tracked lip points, joint model, no smoothing: frame t is base t's image."""
    track = Track.from_shapes(face_a.points, LIP_INDICES, fps=25.0)
    with Synthesizer(face_a, settings=Settings(method="joint", smooth=0.0)) as synth:
        frames = list(synth.frames(track))
        weights = weights_of(synth, track)
    assert len(frames) == face_a.m
    np.testing.assert_allclose(weights, np.eye(face_a.m), atol=1e-9)
    for j, frame in enumerate(frames):
        assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
        assert max_diff(frame, face_a.images[j]) <= 1, face_a.labels[j]


def test_paper_method_with_all_points_is_exact(face_a):
    track = Track.from_shapes(face_a.points, np.arange(face_a.n), fps=25.0)
    with Synthesizer(face_a, settings=Settings(smooth=0.0)) as synth:
        np.testing.assert_allclose(synth.motion(track).shapes(), face_a.points, atol=1e-8)
        for j, frame in enumerate(synth.frames(track)):
            assert max_diff(frame, face_a.images[j]) <= 1


def test_k_none_is_the_largest_stable_k_the_track_supports(face_a):
    """A 10-point track works out of the box with the paper's model (rank 12 here)."""
    track = Track.from_shapes(face_a.points, LIP_INDICES, fps=25.0)
    full = ShapeModel.from_baseset(face_a)
    expected = full.default_fit_components(LIP_INDICES)
    assert 0 < expected <= full.max_fit_components(LIP_INDICES) < full.rank
    with (
        Synthesizer(face_a, settings=Settings(method="paper")) as synth,
        pytest.warns(LipglWarning, match=f"k={expected}"),  # fewer than the points determine
    ):
        motion = synth.motion(track)
        assert motion.model.k == expected
        assert motion.coeffs.shape == (track.T, motion.model.n_coeffs)
        shapes = motion.shapes()
    assert shapes.shape == (track.T, face_a.n, 2)
    # the fitted shapes follow the tracked points (a smoothed, k-truncated fit)
    assert np.abs(shapes[:, LIP_INDICES] - track.points).mean() < 2.0


def test_explicit_k_is_used(face_a):
    track = Track.from_shapes(face_a.points, LIP_INDICES, fps=25.0)
    with Synthesizer(face_a, settings=Settings(k=3, method="joint")) as synth:
        assert synth.motion(track).coeffs.shape == (track.T, 3)


def test_frames_stream_one_render_per_frame(face_a, monkeypatch):
    """frames() fits up front but renders only as frames are taken."""
    calls = []
    original = render_mod.Renderer.render

    def counting(self, points, weights):
        calls.append(1)
        return original(self, points, weights)

    monkeypatch.setattr(render_mod.Renderer, "render", counting)
    shapes = np.repeat(face_a.points, 5, axis=0)  # 30 frames
    track = Track.from_shapes(shapes, LIP_INDICES, fps=25.0)
    with Synthesizer(face_a) as synth:
        frames = synth.frames(track)
        assert isinstance(frames, types.GeneratorType)
        assert calls == []
        first = next(frames)
        assert len(calls) == 1 and first.shape == (64, 64, 3)
        rest = sum(1 for _ in frames)
    assert rest == track.T - 1 and len(calls) == track.T


def test_renderer_is_lazy_and_reused(face_a):
    track = Track.from_shapes(face_a.points[:2], LIP_INDICES, fps=25.0)
    with Synthesizer(face_a) as synth:
        synth.motion(track)
        assert synth._renderer is None  # the math needs no GL
        list(synth.frames(track))
        renderer = synth.renderer
        list(synth.frames(track))
        assert synth.renderer is renderer
    assert renderer.closed


def test_output_size(face_a):
    track = Track.from_shapes(face_a.points[:1], LIP_INDICES, fps=25.0)
    with Synthesizer(face_a, size=(96, 80)) as synth:
        (frame,) = list(synth.frames(track))
    assert frame.shape == (80, 96, 3)


def test_transfer_carries_base_shapes_by_label(face_a, face_b):
    """Experiment B: A's base "U" motion becomes B's base "U" frame."""
    assert face_b.n != face_a.n  # the paper: 32 points on person A, 52 on person B
    order = [face_a.index(label) for label in ("U", "A", "N")]
    track = Track.from_shapes(face_a.points[order], np.arange(face_a.n), fps=25.0)
    drive = TransferDriver(face_a, TrackDriver(track, smooth=0.0))
    assert drive.source_motion().model.n == face_a.n  # fitted on A's model, drawn on B's
    with Synthesizer(face_b) as synth:
        motion = synth.motion(drive)
        assert motion.model.n == face_b.n
        shapes = motion.shapes()
        frames = list(synth.frames(drive))
    for t, label in enumerate(("U", "A", "N")):
        j = face_b.index(label)
        np.testing.assert_allclose(shapes[t], face_b.points[j], atol=1e-6)
        assert frames[t].shape == (56, 48, 3)
        assert max_diff(frames[t], face_b.images[j]) <= 1, label


def test_transfer_with_ten_points(face_a, face_b):
    track = Track.from_shapes(face_a.points, LIP_INDICES, fps=25.0)
    with Synthesizer(face_b) as synth:
        frames = list(synth.frames(TransferDriver(face_a, TrackDriver(track, smooth=0.0))))
    for j, frame in enumerate(frames):
        assert max_diff(frame, face_b.images[j]) <= 1


def test_transfer_needs_the_same_labels(face_a):
    other = BaseSet(face_a.images[:4], face_a.points[:4], ("A", "I", "U", "X"))
    drive = TransferDriver(face_a, TrackDriver(Track.from_shapes(face_a.points, LIP_INDICES, 25)))
    with Synthesizer(other) as synth, pytest.raises(InputError, match="labels"):
        synth.frames(drive)


def test_a_motion_of_projected_shapes_draws_them_with_fig1_weights(face_a):
    model = ShapeModel.from_baseset(face_a, method="paper")
    mid = 0.5 * (face_a.points[0] + face_a.points[1])
    shapes = np.concatenate([face_a.points, mid[None]])
    motion = Motion(model, np.stack([model.project(p) for p in shapes]), 25.0)
    with Synthesizer(face_a, settings=Settings(method="paper", power=1.0)) as synth:
        frames = list(synth.frames(motion))
        for j in range(face_a.m):
            assert max_diff(frames[j], face_a.images[j]) <= 1
        w = model.texture_weights(model.project(mid), power=1.0)
        np.testing.assert_array_equal(frames[-1], synth.renderer.render(mid, w))


def test_track_for_another_base_set_is_refused(face_a):
    track = Track(np.zeros((2, 3, 2)) + 10.0, np.array([0, 1, 40]), fps=25.0)
    with Synthesizer(face_a) as synth:
        with pytest.raises(TrackError, match="40"):
            synth.frames(track)


def test_too_few_points_is_a_fit_error(face_a):
    """One tracked point cannot determine the explicit k = 5 of the joint model."""
    track = Track.from_shapes(face_a.points, [3], fps=25.0)
    with Synthesizer(face_a, settings=Settings(k=5, method="joint")) as synth:
        with pytest.raises(FitError):
            synth.frames(track)


def test_fit_errors_surface_when_frames_is_called(face_a):
    """Not at the first next(): a caller that only builds the iterator sees it."""
    shapes = face_a.points.copy()
    track = Track.from_shapes(shapes, [3], fps=25.0)
    with Synthesizer(face_a, settings=Settings(k=5, method="joint")) as synth:
        with pytest.raises(FitError):
            synth.frames(track)  # no next() needed


def test_close_is_idempotent_and_closed_synthesizer_refuses(face_a):
    track = Track.from_shapes(face_a.points[:1], LIP_INDICES, fps=25.0)
    synth = Synthesizer(face_a)
    next(synth.frames(track))
    renderer = synth.renderer
    synth.close()
    synth.close()
    assert renderer.closed
    with pytest.raises(RenderError, match="closed"):
        synth.frames(track)
    with pytest.raises(RenderError, match="closed"):
        model = ShapeModel.from_baseset(face_a)
        synth.render_steps(Motion(model, np.zeros((1, model.n_coeffs)), 25.0))


def test_two_synthesizers_interleaved(face_a, face_b):
    """As the demo does: experiments A and B streamed side by side."""
    track = Track.from_shapes(face_a.points, np.arange(face_a.n), fps=25.0)
    with (
        Synthesizer(face_a, settings=Settings(smooth=0.0)) as synth_a,
        Synthesizer(face_b) as synth_b,
    ):
        carried = TransferDriver(face_a, TrackDriver(track, smooth=0.0))
        for j, (fa, fb) in enumerate(
            zip(synth_a.frames(track), synth_b.frames(carried), strict=True)
        ):
            assert max_diff(fa, face_a.images[j]) <= 1
            assert max_diff(fb, face_b.images[face_b.index(face_a.labels[j])]) <= 1


# --------------------------------------------------------------------------- README

# The Python example proposed for the README (the lead keeps the README's copy in
# sync with this one). It needs a base set folder face/ and a track file, which
# the test writes from the synthetic faces first.
README_EXAMPLE = """
import numpy as np
import lipgl

bases = lipgl.BaseSet.load("face")               # m base images + n points each
track = lipgl.Track.load("talk.track.json")      # p tracked points per frame

# One frame: the mouth half way between bases A and O, blended half and half,
# drawn in ONE headless GL pass.
a, o = bases.index("A"), bases.index("O")
weights = np.zeros(bases.m)
weights[[a, o]] = 0.5
with lipgl.Renderer(bases) as renderer:
    frame = renderer.render(0.5 * (bases.points[a] + bases.points[o]), weights)
print(frame.shape, frame.dtype)                  # (H, W, 3) uint8

# A sequence: fit each frame's points (Sec. 3), weights from Fig. 1, stream to MP4.
with lipgl.Synthesizer(bases) as synth:
    lipgl.write_video("talk.mp4", synth.frames(track), fps=track.fps)
"""


def test_readme_example_runs(tmp_path, monkeypatch, face_a):
    face_a.save(tmp_path / "face")
    shapes = np.repeat(face_a.points, 2, axis=0)
    Track.from_shapes(shapes, LIP_INDICES, fps=25.0).save(tmp_path / "talk.track.json")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(README_EXAMPLE, "README example", "exec"), namespace)
    frame = namespace["frame"]
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8

    info = probe(tmp_path / "talk.mp4")
    assert info["frames"] == 12 and (info["width"], info["height"]) == (64, 64)


# --------------------------------------------------------------------------- options


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"settings": Settings(power=-1.0)}, "power"),
        ({"settings": Settings(power="strong")}, "power"),
        ({"settings": {"power": 3.0}}, "settings must be"),
        ({"size": (0, 10)}, "size"),
        ({"region": "face"}, "region"),
    ],
)
def test_bad_options_fail_at_construction(face_a, kwargs, match):
    with pytest.raises(InputError, match=match):
        Synthesizer(face_a, **kwargs)


@pytest.mark.parametrize(
    "settings, match",
    [(Settings(k=99), "k=99 is out of range"), (Settings(method="magic"), "method")],
)
def test_bad_fit_settings_fail_when_the_track_is_driven(face_a, settings, match):
    track = Track.from_shapes(face_a.points, LIP_INDICES, fps=25.0)
    with Synthesizer(face_a, settings=settings) as synth, pytest.raises(InputError, match=match):
        synth.frames(track)


def test_the_track_is_checked_before_it_is_fitted(face_a):
    track = Track(np.zeros((2, 2, 2)) + 10.0, np.array([0, 40]), fps=25.0)
    with Synthesizer(face_a) as synth:
        with pytest.raises(TrackError, match="40"):
            synth.motion(track)


@pytest.mark.parametrize("ridge", [1.0, 4.0])
def test_ridge_lets_a_single_point_drive_all_components(face_a, ridge):
    """One tracked point, all components: the fit is the MAP estimate under the bases'
    Gaussian prior, and each frame draws that fit with Fig. 1's weights."""
    track = Track.from_shapes(face_a.points, [3], fps=25.0)
    drive = TrackDriver(track, method="joint", ridge=ridge, smooth=0.0)
    with Synthesizer(face_a, settings=Settings(power=3.0)) as synth:
        motion = synth.motion(drive)
        fit_model, coeffs, shapes = motion.model, motion.coeffs, motion.shapes()
        assert fit_model.k == fit_model.rank
        frames = list(synth.frames(drive))
    assert coeffs.shape == (face_a.m, fit_model.k) and len(frames) == face_a.m
    # c minimises |A c - b|^2 + ridge * sum_i (c_i - mu_i)^2 / var_i: A the x and y rows
    # of point 3 in the components, b the tracked point minus the mean shape's, mu and
    # var (ddof 1) those of the bases' coefficients. At the minimum the gradient
    # A^T (A c - b) + ridge (c - mu) / var is zero (checked, not solved again).
    n = face_a.n
    a = fit_model.components[:, [3, 3 + n]].T  # (2, k)
    mu = fit_model.base_coeffs.mean(axis=0)
    var = fit_model.base_coeffs.var(axis=0, ddof=1)
    for t, c in enumerate(coeffs):
        b = track.points[t, 0] - fit_model.mean_shape[3]
        data_term, prior_term = a.T @ (a @ c - b), ridge * (c - mu) / var
        scale = 1.0 + np.abs(data_term).max() + np.abs(prior_term).max()
        assert np.abs(data_term + prior_term).max() <= 1e-9 * scale, t
        # The prior pulls point 3 toward the mean shape's (mu = 0 here): the objective at c
        # is at most its value at mu, so the fitted point is nearer the tracked one than
        # the mean shape's point is, and (ridge > 0) not on it.
        miss = np.linalg.norm(shapes[t, 3] - track.points[t, 0])
        assert 0 < miss < np.linalg.norm(fit_model.mean_shape[3] - track.points[t, 0])
    np.testing.assert_allclose(shapes, fit_model.reconstruct(coeffs), atol=1e-9)
    # Each frame: that shape, drawn with Fig. 1's weights (numpy reference, not GL).
    d = np.linalg.norm(coeffs[:, None] - fit_model.base_coeffs[None], axis=-1)
    weights = d**-3.0 / (d**-3.0).sum(axis=1, keepdims=True)
    mesh = build_mesh(face_a.points, face_a.size, face_a.triangles)
    base_vertices = np.stack([mesh.vertices(p) for p in face_a.points])
    for t, frame in enumerate(frames):
        want = reference_render(
            face_a.images, base_vertices, mesh.vertices(shapes[t]), mesh.triangles, weights[t]
        )
        assert psnr(frame, want) >= 50.0, f"frame {t}: PSNR {psnr(frame, want):.1f} dB"


def test_power_changes_the_weights(face_a):
    mid = 0.7 * face_a.points[0] + 0.3 * face_a.points[1]
    track = Track.from_shapes(mid[None], np.arange(face_a.n), fps=25.0)
    with (
        Synthesizer(face_a, settings=Settings(power=1.0)) as s1,
        Synthesizer(face_a, settings=Settings(power=4.0)) as s4,
    ):
        w1, w4 = weights_of(s1, track)[0], weights_of(s4, track)[0]
    assert np.argmax(w1) == np.argmax(w4) == 0 and w4[0] > w1[0]


def test_lowered_default_k_is_warned_about():
    face = tiny_baseset()
    track = Track.from_shapes(face.points, LIP_INDICES, fps=25.0)
    model = ShapeModel.from_baseset(face)
    # the paper's model on 10 lip points: determined k is not the stable one
    assert model.default_fit_components(LIP_INDICES) < model.max_fit_components(LIP_INDICES)
    with (
        Synthesizer(face, settings=Settings(method="paper")) as synth,
        pytest.warns(LipglWarning, match="method='joint'"),
    ):
        synth.motion(track)
    joint = ShapeModel.from_baseset(face, method="joint")
    assert joint.default_fit_components(LIP_INDICES) == joint.max_fit_components(LIP_INDICES)
    with Synthesizer(face, settings=Settings(method="joint")) as synth, warnings.catch_warnings():
        warnings.simplefilter("error", LipglWarning)
        synth.motion(track)  # nothing to say


# ------------------------------------------------------------------ blend rules


def _drive(face, t=0.35):
    """A motion between bases 0 and 1, and on to base 2: weights spread over several bases."""
    model = ShapeModel.from_baseset(face, method="joint")
    shapes = [
        (1 - t) * face.points[0] + t * face.points[1],
        0.5 * (face.points[1] + face.points[2]),
    ]
    return model, np.stack([model.project(s) for s in shapes])


def test_inverse_distance_and_keep_top_by_hand():
    np.testing.assert_allclose(
        inverse_distance(np.array([1.0, 2.0, 4.0]), 1.0), [4 / 7, 2 / 7, 1 / 7]
    )
    np.testing.assert_allclose(inverse_distance(np.array([3.0, 0.0, 1.0]), 2.0), [0, 1, 0])
    np.testing.assert_allclose(keep_top(np.array([0.2, 0.5, 0.3]), 2), [0, 0.625, 0.375])
    np.testing.assert_allclose(keep_top(np.array([0.2, 0.5, 0.3]), 1), [0, 1, 0])
    np.testing.assert_allclose(keep_top(np.array([0.2, 0.5, 0.3]), None), [0.2, 0.5, 0.3])


def test_blend_weights_follow_the_rule(face_a):
    model, coeffs = _drive(face_a)
    c = coeffs[0]
    paper = model.texture_weights(c, power=3.0)
    w, mouth = blend_weights(Blend(), model, c, 3.0)
    assert mouth is None and np.array_equal(w, paper)
    w, mouth = blend_weights(Blend(mouth=(0, 1), mouth_power=8.0), model, c, 3.0)
    assert np.array_equal(w, paper)  # the face keeps the paper's weights
    np.testing.assert_allclose(mouth, model.texture_weights(c, power=8.0))
    w, mouth = blend_weights(Blend(top=2), model, c, 3.0)
    assert mouth is None and (w > 0).sum() == 2 and w.sum() == pytest.approx(1.0)
    assert set(np.flatnonzero(w)) == set(np.argsort(-paper)[:2])
    # distances on some points only: at base 3's own shape those points say base 3
    at_base = model.project(face_a.points[3])
    _, mouth = blend_weights(Blend(mouth=(0,), mouth_points=(0, 2, 4)), model, at_base, 3.0)
    np.testing.assert_allclose(mouth, np.eye(face_a.m)[3], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"top": 0}, "top"),
        ({"mouth_top": 1.5, "mouth": (1,)}, "mouth_top"),
        ({"power": -1.0}, "power"),
        ({"mouth_power": float("nan"), "mouth": (1,)}, "mouth_power"),
        ({"mouth_power": 4.0}, "need mouth="),
        ({"mouth": (-1,)}, "mouth"),
        ({"mouth": (1,), "mouth_gaps": ((0, 1, 2),)}, "point pairs"),
        ({"mouth": (1,), "mouth_gaps": ((0, -1),)}, "mouth_gaps"),
        ({"mouth": (1,), "mouth_gaps": ((0, 1),), "mouth_points": (0,)}, "not both"),
        ({"mouth_gaps": ((0, 1),)}, "need mouth="),
    ],
)
def test_bad_blend_rules_are_refused(kwargs, match):
    with pytest.raises(InputError, match=match):
        Blend(**kwargs)


def test_gap_distances_by_hand():
    bases = np.zeros((2, 4, 2))
    bases[:, 1, 1] = [2.0, 6.0]  # point 1 sits 2 and 6 px below point 0
    bases[:, 3, 0] = [1.0, 1.0]  # points 2 and 3: 1 px apart in both
    shape = np.zeros((4, 2))
    shape[1, 1], shape[3, 0] = 5.0, 4.0
    # gaps (5, 4) against (2, 1) and (6, 1): rms of (3, 3) and of (1, 3)
    np.testing.assert_allclose(gap_distances(shape, bases, ((0, 1), (2, 3))), [3.0, np.sqrt(5.0)])


def test_mouth_gaps_give_the_mouth_to_the_bases_open_as_far(face_a):
    model, coeffs = _drive(face_a)
    pairs = ((int(LIP_INDICES[1]), int(LIP_INDICES[-1])),)
    rule = Blend(mouth=(0,), mouth_gaps=pairs)
    shape = face_a.points[0].copy()
    a, b = pairs[0]
    # this shape's gap is base 2's, wherever its other points are
    shape[b] = shape[a] + (face_a.points[2][b] - face_a.points[2][a])
    w, mouth = blend_weights(rule, model, coeffs[0], 3.0, shape=shape)
    assert np.array_equal(w, model.texture_weights(coeffs[0], power=3.0))
    gaps = np.linalg.norm(face_a.points[:, a] - face_a.points[:, b], axis=-1)
    assert len(np.unique(np.round(gaps, 6))) == face_a.m  # the bases' gaps all differ
    np.testing.assert_allclose(mouth, np.eye(face_a.m)[2], atol=1e-12)


def test_synthesizer_refuses_a_blend_for_other_points(face_a):
    with pytest.raises(InputError, match="out of range"):
        Synthesizer(face_a, settings=Settings(blend=Blend(mouth=(0, face_a.n))))
    with pytest.raises(InputError, match="mouth_gaps indices"):
        Synthesizer(face_a, settings=Settings(blend=Blend(mouth=(0,), mouth_gaps=((0, face_a.n),))))
    with pytest.raises(InputError, match="blend must be"):
        Synthesizer(face_a, settings=Settings(blend={"top": 2}))


def test_paper_blend_draws_the_paper_frames(face_a):
    model, coeffs = _drive(face_a)
    motion = Motion(model, coeffs, 25.0)
    with Synthesizer(face_a, settings=Settings(method="joint", power=3.0)) as plain:
        want = [(s.weights, s.frame) for s in plain.render_steps(motion)]
    with Synthesizer(face_a, settings=Settings(method="joint", power=3.0, blend=Blend())) as synth:
        got = list(synth.render_steps(motion))
    for (w, frame), step in zip(want, got, strict=True):
        assert np.array_equal(step.weights, w) and step.mouth_weights is None
        assert np.array_equal(step.frame, frame)


def test_mouth_blend_frames_are_the_renderers_with_both_weight_vectors(face_a):
    """What experiments/mouth.py relies on: the loop draws blend_weights' two vectors."""
    model, coeffs = _drive(face_a)
    motion = Motion(model, coeffs, 25.0)
    rule = Blend(mouth=tuple(int(i) for i in LIP_INDICES), mouth_top=1)
    with Synthesizer(face_a, settings=Settings(method="joint", power=3.0, blend=rule)) as synth:
        steps = list(synth.render_steps(motion))
    with render_mod.Renderer(face_a, mouth=rule.mouth) as r, render_mod.Renderer(face_a) as plain:
        for step, c in zip(steps, coeffs, strict=True):
            w, mouth = blend_weights(rule, model, c, 3.0, shape=step.shape)
            assert np.array_equal(step.weights, model.texture_weights(c, power=3.0))
            assert np.array_equal(step.mouth_weights, mouth) and mouth.max() == 1.0
            assert np.array_equal(step.frame, r.render(step.shape, w, mouth))
            # and the mouth took the nearest base alone: the frame differs from the paper's
            assert max_diff(step.frame, plain.render(step.shape, w)) > 3


def test_weights_are_the_drawn_face_weights_under_a_blend(face_a):
    track = Track.from_shapes(face_a.points * 0.5 + face_a.points[::-1] * 0.5, LIP_INDICES, 25.0)
    with Synthesizer(
        face_a, settings=Settings(method="joint", power=3.0, blend=Blend(top=2))
    ) as synth:
        weights = weights_of(synth, track)
        steps = list(synth.render_steps(synth.motion(track)))
    assert weights.shape == (face_a.m, face_a.m) and ((weights > 0).sum(axis=1) <= 2).all()
    assert np.array_equal(weights, np.stack([s.weights for s in steps]))


def test_region_auto_draws_the_mouth_blend_like_whole_frames(face_a):
    model, coeffs = _drive(face_a)
    motion = Motion(model, coeffs, 25.0)
    rule = Blend(mouth=tuple(int(i) for i in LIP_INDICES), mouth_power=12.0)
    with Synthesizer(face_a, settings=Settings(method="joint", blend=rule)) as whole:
        want = list(whole.frames(motion))
    with Synthesizer(
        face_a, settings=Settings(method="joint", blend=rule), region="auto"
    ) as region:
        got = list(region.frames(motion))
    # frame 0 is drawn whole; a later frame redraws the face region (the mouth inside it)
    # with the same two weight vectors, and keeps frame 0's pixels elsewhere
    assert np.array_equal(got[0], want[0])
    differ = (got[1] != want[1]).any(axis=2)
    assert np.array_equal(got[1][differ], got[0][differ])
    redrawn = (got[1] != got[0]).any(axis=2)  # the region did move: it is not frame 0 again
    assert redrawn.sum() > 100 and not (redrawn & differ).any()


def test_a_motion_draws_its_own_points_with_its_own_mouth_rule(face_a):
    model, coeffs = _drive(face_a)
    rng = np.random.default_rng(5)
    points = model.reconstruct(coeffs) + rng.uniform(-1.0, 1.0, (len(coeffs), face_a.n, 2))
    pairs = ((int(LIP_INDICES[1]), int(LIP_INDICES[-1])),)
    rule = Blend(mouth=tuple(int(i) for i in LIP_INDICES), mouth_gaps=pairs)
    own = Motion(model, coeffs, 25.0, points=points, blend=rule)
    plain = Motion(model, coeffs, 25.0)
    assert np.array_equal(own.shapes(), points) and np.array_equal(own.shape(1), points[1])
    with Synthesizer(face_a, settings=Settings(method="joint", power=3.0)) as synth:
        steps = list(synth.render_steps(own))
        after = list(synth.frames(plain))  # the mouth rule does not stay behind
    with render_mod.Renderer(face_a, mouth=rule.mouth) as r, render_mod.Renderer(face_a) as bare:
        for step, c, p in zip(steps, coeffs, points, strict=True):
            w, mouth = blend_weights(rule, model, c, 3.0, shape=p)
            assert np.array_equal(step.shape, p) and np.array_equal(step.mouth_weights, mouth)
            assert np.array_equal(step.frame, r.render(p, w, mouth))
        for frame, shape, c in zip(after, model.reconstruct(coeffs), coeffs, strict=True):
            assert np.array_equal(frame, bare.render(shape, model.texture_weights(c, power=3.0)))
    # a Synthesizer's own blend wins over the motion's
    with Synthesizer(
        face_a, settings=Settings(method="joint", power=3.0, blend=Blend(top=1))
    ) as synth:
        assert all(s.mouth_weights is None for s in synth.render_steps(own))


def test_motion_points_are_checked_and_stay_on_their_base_set(face_a):
    model, coeffs = _drive(face_a)
    shapes = model.reconstruct(coeffs)
    with pytest.raises(InputError, match=r"motion points must be \(2, "):
        Motion(model, coeffs, 25.0, points=shapes[:, :-1])
    bad = shapes.copy()
    bad[1, 3, 0] = np.nan
    with pytest.raises(InputError, match="frame 1"):
        Motion(model, coeffs, 25.0, points=bad)
    with pytest.raises(InputError, match="blend must be"):
        Motion(model, coeffs, 25.0, blend={"top": 1})
    motion = Motion(model, coeffs, 25.0, points=shapes)
    assert not motion.points.flags.writeable
    with pytest.raises(InputError, match="points of its own"):
        motion.transfer(model)
