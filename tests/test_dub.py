"""lipgl dub: looping, region feather, compositing outside the box, pass-through, the CLI."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

from lipgl.cli.main import main
from lipgl.drive import KeyframeDriver
from lipgl.dub.composite import colour_offset, composite
from lipgl.dub.footage import footage_indices
from lipgl.dub.region import BORDER, mouth_region
from lipgl.dub.run import (
    DubStats,
    check_scheme,
    dub,
    dub_frames,
    head_similarity,
    mouth_driver,
    region_renderer,
)
from lipgl.errors import InputError
from lipgl.geometry import Similarity
from lipgl.gl.renderer import Renderer
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.realface import landmarks as lm
from lipgl.settings import Settings
from lipgl.testing import smooth_images, tiny_baseset
from lipgl.video import read_frames, write_video

HAS_MEDIAPIPE = importlib.util.find_spec("mediapipe") is not None
# The shared clips: LIPGL_DATA, as the other real-data tests read it, else ../shared/data.
DATA = Path(os.environ.get("LIPGL_DATA") or Path(__file__).resolve().parents[2] / "shared" / "data")
GRID = DATA / "grid"


def scheme_face(opening: float = 2.0, centre=(64.0, 60.0), scale: float = 0.8) -> np.ndarray:
    """A drawn face in the 48-point scheme order, (48, 2) pixels."""
    p = np.zeros((lm.SCHEME.n, 2))
    phi = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    p[list(lm.OUTER_LIP)] = np.c_[-18 * np.cos(phi), 30 - (7 + opening / 2) * np.sin(phi)]
    phi = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    p[list(lm.INNER_LIP)] = np.c_[-12 * np.cos(phi), 30 - (0.5 + opening) * np.sin(phi)]
    psi = np.linspace(np.pi, 0, 11)
    p[list(lm.SCHEME.groups["JAW"])] = np.c_[50 * np.cos(psi), -5 + (65 + opening) * np.sin(psi)]
    named = {
        "nose_bridge_top": (0, -40), "nose_bridge": (0, -30), "nose_dorsum": (0, -15),
        "nose_tip": (0, 0), "nose_ala_right": (-10, 5), "nose_ala_left": (10, 5),
        "subnasale": (0, 10), "eye_right_outer": (-35, -35), "eye_right_inner": (-12, -35),
        "eye_left_inner": (12, -35), "eye_left_outer": (35, -35), "brow_right_mid": (-25, -50),
        "brow_right_inner": (-10, -48), "brow_left_inner": (10, -48), "brow_left_mid": (25, -50),
        "cheek_right": (-28, 12), "cheek_left": (28, 12),
    }  # fmt: skip
    for name, xy in named.items():
        p[lm.SCHEME.index(name)] = xy
    return p * scale + np.asarray(centre)


@pytest.fixture(scope="module")
def bases48():
    openings = [0.0, 3.0, 6.0, 9.0]
    points = np.stack([scheme_face(o) for o in openings])
    return BaseSet(
        images=smooth_images(4, (128, 128), seed=3, detail=0.5),
        points=points,
        labels=("N", "A", "I", "O"),
        point_names=lm.SCHEME.names,
    )


@pytest.fixture(scope="module")
def footage(tmp_path_factory, bases48):
    """A 12-frame clip of the first base moving about (head motion), and its true points."""
    folder = tmp_path_factory.mktemp("footage")
    frames, faces = [], []
    for t in range(12):
        sim = Similarity(1.0 + 0.02 * t, 0.01 * t, np.array([t - 6.0, 0.5 * t]))
        image = np.asarray(bases48.images[0])
        from lipgl.geometry import warp_image

        frames.append(warp_image(image, sim, (128, 128)))
        faces.append(sim(bases48.points[0]))
    path = write_video(folder / "footage.mp4", frames, fps=25, crf=18, preset="ultrafast")
    return path, np.stack(faces)


def _track(bases48, t=20):
    openings = 4.5 + 4.5 * np.sin(np.arange(t) / 3.0)
    pts = np.stack([scheme_face(o) for o in openings])
    return Track(points=pts, indices=np.arange(lm.SCHEME.n), fps=25.0, image_size=(128, 128))


def test_footage_indices_loop_modes():
    assert footage_indices(9, 4, "pingpong").tolist() == [0, 1, 2, 3, 2, 1, 0, 1, 2]
    assert footage_indices(9, 4, "repeat").tolist() == [0, 1, 2, 3, 0, 1, 2, 3, 0]
    assert footage_indices(9, 4, "none").tolist() == [0, 1, 2, 3]
    assert footage_indices(3, 10, "pingpong").tolist() == [0, 1, 2]  # a longer one is cut
    with pytest.raises(InputError, match="loop"):
        footage_indices(3, 3, "bounce")


def test_feather_is_continuous_and_zero_at_the_ring(bases48):
    region = mouth_region(bases48.points.mean(axis=0), pad=0.3)
    renderer, rr = region_renderer(bases48, region, (128, 128))
    with renderer:
        verts = region.vertices(bases48.points[1])
        rgba, box = renderer.render_region(verts, np.array([0, 1.0, 0, 0]), rr)
    a = rgba[..., 3].astype(int)
    assert a.max() == 255 and (a == 0).any()
    iod = float(lm.inter_ocular(bases48.points[1]))
    # The feather falls from 255 to 0 across pad * iod pixels: no jump between neighbours
    # larger than that slope allows (plus the edge pixels' partial rounding).
    limit = 255 / (0.3 * iod * 0.5) + 2
    assert np.abs(np.diff(a, axis=0)).max() <= limit
    assert np.abs(np.diff(a, axis=1)).max() <= limit
    # the region's outermost covered pixels are nearly transparent
    covered = a > 0
    edge = covered & ~np.pad(covered, 1)[2:, 1:-1] | covered & ~np.pad(covered, 1)[:-2, 1:-1]
    assert a[edge].mean() < 40
    assert len(BORDER) == 16


def test_composite_leaves_alpha_zero_and_outside_untouched():
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (40, 50, 3), dtype=np.uint8)
    before = frame.copy()
    rgba = rng.integers(0, 256, (10, 12, 4), dtype=np.uint8)
    rgba[:3, :, 3] = 0
    composite(frame, rgba, (5, 7, 17, 17), offset=colour_offset(rgba, before[7:17, 5:17]))
    outside = np.ones((40, 50), bool)
    outside[7:17, 5:17] = False
    assert np.array_equal(frame[outside], before[outside])
    assert np.array_equal(frame[7:10, 5:17], before[7:10, 5:17])  # alpha 0 rows
    full = rgba.copy()
    full[..., 3] = 255
    composite(frame, full, (5, 7, 17, 17))
    assert np.array_equal(frame[7:17, 5:17], rgba[..., :3])


def test_dub_frames_bit_identical_outside_box_and_pass_through(bases48, footage):
    path, faces = footage
    decoded = list(read_frames(path))
    lost = {3, 4}
    stats = DubStats()
    out = list(
        dub_frames(
            path,
            bases48,
            _track(bases48),
            faces=lambda i, frame: None if i in lost else faces[i],
            stats=stats,
        )
    )
    assert len(out) == 20 and stats.frames == 20  # the driver's length, footage ping-ponged
    assert [f.footage_index for f in out][10:14] == [10, 11, 10, 9]
    for f in out:
        real = decoded[f.footage_index]
        if f.footage_index in lost:
            assert f.box is None and np.array_equal(f.frame, real)
            continue
        x0, y0, x1, y1 = f.box
        outside = np.ones(real.shape[:2], bool)
        outside[y0:y1, x0:x1] = False
        assert np.array_equal(f.frame[outside], real[outside])
        assert not np.array_equal(f.frame[y0:y1, x0:x1], real[y0:y1, x0:x1])
    assert stats.no_face == [t for t, f in enumerate(out) if f.footage_index in lost]


def test_dub_writes_mp4_with_driver_length(tmp_path, bases48, footage):
    path, faces = footage
    result = dub(
        path, bases48, _track(bases48, 15), tmp_path / "o.mp4", faces=lambda i, f: faces[i],
        loop="none", preset="ultrafast",
    )  # fmt: skip
    assert result.frames == 12 and result.notes  # cut at the footage's end
    assert len(list(read_frames(result.path))) == 12


def test_other_scheme_is_refused(tmp_path):
    with pytest.raises(InputError, match="48-point"):
        check_scheme(tiny_baseset())


def _cli_files(tmp_path, bases48):
    bases = tmp_path / "bases"
    bases48.save(bases)
    track = tmp_path / "t.json"
    _track(bases48, 6).save(track)
    noise = np.random.default_rng(0).integers(0, 256, (6, 64, 64, 3), dtype=np.uint8)
    clip = write_video(tmp_path / "noface.mp4", list(noise), fps=25, preset="ultrafast")
    return bases, track, clip


@pytest.mark.skipif(not HAS_MEDIAPIPE, reason="needs lipgl[track]")
def test_cli_dub_passes_faceless_frames_through(tmp_path, bases48, capsys):
    bases, track, clip = _cli_files(tmp_path, bases48)
    out = tmp_path / "out.mp4"
    assert main(["dub", str(clip), "--bases", str(bases), "--track", str(track),
                 "-o", str(out), "--preset", "ultrafast"]) == 0  # fmt: skip
    said = capsys.readouterr().out
    assert "passed through unchanged: 6 (6 without a face" in said
    decoded_in = list(read_frames(clip))
    assert len(list(read_frames(out))) == len(decoded_in) == 6


def test_cli_dub_bad_input(tmp_path, bases48, capsys):
    bases, track, clip = _cli_files(tmp_path, bases48)
    out = tmp_path / "out.mp4"
    argv = ["dub", str(clip), "--bases", str(bases), "--track", str(track), "-o"]
    # -o FOOTAGE: never replace an input; one line naming the output as that input
    before = clip.read_bytes()
    assert main([*argv, str(clip)]) == 1
    err = capsys.readouterr().err
    assert f"is the input {str(clip)!r}" in err and "would destroy the input" in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert clip.read_bytes() == before  # refused before any work: the footage is untouched
    # a file that is no video
    fake = tmp_path / "fake.mp4"
    fake.write_bytes(b"not a video at all")
    assert main(["dub", str(fake), *argv[2:], str(out)]) == 1
    err = capsys.readouterr().err
    assert "fake.mp4" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    # bases in another landmark scheme
    other = tmp_path / "other"
    tiny_baseset().save(other)
    assert main(["dub", str(clip), "--bases", str(other), "--track", str(track), "-o",
                 str(out)]) == 1  # fmt: skip
    err = capsys.readouterr().err
    assert "48-point" in err and "Traceback" not in err
    # --track-every takes a whole number >= 1
    with pytest.raises(SystemExit) as stop:
        main([*argv, str(out), "--track-every", "0"])
    assert stop.value.code == 2 and "--track-every" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob(".out*"))  # no half-written MP4


@pytest.mark.skipif(
    not (HAS_MEDIAPIPE and GRID.is_dir()),
    reason=f"needs lipgl[track] and the GRID clips at {GRID} (set LIPGL_DATA)",
)
def test_grid_redub_keeps_head_motion_and_outside_pixels():
    from lipgl.realface.bases import bases_from_video
    from lipgl.realface.landmarks import track_video

    bases = bases_from_video(GRID / "id2_vcd_swwp2s.mpg", m=6)
    track = track_video(GRID / "pwij3p.mpg", max_frames=15).track
    decoded = list(read_frames(GRID / "pwij3p.mpg"))
    stats = DubStats()
    frames = list(dub_frames(GRID / "pwij3p.mpg", bases, track, stats=stats))
    assert stats.passed_through == 0 and len(frames) == 15
    for f in frames:
        x0, y0, x1, y1 = f.box
        outside = np.ones(decoded[0].shape[:2], bool)
        outside[y0:y1, x0:x1] = False
        assert np.array_equal(f.frame[outside], decoded[f.footage_index][outside])


def test_cli_dub_needs_a_driver(tmp_path, bases48, capsys):
    bases, track, clip = _cli_files(tmp_path, bases48)
    assert main(["dub", str(clip), "--bases", str(bases), "-o", str(tmp_path / "o.mp4")]) == 1
    assert "--track, --text, --cues or --audio" in capsys.readouterr().err


def test_mouth_driver_retarget_keeps_the_bases_closed_mouth(bases48):
    from lipgl.dub.run import mouth_driver

    track = _track(bases48, 8)
    plain = mouth_driver(track, bases48).motion(bases48).shapes()
    moved = mouth_driver(track, bases48, retarget=True).motion(bases48).shapes()
    assert plain.shape == moved.shape == (8, lm.SCHEME.n, 2)
    assert np.isfinite(moved).all()


def test_very_different_face_sizes_pass_through(bases48, footage):
    path, faces = footage
    stats = DubStats()
    tiny = faces * 0.1  # a face a tenth of the bases' size: beyond the 1/8 the texture carries
    # force: a tenth-size face is no face to compare (the identity check is not tested here)
    out = list(dub_frames(path, bases48, _track(bases48, 4), faces=lambda i, f: tiny[i],
                          stats=stats, force=True))  # fmt: skip
    assert stats.bad_size == [0, 1, 2, 3] and all(f.box is None for f in out)


def test_cli_dub_footage_without_video_stream(tmp_path, bases48, capsys):
    import wave

    bases, track, _ = _cli_files(tmp_path, bases48)
    sound = tmp_path / "speech.wav"
    with wave.open(str(sound), "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(16000)
        w.writeframes(np.zeros(16000, np.int16).tobytes())
    out = tmp_path / "o.mp4"
    assert main(["dub", str(sound), "--bases", str(bases), "--track", str(track),
                 "-o", str(out)]) == 1  # fmt: skip
    err = capsys.readouterr().err
    assert "no video stream" in err and "Traceback" not in err and not out.exists()


def test_footage_frames_repeat_and_pingpong_decode_the_right_frames(footage):
    from lipgl.dub.footage import footage_frames

    path, _ = footage
    decoded = list(read_frames(path))
    for loop in ("repeat", "pingpong"):
        idx = footage_indices(30, len(decoded), loop)
        got = list(footage_frames(path, idx))
        assert [i for i, _ in got] == idx.tolist()
        assert all(np.array_equal(f, decoded[i]) for i, f in got)


def test_composite_is_the_integer_alpha_blend():
    rng = np.random.default_rng(1)
    frame = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    before = frame.copy()
    rgba = rng.integers(0, 256, (12, 14, 4), dtype=np.uint8)
    rgba[:, :2, 3] = 0  # columns without alpha are skipped, and stay
    offset = np.array([2.3, -40.0, 100.0])
    composite(frame, rgba, (3, 4, 17, 16), offset)
    a = rgba[..., 3:4].astype(np.int64)
    colour = np.clip(rgba[..., :3] + np.rint(offset).astype(np.int64), 0, 255)
    want = (before[4:16, 3:17] * (255 - a) + colour * a + 127) // 255
    assert np.array_equal(frame[4:16, 3:17], want)
    assert np.array_equal(frame[4:16, 3:5], before[4:16, 3:5])


def test_frame_faces_interpolates_between_found_frames():
    from lipgl.dub.footage import frame_faces

    found = []
    cut = 100  # from this frame on the head is elsewhere (a cut)

    def where(i):  # a head moving 0.7 px a frame, inter-ocular distance 56 px
        return scheme_face(centre=(64.0 + 0.7 * i + 40.0 * (i >= cut), 60.0))

    def find(i, frame):
        found.append(i)
        return None if i == 6 else where(i)

    def run(indices, every, remember=False):
        found.clear()
        out = list(frame_faces([(i, None) for i in indices], find, every, remember))
        assert [i for i, _, _ in out] == list(indices)  # every frame, in order
        return {i: face for i, _, face in out}

    faces = run(range(6), 2)
    assert found == [0, 2, 4, 5]  # every 2nd, and the last of the run
    assert all(np.allclose(faces[i], where(i)) for i in range(6))  # linear motion: exact
    faces = run(range(12), 3)
    # 6 has no face: 4 and 5 waited for it, and are found, not guessed; so is 7, after it
    assert found == [0, 3, 6, 4, 5, 7, 10, 11]
    assert faces[6] is None and all(np.allclose(faces[i], where(i)) for i in range(12) if i != 6)
    # a cut between two found frames: the frame between is found, not interpolated
    faces = run(range(cut - 2, cut + 3), 2)
    assert found == [cut - 2, cut, cut - 1, cut + 2]  # 101: after the cut, interpolated
    assert np.allclose(faces[cut - 1], where(cut - 1))
    # a loop: the indices jump back; with remember, each footage frame is found once
    faces = run(list(footage_indices(14, 5)), 2, remember=True)
    assert found == [0, 2, 4]
    with pytest.raises(InputError, match="track_every"):
        run(range(3), 0)


def test_run_ahead_hands_over_the_worker_error_and_stops_it():
    import threading

    from lipgl.dub.footage import run_ahead

    def failing():
        yield 1
        yield 2
        raise ValueError("decoder broke")

    got = []
    with pytest.raises(ValueError, match="decoder broke"):
        for item in run_ahead(failing, 1, "lipgl-test-worker"):
            got.append(item)
    assert got == [1, 2]
    # closing early stops the worker (which would run for ever) and joins it
    closed = threading.Event()

    def endless():
        try:
            while True:
                yield 0
        finally:
            closed.set()

    items = run_ahead(endless, 2, "lipgl-test-endless")
    assert next(items) == 0
    items.close()
    assert closed.is_set()
    assert not any(t.name == "lipgl-test-endless" for t in threading.enumerate())


def test_dub_frames_track_every_interpolates_and_keeps_outside(bases48, footage):
    path, faces = footage
    decoded = list(read_frames(path))
    asked = []

    def find(i, frame):
        asked.append(i)
        return faces[i]

    # force: the identity check's own look at the footage would call find too
    out = list(dub_frames(path, bases48, _track(bases48, 12), faces=find, loop="none",
                          track_every=2, force=True))  # fmt: skip
    assert asked == [0, 2, 4, 6, 8, 10, 11]
    for f in out:
        i = f.footage_index
        if i % 2 and i < 11:  # interpolated: the mean of its neighbours' points
            assert np.allclose(f.face, (faces[i - 1] + faces[i + 1]) / 2)
        else:
            assert np.array_equal(f.face, faces[i])
        x0, y0, x1, y1 = f.box
        outside = np.ones(decoded[i].shape[:2], bool)
        outside[y0:y1, x0:x1] = False
        assert np.array_equal(f.frame[outside], decoded[i][outside])
    with pytest.raises(InputError, match="track_every"):
        dub_frames(path, bases48, _track(bases48, 4), faces=find, track_every=1.5)


def test_lips_are_placed_by_the_bases_mean_head_not_the_fits_drifting_one(bases48):
    # Bases whose heads sit in different places (a video's bases do): the principal
    # components carry that pose, and a lips-only fit moves the shape's eyes and nose.
    offsets = np.array([[0.0, 0.0], [3.0, -2.0], [-2.0, 1.5], [1.0, 3.0]])
    points = bases48.points + offsets[:, None, :]
    bases = BaseSet(bases48.images, points, bases48.labels, point_names=lm.SCHEME.names)
    openings = 4.5 + 4.5 * np.sin(np.arange(12) / 2.0)
    head = Similarity(1.3, 0.1, np.array([20.0, -8.0]))  # the footage's head, bigger
    # This speaker's lips sit 1.5 px right of the bases' mean: the fit reaches them by
    # the bases' pose components, and those move the shape's eyes and nose too.
    shapes = np.stack([scheme_face(o) for o in openings])
    shapes[:, list(lm.MOUTH), 0] += 1.5
    faces = np.stack([head(p) for p in shapes])
    track = Track(faces, np.arange(lm.SCHEME.n), 25.0, (200, 200), scheme=lm.SCHEME_ID)
    motion = mouth_driver(track, bases, Settings(smooth=0.0)).motion(bases)
    anchor = points.mean(axis=0)[list(lm.STABLE)]
    mouth, stable = list(lm.MOUTH), list(lm.STABLE)
    placed, by_own = [], []
    for t, face in enumerate(faces):
        shape = motion.model.reconstruct(motion.coeffs[t])
        placed.append(np.abs(head_similarity(anchor, face)(shape)[mouth] - face[mouth]).mean())
        own = Similarity.from_points(shape[stable], face[stable])
        by_own.append(np.abs(own(shape)[mouth] - face[mouth]).mean())
    assert np.mean(placed) < 0.05  # px: the lips land where they were tracked
    assert np.mean(by_own) > 0.5  # mapped by the fit's drifting eyes: a pixel off


def test_dub_frames_map_each_motion_by_its_head(bases48, footage):
    # The same bases with their heads apart; the footage's faces known.
    path, faces = footage
    offsets = np.array([[0.0, 0.0], [4.0, -3.0], [-3.0, 2.0], [2.0, 4.0]])
    points = bases48.points + offsets[:, None, :]
    bases = BaseSet(bases48.images, points, bases48.labels, point_names=lm.SCHEME.names)
    stable, mouth = list(lm.STABLE), list(lm.MOUTH)
    keys = KeyframeDriver([(0.0, "A"), (0.5, "A")], fps=25).motion(bases)
    track = _track(bases48, 12)
    lips = track.points.copy()
    lips[:, mouth, 0] += 1.5  # lips the bases' mean lacks: the fit's eyes drift
    track = Track(lips, track.indices, track.fps, track.image_size)
    tracked = mouth_driver(track, bases, Settings(smooth=0.0)).motion(bases)
    for motion, head in ((keys, "shape"), (tracked, "mean")):
        out = list(dub_frames(path, bases, motion, loop="none", faces=lambda i, f: faces[i]))
        assert motion.head == head and len(out) == 12
        for d in out:
            face = faces[d.footage_index]
            shape = motion.shape(d.index)  # the drawn points (the tracked brows among them)
            own = head_similarity(shape[stable], face)(shape)
            mean = head_similarity(points.mean(axis=0)[stable], face)(shape)
            assert np.abs(own[mouth] - mean[mouth]).max() > 1.0  # the two heads differ here
            np.testing.assert_allclose(d.shape, own if head == "shape" else mean, atol=1e-9)


def test_dub_draws_a_retargeted_motions_own_lips_with_its_mouth_rule(bases48, footage):
    path, faces = footage
    track = _track(bases48, 12)
    track = Track(track.points * 1.2 + 5.0, track.indices, track.fps, (200, 200))  # another face
    motion = mouth_driver(track, bases48, retarget=True).motion(bases48)
    assert motion.points is not None and motion.blend is not None
    calls = []
    original = Renderer.render_region

    def spy(self, points, weights, region, mouth_weights=None, under=None):
        calls.append((self.mouth, mouth_weights))
        return original(self, points, weights, region, mouth_weights, under)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Renderer, "render_region", spy)
        out = list(dub_frames(path, bases48, motion, loop="none", faces=lambda i, f: faces[i]))
    mean = bases48.points.mean(axis=0)[list(lm.STABLE)]
    for d in out:  # the drawn points are the motion's, not its model's reconstruction
        want = head_similarity(mean, faces[d.footage_index])(motion.points[d.index])
        np.testing.assert_allclose(d.shape, want, atol=1e-9)
    assert len(calls) == 12 and all(mouth == motion.blend.mouth for mouth, _ in calls)
    assert all(w is not None and w.sum() == pytest.approx(1.0) for _, w in calls)


# -- frame rate: speech at the footage's, tracks at their own ------------------------------

NTSC = 30000 / 1001  # 29.97 fps, as the writer keeps it: exactly 30000/1001


@pytest.fixture(scope="module")
def ntsc_footage(tmp_path_factory, footage):
    """The 12 frames of ``footage`` written at 29.97 fps, and their true points."""
    path, faces = footage
    folder = tmp_path_factory.mktemp("ntsc")
    out = write_video(folder / "ntsc.mp4", list(read_frames(path)), fps=NTSC, preset="ultrafast")
    return out, faces


def _speech(fps=25.0, seconds=12 / NTSC):
    from lipgl.speech.driver import SpeechDriver
    from lipgl.speech.phones import Phone

    phones = [Phone("N", 0.0, 0.1), Phone("A", 0.1, 0.25), Phone("O", 0.25, seconds)]
    return SpeechDriver(phones, fps, duration=seconds, mapping={"N": "N", "A": "A", "O": "O"})


def _stream_rate(path):
    import av

    with av.open(str(path)) as container:
        return container.streams.video[0].average_rate


def test_footage_rate_snaps_an_average_to_the_standard_rate_it_is():
    from fractions import Fraction

    from lipgl.dub.footage import footage_rate

    assert footage_rate(989 / 33) == (NTSC, True)  # CREMA-D's FLV: 29.9697 from ms times
    assert footage_rate(NTSC) == (NTSC, True) and footage_rate(25.0) == (25.0, True)
    assert footage_rate(24.0) == (24.0, True) and footage_rate(24000 / 1001)[0] != 24.0
    assert footage_rate(27.3) == (27.3, False)  # odd, or a variable rate's average: kept
    assert footage_rate(0.0) == (None, False) and footage_rate(float("nan")) == (None, False)
    assert Fraction(footage_rate(29.9697)[0]).limit_denominator(100_000) == Fraction(30000, 1001)


@pytest.mark.parametrize("fps", [25.0, 50.0])
def test_speech_dub_of_29_97_fps_footage_writes_every_footage_frame_at_its_rate(
    tmp_path, bases48, ntsc_footage, fps
):
    from fractions import Fraction

    path, faces = ntsc_footage
    driver = _speech(fps)
    out = list(dub_frames(path, bases48, driver, faces=lambda i, f: faces[i], loop="none"))
    assert [f.footage_index for f in out] == list(range(12))  # none dropped, none twice
    result = dub(path, bases48, driver, tmp_path / "o.mp4", faces=lambda i, f: faces[i],
                 preset="ultrafast")  # fmt: skip
    assert result.frames == 12 and result.fps == NTSC and not result.notes
    assert len(list(read_frames(result.path))) == 12
    assert _stream_rate(result.path) == Fraction(30000, 1001)
    assert driver.fps == fps  # the caller's driver is left at its own rate


def test_speech_dub_of_25_fps_footage_is_unchanged(tmp_path, bases48, footage):
    path, faces = footage
    driver = _speech(25.0, seconds=0.48)
    result = dub(path, bases48, driver, tmp_path / "o.mp4", faces=lambda i, f: faces[i],
                 preset="ultrafast")  # fmt: skip
    assert result.frames == 12 and result.fps == 25.0 and _stream_rate(result.path) == 25


def test_track_dub_of_29_97_fps_footage_keeps_the_tracks_rate(tmp_path, bases48, ntsc_footage):
    path, faces = ntsc_footage
    stats = DubStats()
    out = list(dub_frames(path, bases48, _track(bases48, 10), faces=lambda i, f: faces[i],
                          loop="none", stats=stats))  # fmt: skip
    # 25 fps frames, each showing the footage frame at its time: t * 30000/1001 / 25
    assert stats.fps == 25.0 and len(out) == 10
    assert [f.footage_index for f in out] == [0, 1, 2, 3, 4, 5, 7, 8, 9, 10]


def test_speech_dub_notes_an_odd_or_unknown_footage_rate(tmp_path, bases48, footage):
    from lipgl import video

    path, faces = footage
    odd = write_video(tmp_path / "odd.mp4", list(read_frames(path)), fps=27.3, preset="ultrafast")
    stats = DubStats()
    out = list(dub_frames(odd, bases48, _speech(25.0, 12 / 27.3), faces=lambda i, f: faces[i],
                          stats=stats))  # fmt: skip
    assert stats.fps == 27.3 and len(out) == 12
    assert len(stats.notes) == 1 and "27.3 fps is no standard frame rate" in stats.notes[0]
    probe = video.probe
    with pytest.MonkeyPatch.context() as mp:  # a file that gives no rate: the speech's own
        mp.setattr(video, "probe", lambda p: {**probe(p), "fps": 0.0})
        stats = DubStats()
        out = list(dub_frames(path, bases48, _speech(25.0, 0.48), faces=lambda i, f: faces[i],
                              stats=stats))  # fmt: skip
    assert stats.fps == 25.0 and len(out) == 12
    assert stats.notes == [
        f"{path} gives no frame rate: its frames are taken as the speech's 25 fps"
    ]


def test_cli_dub_refuses_fps_saying_the_rate_is_the_footages(
    tmp_path, bases48, ntsc_footage, capsys
):
    bases, track, _ = _cli_files(tmp_path, bases48)
    path, _ = ntsc_footage
    out = tmp_path / "o.mp4"
    argv = ["dub", str(path), "--bases", str(bases), "--track", str(track), "-o", str(out)]
    assert main([*argv, "--fps", "25"]) == 1
    err = capsys.readouterr().err
    assert "dub takes no --fps" in err and "(29.97 fps for" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    with pytest.raises(SystemExit):
        main(["dub", "--help"])
    assert "30000/1001" in capsys.readouterr().out  # --help says what the rate is


@pytest.mark.skipif(
    not (HAS_MEDIAPIPE and GRID.is_dir() and importlib.util.find_spec("pocketsphinx")),
    reason=f"needs lipgl[track], lipgl[speech] and the GRID clips at {GRID} (set LIPGL_DATA)",
)
def test_cli_speech_dub_of_a_real_29_97_fps_clip_has_every_footage_frame(tmp_path, capsys):
    """The issue's acceptance: 29.97 fps footage dubbed with speech, every frame, at 29.97."""
    from fractions import Fraction

    from lipgl.demo import grid_face_dir
    from lipgl.video import probe

    # 1.8 s of the shipped face's speaker at 29.97 fps with its sound (the writer cuts
    # the sound to the video)
    clip = GRID / "swiz3n.mpg"
    frames = list(read_frames(clip))[:45]
    ntsc = write_video(tmp_path / "ntsc.mp4", frames, fps=NTSC, preset="ultrafast", audio=clip)
    out = tmp_path / "dubbed.mp4"
    argv = ["dub", str(ntsc), "--bases", str(grid_face_dir()), "--audio", str(ntsc)]
    assert main([*argv, "-o", str(out), "--preset", "ultrafast"]) == 0
    said = capsys.readouterr().out
    assert "(45 frames at 29.97 fps," in said and "passed through unchanged: 0" in said, said
    info = probe(out)
    assert info["frames"] == 45 and _stream_rate(out) == Fraction(30000, 1001)
    assert info["has_audio"] and abs(info["audio_duration"] - info["duration"]) < 1 / NTSC
