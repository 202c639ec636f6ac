"""Drivers (lipgl.drive) and the one synthesis loop they all render through."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from reference_raster import psnr, reference_render

import lipgl
from lipgl.demo import run_demo
from lipgl.drive import Driver, KeyframeDriver, Motion, TrackDriver, TransferDriver
from lipgl.drive.keyframe import frame_times, interpolate_keys
from lipgl.drive.mouth import RETARGET_BLEND
from lipgl.errors import InputError, LipglWarning
from lipgl.eval import run as eval_run
from lipgl.model.baseset import BaseSet
from lipgl.model.mesh import build_mesh
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.realface import landmarks as lm
from lipgl.settings import DEFAULTS, Settings
from lipgl.synth import Synthesizer
from lipgl.testing import LIP_INDICES, smooth_images, tiny_baseset
from lipgl.video import write_video


@pytest.fixture(scope="module")
def face_a():
    return tiny_baseset(m=6, size=(64, 64), seed=0)


@pytest.fixture(scope="module")
def face_b():
    return tiny_baseset(m=6, size=(48, 56), n=40, seed=1)  # another person, size, n


@pytest.fixture(scope="module")
def noisy_track(face_a):
    """Bases and midway shapes of face A, 10 lip points tracked with 0.3 px noise."""
    shapes = np.concatenate([face_a.points, 0.5 * (face_a.points[:-1] + face_a.points[1:])])
    noise = np.random.default_rng(0).normal(0, 0.3, shapes.shape)
    return Track.from_shapes(shapes + noise, LIP_INDICES, fps=25.0)


def max_diff(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.abs(a.astype(int) - b.astype(int)).max())


def paper_weights(model, coeffs, power):
    """Fig. 1 written out: w_j proportional to 1 / d_j**power, d_j the PC-space distance
    of each frame's coefficients to base j's; (T, m). (None of the drives here passes
    through a base exactly, which would divide by zero.)"""
    d = np.linalg.norm(np.asarray(coeffs)[:, None, :] - model.base_coeffs[None], axis=-1)
    assert (d > 0).all()
    inverse = 1.0 / d**power
    return inverse / inverse.sum(axis=1, keepdims=True)


def reference_frames(baseset, model, coeffs, power):
    """The synthesis loop by hand, drawn by tests/reference_raster.py (numpy, not GL):
    reconstruct each frame's shape, weight the bases by Fig. 1, warp and blend them."""
    mesh = build_mesh(baseset.points, baseset.size, baseset.triangles)
    base_vertices = np.stack([mesh.vertices(p) for p in baseset.points])
    return [
        reference_render(
            baseset.images, base_vertices, mesh.vertices(model.reconstruct(c)), mesh.triangles, w
        )
        for c, w in zip(coeffs, paper_weights(model, coeffs, power), strict=True)
    ]


def assert_drawn_like(frames, expected):
    """Every frame within the GL-vs-reference tolerance of test_render (PSNR >= 50 dB;
    the renderer gives about 58-61 dB here, a wrong power or base order under 42)."""
    frames = list(frames)
    assert len(frames) == len(expected)
    for t, (got, want) in enumerate(zip(frames, expected, strict=True)):
        assert got.shape == want.shape and got.dtype == np.uint8
        assert psnr(got, want) >= 50.0, f"frame {t}: PSNR {psnr(got, want):.1f} dB"


# --------------------------------------------------------------------------- Motion


def test_motion_is_checked_and_read_only(face_a):
    model = ShapeModel.from_baseset(face_a, method="joint")
    motion = Motion(model, np.zeros((3, model.n_coeffs)), 25)
    assert motion.T == len(motion) == 3 and motion.fps == 25.0
    assert motion.duration == pytest.approx(0.12)
    assert not motion.coeffs.flags.writeable
    assert motion.shapes().shape == (3, face_a.n, 2)
    np.testing.assert_allclose(motion.model.texture_weights(motion.coeffs).sum(axis=1), 1.0)
    with pytest.raises(InputError, match=r"\(T, 5\)"):
        Motion(model, np.zeros((3, 4)), 25)
    with pytest.raises(InputError, match="frame 1"):
        Motion(model, [[0.0] * 5, [np.nan] * 5], 25)
    with pytest.raises(InputError, match="fps"):
        Motion(model, np.zeros((3, 5)), 0)


def test_every_driver_is_a_driver(face_a, noisy_track):
    model = ShapeModel.from_baseset(face_a)
    drivers = [
        TrackDriver(noisy_track),
        TransferDriver(face_a, TrackDriver(noisy_track)),
        KeyframeDriver([(0.0, "N")], fps=25),
        Motion(model, model.base_coeffs, 25),
    ]
    assert all(isinstance(d, Driver) for d in drivers)
    assert not isinstance(noisy_track, Driver)
    with pytest.raises(InputError, match="Driver"):
        TransferDriver(face_a, noisy_track)


def test_a_motion_of_another_base_set_is_refused(face_a, face_b):
    model_b = ShapeModel.from_baseset(face_b)
    other = tiny_baseset(m=6, size=(64, 64), seed=5)  # same m, n and labels, other points
    with Synthesizer(face_a) as synth:
        with pytest.raises(InputError, match="ShapeModel.from_baseset"):
            synth.frames(Motion(model_b, model_b.base_coeffs, 25))
        model_o = ShapeModel.from_baseset(other)
        with pytest.raises(InputError, match="other base points"):
            synth.frames(Motion(model_o, model_o.base_coeffs, 25))


# --------------------------------------------------------------------------- TrackDriver


@pytest.mark.parametrize(
    "options",
    [{}, {"method": "joint"}, {"k": 3, "smooth": 2.0}, {"method": "joint", "ridge": 1.0}],
)
def test_track_driver_is_the_synthesizers_fit(face_a, noisy_track, options):
    """Synthesizer(settings).frames(track) renders TrackDriver(track, settings)'s motion."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipglWarning)
        motion = TrackDriver(noisy_track, **options).motion(face_a)
        settings = Settings(power=2.0, **{k: v for k, v in options.items() if k != "ridge"})
        with Synthesizer(face_a, settings=settings) as synth:
            # a hand-marked track is driven by a TrackDriver of the Synthesizer's settings
            drive = TrackDriver(noisy_track, **options) if "ridge" in options else noisy_track
            coeffs = synth.motion(drive).coeffs
            frames = list(synth.frames(drive))
    np.testing.assert_array_equal(motion.coeffs, coeffs)
    assert motion.fps == noisy_track.fps and motion.T == noisy_track.T
    # and the loop draws what the paper says: reconstruct, Fig. 1's weights, warp + blend
    np.testing.assert_allclose(
        motion.model.texture_weights(motion.coeffs, power=2.0),
        paper_weights(motion.model, coeffs, 2.0),
        rtol=1e-9,
    )
    assert_drawn_like(frames, reference_frames(face_a, motion.model, motion.coeffs, power=2.0))


def test_track_driver_warns_about_a_lowered_default_k(face_a, noisy_track):
    full = ShapeModel.from_baseset(face_a)
    expected_k = full.default_fit_components(LIP_INDICES)
    with pytest.warns(LipglWarning, match="method='joint'") as record:
        motion = TrackDriver(noisy_track, method="paper").motion(face_a)
    assert motion.model.k == expected_k
    assert record[0].filename == __file__  # the warning names the caller's line
    with warnings.catch_warnings():
        warnings.simplefilter("error", LipglWarning)
        TrackDriver(noisy_track, method="joint").motion(face_a)  # nothing to say


# --------------------------------------------------------------------------- TransferDriver


def test_transfer_driver_is_todays_transfer_from(face_a, face_b, noisy_track):
    """Fit on A's model, carry by label onto B's: what transfer_from= always did."""
    fit_model = ShapeModel.from_baseset(face_a, method="joint")
    target = ShapeModel.from_baseset(face_b, method="joint")
    expected = fit_model.transfer(fit_model.fit_track(noisy_track, smooth=DEFAULTS.smooth), target)
    driver = TransferDriver(face_a, TrackDriver(noisy_track, method="joint"))
    motion = driver.motion(face_b)
    np.testing.assert_array_equal(motion.coeffs, expected)
    assert motion.model.n == face_b.n and motion.fps == noisy_track.fps
    with Synthesizer(face_b, settings=Settings(power=1.0)) as synth:
        via_driver = list(synth.frames(driver))
    assert_drawn_like(via_driver, reference_frames(face_b, target, expected, power=1.0))


def test_transfer_driver_carries_any_driver(face_a, face_b):
    """Keyframes on face A, carried to face B: B's own base shapes at the key times."""
    keys = KeyframeDriver([(0.0, "U"), (0.2, "A")], fps=10, method="joint")
    motion = TransferDriver(face_a, keys).motion(face_b)
    shapes = motion.shapes()
    np.testing.assert_allclose(shapes[0], face_b.points[face_b.index("U")], atol=1e-9)
    np.testing.assert_allclose(shapes[-1], face_b.points[face_b.index("A")], atol=1e-9)
    other = BaseSet(face_b.images[:4], face_b.points[:4], ("A", "I", "U", "X"))
    with pytest.raises(InputError, match="only in source"):
        TransferDriver(face_a, keys).motion(other)


# --------------------------------------------------------------------------- KeyframeDriver

KEYS_AT = [0.0, 0.3, 0.6, 1.0]


def _keys(face):
    return [
        (0.0, "N"),
        (0.3, "A"),
        (0.6, {"O": 0.5, "U": 0.5}),
        (1.0, face.points[face.index("I")]),
    ]


def _key_shapes(face):
    p = {label: face.points[face.index(label)] for label in face.labels}
    return [p["N"], p["A"], 0.5 * p["O"] + 0.5 * p["U"], p["I"]]


@pytest.mark.parametrize("method", ["paper", "joint"])
def test_keyframes_hit_the_key_shapes_at_the_key_times(face_a, method):
    motion = KeyframeDriver(_keys(face_a), fps=10, method=method).motion(face_a)
    assert motion.T == 11 and motion.fps == 10  # 0.0 .. 1.0 s inclusive
    shapes = motion.shapes()
    for time, want in zip(KEYS_AT, _key_shapes(face_a), strict=True):
        np.testing.assert_allclose(shapes[round(time * 10)], want, atol=1e-9)
    # exactly the key's coefficients, not within a tolerance
    keys = KeyframeDriver(_keys(face_a), fps=10, method=method)
    at_keys = keys.key_coefficients(motion.model)
    np.testing.assert_array_equal(motion.coeffs[[0, 3, 6, 10]], at_keys)


def test_keyframes_are_continuous_and_do_not_overshoot(face_a):
    keys = KeyframeDriver(_keys(face_a), fps=1000, method="joint")
    motion = keys.motion(face_a)
    coeffs = motion.coeffs
    span = np.ptp(coeffs, axis=0).max()
    steps = np.abs(np.diff(coeffs, axis=0)).max()
    assert steps < 0.01 * span  # no jump: 1 ms moves the shape by < 1 % of its range
    slopes = np.diff(coeffs, axis=0) * 1000
    assert np.abs(np.diff(slopes, axis=0)).max() < 0.05 * np.abs(slopes).max()  # C1: no kink
    # monotone cubic: between two keys every coefficient stays between their values
    key_c = keys.key_coefficients(motion.model)
    frames = [round(t * 1000) for t in KEYS_AT]
    for i in range(len(frames) - 1):
        seg = coeffs[frames[i] : frames[i + 1] + 1]
        lo = np.minimum(key_c[i], key_c[i + 1]) - 1e-9
        hi = np.maximum(key_c[i], key_c[i + 1]) + 1e-9
        assert np.all((seg >= lo) & (seg <= hi))


def test_keyframes_hold_outside_the_keys_and_take_a_duration(face_a):
    keys = [(0.2, "A"), (0.4, "O")]
    motion = KeyframeDriver(keys, fps=10, duration=0.8, method="joint").motion(face_a)
    assert motion.T == 9
    np.testing.assert_array_equal(motion.coeffs[0], motion.coeffs[2])  # held before 0.2 s
    np.testing.assert_array_equal(motion.coeffs[4], motion.coeffs[8])  # held after 0.4 s
    single = KeyframeDriver([(0.0, "E")], fps=25, duration=0.2).motion(face_a)
    assert single.T == 6 and np.ptp(single.coeffs, axis=0).max() == 0.0
    linear = KeyframeDriver(keys, fps=10, interpolation="linear", method="joint")
    mid = linear.motion(face_a).coeffs[3]
    np.testing.assert_allclose(mid, 0.5 * (motion.coeffs[2] + motion.coeffs[4]), atol=1e-12)


def test_frame_times_and_interpolate_keys():
    np.testing.assert_allclose(frame_times(10, 0.3), [0.0, 0.1, 0.2, 0.3])
    assert len(frame_times(25, 0.0)) == 1
    values = np.array([[0.0, 1.0], [1.0, 1.0], [0.0, 3.0]])
    out = interpolate_keys(np.array([0.0, 1.0, 2.0]), values, np.array([-1, 0, 1, 2, 3]))
    np.testing.assert_array_equal(out, values[[0, 0, 1, 2, 2]])


@pytest.mark.parametrize(
    "keys, kwargs, match",
    [
        ([], {}, "at least one"),
        ([(0.0, "N"), (0.0, "A")], {}, "key 1 at 0 s follows key 0"),
        ([(-1.0, "N")], {}, "key 0's time"),
        ([(0.0, "N", 1)], {}, "pair"),
        ([(0.0, "N")], {"fps": 0}, "fps"),
        ([(0.0, "N")], {"duration": -1}, "duration"),
        ([(0.0, "N")], {"interpolation": "cubic"}, "interpolation"),
    ],
)
def test_keyframe_driver_refuses_bad_keys(keys, kwargs, match):
    kwargs = {"fps": 25, **kwargs}
    with pytest.raises(InputError, match=match):
        KeyframeDriver(keys, **kwargs)


@pytest.mark.parametrize(
    "shape, match",
    [
        ("Z", r"key 1 \(at 0.5 s\): no base labelled \['Z'\]"),
        ({"A": 0.5, "O": 0.6}, "sum to 1"),
        (np.zeros((3, 2)), r"\(32, 2\) points"),
    ],
)
def test_keyframe_driver_names_the_bad_key(face_a, shape, match):
    driver = KeyframeDriver([(0.0, "N"), (0.5, shape)], fps=25)
    with pytest.raises(InputError, match=match):
        driver.motion(face_a)


def test_a_driver_that_is_not_a_track_renders_through_the_synthesizer(face_a):
    """Keyframes (and any object with motion(baseset)) render like a track."""
    keys = KeyframeDriver([(0.0, "N"), (0.2, "A"), (0.4, "O")], fps=10, method="joint")
    with Synthesizer(face_a, settings=Settings(method="joint")) as synth:
        frames = list(synth.frames(keys))
        assert len(frames) == 5
        for t, label in ((0, "N"), (2, "A"), (4, "O")):  # a base shape: its own image
            assert max_diff(frames[t], face_a.images[face_a.index(label)]) <= 1, label

        class Still:  # a user's driver: nothing but the protocol's one method
            def motion(self, baseset):
                model = ShapeModel.from_baseset(baseset)
                return Motion(model, np.repeat(model.base_coeffs[1:2], 3, axis=0), 25)

        still = list(synth.frames(Still()))
        assert len(still) == 3 and max_diff(still[2], face_a.images[1]) <= 1
        with pytest.raises(InputError, match="motion"):
            synth.frames(object())


def test_public_names():
    assert lipgl.KeyframeDriver is KeyframeDriver and lipgl.Driver is Driver
    assert lipgl.TrackDriver is TrackDriver and lipgl.TransferDriver is TransferDriver


# --------------------------------------------------------------------------- one loop


def _scheme_baseset(seed=7):
    """Three 64x48 bases with the landmark scheme's 48 points and textured images."""
    rng = np.random.default_rng(seed)
    mean = np.column_stack([rng.uniform(8, 56, lm.SCHEME.n), rng.uniform(8, 40, lm.SCHEME.n)])
    points = np.stack([mean + rng.normal(0, 1.0, mean.shape) for _ in range(3)])
    return BaseSet(smooth_images(3, (64, 48), seed, detail=4.0), points, ("A", "B", "C"))


class LoopSpy:
    """Wraps Synthesizer.render_steps: every call's base set, coefficients and frames."""

    def __init__(self, monkeypatch):
        self.calls = []
        original = Synthesizer.render_steps

        def spy(synth, motion):
            call = {"baseset": synth.baseset, "motion": motion, "frames": []}
            self.calls.append(call)
            for step in original(synth, motion):
                call["frames"].append(step.frame)
                yield step

        monkeypatch.setattr(Synthesizer, "render_steps", spy)


def test_synthesizer_evaluation_and_experiment_b_draw_identical_frames(tmp_path, monkeypatch):
    """The same coefficients, driven through each route, give the very same frames.

    The fit is replaced by fixed coefficients (the same for every route), the
    tracker by a mediapipe-free stand-in (as in test_evaluate), so the only thing
    that differs between the routes is how they render: and that is one loop.
    """
    bases = _scheme_baseset()
    other = _scheme_baseset(seed=8)  # experiment B's source person
    mean = bases.points.mean(axis=0)
    clip = write_video(tmp_path / "clip.mp4", [bases.images[j] for j in (0, 1, 2, 1)], fps=25)
    monkeypatch.setattr(lm, "_face_mesh", lambda: None)
    seen = []  # every image the stand-in tracker looked at

    def fake_detect(image):
        seen.append(image)
        return mean.copy()

    monkeypatch.setattr(lm, "detect_landmarks", fake_detect)
    model = ShapeModel.from_baseset(bases, method="joint")
    rng = np.random.default_rng(3)
    fixed = np.array([model.base_coeffs[j] for j in (0, 1, 2, 1)]) + rng.normal(0, 0.5, (4, 2))
    fits = []

    def fake_fit(self, sample_points, indices, **kwargs):
        fits.append(self)
        return fixed[(len(fits) - 1) % len(fixed)].copy()

    def fake_fit_track(self, track, **kwargs):  # the drivers' whole-track fit
        fits.append(self)
        return np.array([fixed[t % len(fixed)] for t in range(track.T)])

    monkeypatch.setattr(ShapeModel, "fit", fake_fit)
    monkeypatch.setattr(ShapeModel, "fit_track", fake_fit_track)
    spy = LoopSpy(monkeypatch)

    # 1. the Synthesizer, given the coefficients
    with Synthesizer(bases, settings=Settings(method="joint", power=3.0)) as synth:
        direct = list(synth.frames(Motion(model, fixed, 25)))
    # 2. the evaluation (power 3, joint: its defaults), keeping every frame for its sheet
    result = eval_run.evaluate(bases, clip, settings=Settings(align=False), sheet_frames=4)
    assert result.frames == (0, 1, 2, 3)
    sheet = [images["lipgl"] for _, images in result.sheet]
    # 3. experiment B, retargeted (the target's model fitted: the same coefficients, but
    # the retargeted lips drawn as they are: checked against that motion drawn directly)
    fits.clear()
    seen.clear()
    eval_run.transfer_motion(bases, clip, Settings(method="joint", power=3.0))
    scored_b = [im for im in seen if im.shape == direct[0].shape][-4:]

    assert len(spy.calls) == 3  # each route rendered through render_steps, once
    for call in spy.calls:
        assert call["baseset"] is bases
        np.testing.assert_array_equal(call["motion"].coeffs, fixed)
    for route in (sheet, spy.calls[1]["frames"]):
        assert len(route) == len(direct)
        for got, want in zip(route, direct, strict=True):
            np.testing.assert_array_equal(got, want)
    retargeted = spy.calls[2]["motion"]
    assert retargeted.points is not None and retargeted.blend is RETARGET_BLEND
    with Synthesizer(bases, settings=Settings(method="joint", power=3.0)) as synth:
        drawn = list(synth.frames(retargeted))
    for route in (spy.calls[2]["frames"], scored_b):
        assert len(route) == len(drawn)
        for got, want in zip(route, drawn, strict=True):
            np.testing.assert_array_equal(got, want)
    # and that one loop draws the paper's frames (the numpy reference rasteriser)
    assert_drawn_like(direct, reference_frames(bases, model, fixed, 3.0))

    # experiment B with a source person: fitted on the source, carried over by label,
    # then drawn by the same loop -- exactly as the Synthesizer draws that motion
    fits.clear()
    eval_run.transfer_motion(bases, clip, Settings(method="joint", power=3.0), source=other)
    call = spy.calls[-1]
    src_model = ShapeModel.from_baseset(other, method="joint")
    assert all(m.n == other.n and m.labels == other.labels for m in fits)
    carried = TransferDriver(other, Motion(src_model, fixed, 25)).motion(bases)
    np.testing.assert_allclose(call["motion"].coeffs, carried.coeffs, atol=1e-12)
    with Synthesizer(bases, settings=Settings(method="joint", power=3.0)) as synth:
        again = list(synth.frames(call["motion"]))
    for got, want in zip(call["frames"], again, strict=True):
        np.testing.assert_array_equal(got, want)


def test_the_demo_fits_its_track_once(tmp_path, monkeypatch):
    """Experiments A and B share one fit: B is A's motion carried over, not a refit.

    The real face's panel is driven by speech (its visemes), not by the track: it
    adds a third call of the loop and no fit."""
    fits = []
    original = ShapeModel.fit_track

    def counting(self, track, *args, **kwargs):
        fits.append(self.n)
        return original(self, track, *args, **kwargs)

    monkeypatch.setattr(ShapeModel, "fit_track", counting)
    spy = LoopSpy(monkeypatch)
    result = run_demo(tmp_path / "demo.mp4", preset="ultrafast", crf=30)
    assert fits == [32]  # once, on face A's 32 points
    assert len(spy.calls) == 3  # A, B and the real face, each through the one loop
    assert [call["baseset"].m for call in spy.calls[:2]] == [6, 6]
    assert all(call["motion"].T == result.frames for call in spy.calls)
    assert result.landmark_rmse < 1.5
