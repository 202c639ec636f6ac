"""The batch engines, in this process: JobRunner on tiny jobs, and both engines' scheduling.

The real engines run their workers in other processes (spawned worker processes,
Ray actors), which neither a test's assertions nor mutation testing can see
into. Here the same code runs in this process:

- :class:`JobRunner` renders small real jobs (the demo faces at 64x48, a few
  frames; and drawn faces of lipgl's 48-point scheme), its frames compared with
  the Synthesizer's own render of the same job;
- :func:`run_local` gets a stand-in ``multiprocessing`` context whose processes are
  threads running the real ``_worker_main`` (with a stand-in JobRunner and
  ``signal`` module, which only the main thread may use), their pipes real pipes;
- :func:`run_ray` gets a stand-in ``ray`` module whose actors are the real
  :class:`RayWorker` (with a stand-in JobRunner), their tasks run when waited for.
"""

from __future__ import annotations

import json
import logging
import math
import os
import signal as real_signal
import sys
import threading
import time
import types
import wave
from multiprocessing import Pipe
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as real_wait
from pathlib import Path

import numpy as np
import pytest

import lipgl.batch as lipgl_batch
from lipgl.batch import ManifestError, load_manifest, local, ray_engine
from lipgl.batch import jobs as jobs_mod
from lipgl.batch.jobs import JobResult, JobRunner, JobStopped, describe_error
from lipgl.batch.manifest import Job, Options
from lipgl.demo import demo_dir
from lipgl.drive.base import Resampled
from lipgl.drive.choose import match_labels, track_driver, transfer_driver
from lipgl.drive.mouth import MouthDriver
from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver
from lipgl.errors import InputError, LipglError, LipglWarning
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.realface import landmarks as lm
from lipgl.settings import Settings
from lipgl.synth import Synthesizer
from lipgl.testing import smooth_images
from lipgl.video import probe

SIZE = (64, 48)  # every demo job renders this small: the frames, not the start-up, cost
FAST = {"preset": "ultrafast", "size": SIZE}


def partials(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if ".partial-" in p.name]


# --------------------------------------------------------------------------- inputs


@pytest.fixture(scope="module")
def demo() -> Path:
    return demo_dir()


@pytest.fixture(scope="module")
def files(tmp_path_factory, demo) -> dict[str, Path]:
    """Tracks and base sets on disk: the demo's, cut short, and drawn scheme faces."""
    root = tmp_path_factory.mktemp("inputs")
    track = Track.load(demo / "konnichiwa.track.json")
    out = {"root": root, "face_a": demo / "face_a", "face_b": demo / "face_b"}
    short = Track(track.points[10:14], track.indices, track.fps, track.image_size)
    out["short"] = short.save(root / "short.track.json")
    # the same motion in a 256x256 frame: a track of another frame size
    half = Track(track.points[10:14] / 2, track.indices, track.fps, (256, 256))
    out["half"] = half.save(root / "half.track.json")
    # the demo faces with automatic labels (B0..B5): a transfer by label names nothing
    for name in ("face_a", "face_b"):
        b = BaseSet.load(demo / name)
        auto = BaseSet(b.images, b.points, tuple(f"B{j}" for j in range(b.m)), b.triangles)
        out[f"{name}_auto"] = auto.save(root / f"{name}_auto")
    # lipgl's 48-point scheme: two drawn people, and tracks of their faces
    openings = [0.0, 3.0, 6.0, 9.0]
    target = BaseSet(
        smooth_images(4, (128, 128), seed=3, detail=4.0),
        np.stack([scheme_face(o) for o in openings]),
        ("N", "A", "I", "O"),
        point_names=lm.SCHEME.names,
    )
    out["scheme"] = target.save(root / "scheme")
    source = BaseSet(
        smooth_images(4, (128, 128), seed=5, detail=4.0),
        np.stack([scheme_face(o, centre=(62.0, 64.0), scale=0.75) for o in openings]),
        ("N", "A", "I", "O"),
        point_names=lm.SCHEME.names,
    )
    out["scheme_source"] = source.save(root / "scheme_source")
    # the target's bases labelled wrongly: "match" pairs them again by lip shape
    wrong = BaseSet(target.images, target.points, ("O", "I", "A", "N"), point_names=lm.SCHEME.names)
    out["scheme_wrong"] = wrong.save(root / "scheme_wrong")
    out["moving"] = moving_track((128, 128)).save(root / "moving.track.json")
    out["moving_half"] = moving_track((256, 256), scale=2.0).save(root / "moving_half.track.json")
    far = moving_track((128, 128))
    far = Track(far.points + np.array([22.0, 0.0]), far.indices, far.fps, far.image_size)
    out["far"] = far.save(root / "far.track.json")
    out["audio"] = tone(root / "tone.wav", seconds=0.5)
    return out


def scheme_face(opening: float = 2.0, centre=(64.0, 60.0), scale: float = 0.8) -> np.ndarray:
    """A drawn face in the 48-point scheme order, (48, 2) pixels (as tests/test_dub.py's)."""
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


def moving_track(image_size, scale: float = 1.0, frames: int = 5) -> Track:
    """A scheme track whose mouth opens and closes while the head moves and turns."""
    points = []
    for t in range(frames):
        face = scheme_face(4.5 + 4.5 * math.sin(t), centre=(64.0 + 2 * t, 60.0 - t))
        angle, s = 0.03 * t, 1.0 + 0.04 * t
        rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        centre = face.mean(axis=0)
        points.append(((face - centre) @ rot.T * s + centre) * scale)
    return Track(np.stack(points), np.arange(lm.SCHEME.n), 25.0, image_size)


def tone(path: Path, seconds: float) -> Path:
    rate = 16000
    t = np.arange(int(rate * seconds)) / rate
    samples = (8000 * np.sin(2 * np.pi * 440 * t)).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(samples.tobytes())
    return path


def job(bases, track, output="clip.mp4", number=1, **options) -> Job:
    return Job(f"job-{number}", number, Path(bases), Path(track), output, Options(**options))


def render(bases, drive, transfer_from=None, transfer=None, size=None, align=None, **fit):
    """The frames ``lipgl render`` draws of ``drive``: what a job must write.

    A Track is driven by :func:`~lipgl.drive.choose.track_driver` (``align``: None the
    tool's, True also the similarity fit of a hand-marked track, False neither).
    """
    if not isinstance(bases, BaseSet):
        bases = BaseSet.load(bases)
    settings = Settings(align=align is not False, **fit)
    if isinstance(drive, Track):
        source = transfer_from
        if source is not None and not isinstance(source, BaseSet):
            source = BaseSet.load(source)
        fit_align = align is True
        bases, drive, _ = track_driver(
            drive, bases, source, transfer, settings, fit_align=fit_align
        )
    with Synthesizer(bases, settings=settings, size=size) as synth:
        return list(synth.frames(drive))


def same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


# --------------------------------------------------------------------------- spies


class Written:
    """Every write_video call of the jobs (its frames kept), then the real writer."""

    def __init__(self, monkeypatch) -> None:
        self.calls: list[dict] = []
        real = jobs_mod.write_video

        def spy(path, frames, **kwargs):
            call = {"path": Path(path), "frames": [], **kwargs}
            self.calls.append(call)

            def kept():
                for frame in frames:
                    call["frames"].append(frame.copy())
                    yield frame

            return real(path, kept(), **kwargs)

        monkeypatch.setattr(jobs_mod, "write_video", spy)

    @property
    def frames(self) -> list[np.ndarray]:
        (call,) = self.calls
        return call["frames"]


@pytest.fixture
def written(monkeypatch) -> Written:
    return Written(monkeypatch)


@pytest.fixture
def synths(monkeypatch) -> list:
    """The Synthesizers the jobs make (each with the keywords it was given and closes)."""
    made = []

    class Recorded(Synthesizer):
        def __init__(self, baseset, **kwargs):
            super().__init__(baseset, **kwargs)
            self.kwargs = kwargs
            self.closes = 0
            made.append(self)

        def close(self):
            self.closes += 1
            super().close()

    monkeypatch.setattr(jobs_mod, "Synthesizer", Recorded)
    return made


@pytest.fixture
def runner(tmp_path):
    r = JobRunner(tmp_path / "out")
    yield r
    r.close()


# --------------------------------------------------------------------------- JobRunner


def test_a_job_renders_its_track_into_its_video(files, tmp_path, written, synths):
    runner = JobRunner(tmp_path / "out")
    j = job(files["face_a"], files["short"], "deep/er/clip.mp4", number=7, fps=10, crf=30,
            audio=files["audio"], **FAST)  # fmt: skip
    before = time.perf_counter()
    try:
        result = runner.run(j)
    finally:
        runner.close()
    took = time.perf_counter() - before
    assert (result.id, result.line, result.status, result.output) == (
        "job-7",
        7,
        "done",
        "deep/er/clip.mp4",
    )
    # 4 frames at the track's 25 fps are 0.16 s: at 10 fps, 2 frames of the same time
    assert result.frames == 2 and result.error is None and result.warnings == ()
    assert 0 < result.seconds <= took
    video = tmp_path / "out" / "deep" / "er" / "clip.mp4"
    info = probe(video)
    assert (info["width"], info["height"], info["frames"], info["fps"]) == (64, 48, 2, 10.0)
    assert info["has_audio"]
    (call,) = written.calls
    assert call["path"] == video
    assert (call["fps"], call["crf"], call["preset"], call["audio"]) == (
        10,
        30,
        "ultrafast",
        files["audio"],
    )
    track = Track.load(files["short"])
    _, drive, _ = track_driver(track, BaseSet.load(files["face_a"]))
    assert same(call["frames"], render(files["face_a"], Resampled(drive, 10.0), size=SIZE))
    assert not partials(tmp_path)
    # the runner made one Synthesizer and closed it with itself
    (synth,) = synths
    assert synth.closes == 1 and runner.contexts_made == 1


def test_the_tracks_frame_rate_is_the_default(files, runner, written):
    result = runner.run(job(files["face_a"], files["short"], **FAST))
    assert result.status == "done", result.error
    (call,) = written.calls
    assert call["fps"] == 25.0 and call["crf"] == 18 and call["audio"] is None
    assert probe(runner.outdir / "clip.mp4")["fps"] == 25.0


def test_every_option_reaches_the_driver_or_the_synthesizer(files, tmp_path, synths, written):
    runner = JobRunner(tmp_path / "out", backend="egl")
    options = dict(k=2, method="paper", power=2.0, smooth=1.5, preset="ultrafast")
    aligns = (None, True, False)
    try:
        for number, align in enumerate(aligns):
            j = job(files["face_a"], files["short"], f"{number}.mp4", number, size=(32, 24),
                    align=align, **options)  # fmt: skip
            assert runner.run(j).status == "done"
    finally:
        runner.close()
    (synth,) = synths  # one draws all three: the fit's options are the drivers'
    assert synth.baseset.labels == ("A", "I", "U", "E", "O", "N")
    assert set(synth.kwargs) == {"settings", "size", "backend"}
    assert (synth.kwargs["size"], synth.kwargs["backend"]) == ((32, 24), "egl")
    assert synth.settings.power == 2.0
    track = Track.load(files["short"])
    fit = dict(k=2, method="paper", power=2.0, smooth=1.5)
    drawn = [call["frames"] for call in written.calls]
    for frames, align in zip(drawn, aligns, strict=True):
        assert same(frames, render(files["face_a"], track, size=(32, 24), align=align, **fit))
    assert not same(drawn[0], drawn[1])  # the similarity fit asked for
    assert not same(drawn[0], render(files["face_a"], track, size=(32, 24)))  # k, method, smooth
    assert probe(tmp_path / "out" / "1.mp4")["width"] == 32


def test_the_backend_is_the_runners(files, tmp_path):
    runner = JobRunner(tmp_path / "out", backend="no-such-backend")
    try:
        result = runner.run(job(files["face_a"], files["short"], **FAST))
    finally:
        runner.close()
    assert result.status == "failed" and "no-such-backend" in result.error


def test_synthesizers_are_kept_per_base_set_and_options(files, tmp_path, synths):
    runner = JobRunner(tmp_path / "out", cache_size=2)
    a, b = files["face_a"], files["face_b"]
    steps = [
        (job(a, files["short"], "1.mp4", 1, **FAST), 1),
        (job(a, files["short"], "2.mp4", 2, **FAST), 1),  # the same: reused
        (job(a, files["short"], "3.mp4", 3, power=2.0, **FAST), 2),  # another power: another
        (job(a, files["short"], "4.mp4", 4, **FAST), 2),  # the first again, still kept
        (job(b, files["short"], "5.mp4", 5, transfer_from=a, **FAST), 3),  # drops power 2's
        (job(a, files["short"], "6.mp4", 6, **FAST), 3),
        (job(a, files["short"], "7.mp4", 7, power=2.0, **FAST), 4),  # made again
    ]
    try:
        for j, made in steps:
            assert runner.run(j).status == "done", j.id
            assert runner.contexts_made == made == len(synths), j.id
            assert len(runner._synths) == min(made, 2)
        assert [s.closes for s in synths] == [0, 1, 1, 0]  # the least recently used closed
    finally:
        runner.close()
    assert [s.closes for s in synths] == [1, 1, 1, 1]


@pytest.mark.parametrize(
    "change, made",
    [
        ({"size": (32, 24)}, 2),
        ({"power": 1.0}, 2),
        ({"transfer_from": "face_a"}, 2),
        ({"transfer": "retarget"}, 2),
        # the fit's options are the drivers': the same Synthesizer draws them
        ({"k": 3}, 1),
        ({"method": "paper"}, 1),
        ({"smooth": 0.0}, 1),
        ({"align": True}, 1),
    ],
)
def test_each_drawing_option_gets_its_own_synthesizer(files, tmp_path, change, made):
    runner = JobRunner(tmp_path / "out")
    change = {k: files[v] if k == "transfer_from" else v for k, v in change.items()}
    # a track the other mode can read: retargeting needs the scheme's points
    scheme = "transfer" in change
    bases, track = (
        (files["scheme"], files["moving"]) if scheme else (files["face_b"], files["short"])
    )
    size = {"size": SIZE} if "size" not in change else {}
    try:
        first = runner.run(job(bases, track, "1.mp4", 1, preset="ultrafast", **size))
        assert first.status == "done"
        second = runner.run(job(bases, track, "2.mp4", 2, preset="ultrafast", **size, **change))
    finally:
        runner.close()
    assert second.status == "done", second.error
    assert runner.contexts_made == made


def test_a_failed_job_is_a_result_and_its_base_sets_synthesizers_are_dropped(
    files, tmp_path, synths
):
    runner = JobRunner(tmp_path / "out")
    a, b = files["face_a"], files["face_b"]
    try:
        for n, j in enumerate(
            [
                job(a, files["short"], **FAST),
                job(a, files["short"], power=2.0, **FAST),
                job(b, files["short"], transfer_from=a, **FAST),
            ]  # fmt: skip
        ):
            assert runner.run(j.__class__(j.id, j.line, j.bases, j.track, f"{n}.mp4", j.options))
        missing = files["root"] / "nope.track.json"
        bad = job(a, missing, "bad/x.mp4", number=9, **FAST)
        result = runner.run(bad)
        assert (result.id, result.line, result.status, result.output) == (
            "job-9",
            9,
            "failed",
            "bad/x.mp4",
        )
        assert result.frames == 0 and result.warnings == ()
        assert result.error == f"TrackError: {missing}: no such track file"
        assert [s.closes for s in synths] == [1, 1, 0]  # face_a's two, not face_b's
        assert list(runner._synths) == [next(iter(runner._synths))]
        assert runner.run(job(a, files["short"], "again.mp4", **FAST)).status == "done"
        assert runner.contexts_made == 4  # made afresh
        # face_b driven from face_a fails: its Synthesizer goes, face_a's new one stays
        result = runner.run(job(b, missing, "bad/y.mp4", transfer_from=a, **FAST))
        assert result.status == "failed"
        assert [s.closes for s in synths] == [1, 1, 1, 0]
        assert len(runner._synths) == 1
    finally:
        runner.close()
    assert not (tmp_path / "out" / "bad" / "x.mp4").exists()


def test_an_unreadable_base_set_fails_its_job_only(files, tmp_path, runner):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "baseset.json").write_text('{"format": "lipgl-baseset", "bases": [')
    result = runner.run(job(broken, files["short"], **FAST))
    assert result.status == "failed" and result.error.startswith("BaseSetError: ")
    assert str(broken / "baseset.json") in result.error
    assert "(an internal error)" not in result.error
    assert runner.run(job(files["face_a"], files["short"], "ok.mp4", **FAST)).status == "done"


def test_an_internal_error_is_a_failed_result_too(files, runner, monkeypatch):
    def boom(*args, **kwargs):
        raise ZeroDivisionError("division  by\nzero")

    monkeypatch.setattr(jobs_mod, "write_video", boom)
    result = runner.run(job(files["face_a"], files["short"], **FAST))
    assert result.status == "failed" and result.frames == 0
    assert result.error == "ZeroDivisionError: division by zero (an internal error)"
    assert result.seconds > 0


def test_warnings_are_kept_once_each_on_one_line(files, runner, monkeypatch):
    real = jobs_mod.track_driver

    def noisy(*args, **kwargs):
        for _ in range(3):
            jobs_mod.warnings.warn("first\n   warning", UserWarning, stacklevel=1)
        jobs_mod.warnings.warn("second", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(jobs_mod, "track_driver", noisy)
    result = runner.run(job(files["face_a"], files["short"], **FAST))
    again = runner.run(job(files["face_a"], files["short"], "again.mp4", **FAST))
    assert result.status == "done"
    assert result.warnings == again.warnings == ("first warning", "second")


@pytest.mark.parametrize("align", [None, False])
def test_a_hand_marked_track_of_another_frame_size_is_refused(files, runner, align):
    result = runner.run(job(files["face_a"], files["half"], align=align, **FAST))
    assert result.status == "failed"
    assert result.error.startswith(f"TrackError: {files['half']}: ")
    assert "256x256" in result.error
    assert not (runner.outdir / "clip.mp4").exists()


def test_a_hand_marked_track_of_another_frame_size_is_fitted_with_align(files, runner, written):
    result = runner.run(job(files["face_a"], files["half"], align=True, **FAST))
    assert result.status == "done", result.error
    want = render(files["face_a"], Track.load(files["half"]), size=SIZE, align=True)
    assert same(written.frames, want)


OPTS = {"k": 2, "method": "paper", "smooth": 1.5}  # all three unlike the defaults
# each of OPTS changed (the joint model of four bases opening alike has one component)
VARIANTS = ({"k": 1}, {"method": "joint", "k": 1}, {"smooth": 0.0})


def test_a_scheme_track_drives_the_mouth_with_the_head_pose_removed(files, runner, written):
    result = runner.run(job(files["scheme"], files["moving"], preset="ultrafast", **OPTS))
    assert result.status == "done", result.error
    assert result.warnings == ()  # aligned: no warning about where the face sits
    track = Track.load(files["moving"])
    want = render(files["scheme"], MouthDriver(track, **OPTS), **OPTS)
    assert same(written.frames, want)
    # the test's power: the track itself, or another fit, draws other frames
    assert not same(want, render(files["scheme"], TrackDriver(track, **OPTS), **OPTS))
    for change in VARIANTS:
        other = MouthDriver(track, **{**OPTS, **change})
        assert not same(want, render(files["scheme"], other, **OPTS))


def test_a_scheme_track_of_another_frame_size_is_aligned_too(files, runner, written):
    result = runner.run(job(files["scheme"], files["moving_half"], preset="ultrafast"))
    assert result.status == "done", result.error
    want = render(files["scheme"], MouthDriver(Track.load(files["moving_half"])))
    assert same(written.frames, want)


def test_align_false_fits_a_scheme_track_as_it_is_and_says_where_it_sits(files, runner, written):
    result = runner.run(job(files["scheme"], files["far"], preset="ultrafast", align=False))
    assert result.status == "done", result.error
    (note,) = result.warnings
    assert "does not sit on the bases' face" in note and "align=True" in note
    with pytest.warns(LipglWarning, match="does not sit on the bases' face"):  # as the job said
        drawn = render(files["scheme"], Track.load(files["far"]), align=False)
    assert same(written.frames, drawn)
    # aligned (the default), the same track draws no such warning
    quiet = runner.run(job(files["scheme"], files["far"], "quiet.mp4", preset="ultrafast"))
    assert quiet.status == "done" and quiet.warnings == ()


def test_retargeting_carries_the_lip_motion_onto_the_bases(files, runner, written):
    j = job(files["scheme"], files["moving"], preset="ultrafast", transfer="retarget", **OPTS)
    result = runner.run(j)
    assert result.status == "done", result.error
    track = Track.load(files["moving"])
    scheme = BaseSet.load(files["scheme"])
    _, drive = transfer_driver("retarget", track, scheme, settings=Settings(**OPTS))
    want = render(scheme, drive, **OPTS)
    assert same(written.frames, want)
    assert not same(want, render(scheme, MouthDriver(track, **OPTS), **OPTS))
    for change in VARIANTS:
        _, drive = transfer_driver(
            "retarget", track, scheme, settings=Settings(**{**OPTS, **change})
        )
        assert not same(want, render(scheme, drive, **OPTS))


def test_retargeting_takes_a_track_of_any_frame_size(files, runner, written):
    j = job(files["scheme"], files["moving_half"], preset="ultrafast", transfer="retarget",
            align=False)  # fmt: skip
    result = runner.run(j)
    assert result.status == "done", result.error
    scheme = BaseSet.load(files["scheme"])
    _, drive = transfer_driver("retarget", Track.load(files["moving_half"]), scheme)
    assert same(written.frames, render(scheme, drive))


def test_named_bases_carry_the_motion_by_label(files, runner, written, synths):
    j = job(files["face_b"], files["short"], transfer_from=files["face_a"], **FAST)
    result = runner.run(j)
    assert result.status == "done", result.error
    (synth,) = synths
    a, b = BaseSet.load(files["face_a"]), BaseSet.load(files["face_b"])
    assert synth.baseset.labels == b.labels  # it draws b: the driver carries a's motion
    want = render(b, Track.load(files["short"]), size=SIZE, transfer_from=a)
    assert same(written.frames, want)
    # and that is lipgl render's route: fitted on a (aligned, as render fits), carried
    carried = TransferDriver(a, TrackDriver(Track.load(files["short"]), align=True))
    assert same(want, render(b, carried, size=SIZE))


@pytest.mark.parametrize("transfer", ["labels", None])
def test_a_transfer_by_automatic_labels_is_refused(files, runner, transfer):
    j = job(files["face_b_auto"], files["short"], transfer=transfer,
            transfer_from=files["face_a_auto"], **FAST)  # fmt: skip
    result = runner.run(j)
    assert result.status == "failed"
    if transfer == "labels":
        assert result.error.startswith("InputError: transfer='labels' pairs the bases by label")
    else:  # their default is retargeting, which needs the scheme's points
        assert result.error.startswith("InputError: ") and "48 points" in result.error


def test_match_pairs_the_labels_by_lip_shape(files, runner, written, synths):
    j = job(files["scheme_wrong"], files["moving"], preset="ultrafast", transfer="match",
            transfer_from=files["scheme_source"])  # fmt: skip
    result = runner.run(j)
    assert result.status == "done", result.error
    source, wrong = BaseSet.load(files["scheme_source"]), BaseSet.load(files["scheme_wrong"])
    matched = match_labels(source, wrong)
    assert matched.labels == ("N", "A", "I", "O")
    (synth,) = synths
    assert synth.baseset.labels == matched.labels
    track = Track.load(files["moving"])
    want = render(matched, track, transfer_from=source)
    assert same(written.frames, want)
    assert not same(want, render(wrong, track, transfer_from=source))


def test_a_job_asked_to_stop_raises_and_leaves_nothing(files, tmp_path):
    asked = []

    def stop():
        asked.append(1)
        return len(asked) >= 3

    runner = JobRunner(tmp_path / "out", stop=stop)
    try:
        with pytest.raises(JobStopped):
            runner.run(job(files["face_a"], files["short"], **FAST))
    finally:
        runner.close()
    assert len(asked) == 3
    assert not (tmp_path / "out" / "clip.mp4").exists() and not partials(tmp_path)


def test_a_job_never_asked_to_stop_is_asked_before_every_frame(files, tmp_path, written):
    asked = []
    runner = JobRunner(tmp_path / "out", stop=lambda: asked.append(1) or False)
    try:
        result = runner.run(job(files["face_a"], files["short"], **FAST))
    finally:
        runner.close()
    assert result.status == "done" and len(asked) == 4 == len(written.frames)


# --------------------------------------------------------------------------- local engine


class Died(BaseException):
    """The worker process is gone (SIGKILL, a crash): nothing of it runs on."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


class FakeSignal:
    """The worker's ``signal`` module: handlers kept per thread (per stand-in process)."""

    SIGINT, SIGTERM = real_signal.SIGINT, real_signal.SIGTERM
    SIG_IGN, SIG_DFL = real_signal.SIG_IGN, real_signal.SIG_DFL

    def __init__(self) -> None:
        self.handlers: dict[int, dict] = {}

    def signal(self, signum, handler):
        self.handlers.setdefault(threading.get_ident(), {})[signum] = handler

    def deliver_sigterm(self) -> None:
        """SIGTERM arrives in the calling stand-in process."""
        handler = self.handlers.get(threading.get_ident(), {}).get(self.SIGTERM, self.SIG_DFL)
        if handler in (self.SIG_DFL, None):
            raise Died(-15)
        if handler != self.SIG_IGN:
            handler(self.SIGTERM, None)


class WorkerEnd:
    """The worker's end of its pipe, where the stand-in process's signals land."""

    def __init__(self, conn: Connection, process: ThreadProcess) -> None:
        self.conn, self.process = conn, process
        self.received: list = []

    def send(self, obj) -> None:
        self.process.check(terminate=False)
        self.conn.send(obj)
        if self.process.die_after_send:
            raise Died(-9)

    def recv(self):
        while not self.conn.poll(0.002):
            self.process.check()
        obj = self.conn.recv()
        self.received.append(obj)
        return obj

    def close(self) -> None:
        self.conn.close()


class ThreadProcess:
    """multiprocessing.Process's part that run_local uses, as a thread.

    Its sentinel is a pipe whose write end closes when the thread ends, its pipe end
    a duplicate of the child's (the parent closes its copy, as with a real process).
    ``terminate`` delivers SIGTERM to the worker at its next wait (or the stand-in
    runner's next frame); ``kill`` makes it die there, exit code -9.
    """

    def __init__(self, ctx, target, args, name, daemon) -> None:
        self.ctx, self.target, self.args = ctx, target, args
        self.name, self.daemon = name, daemon
        self.sentinel, self._done = os.pipe()
        self.exitcode = None
        self.calls: list[str] = []
        self.die_after_send = False
        self._terminated = threading.Event()
        self._delivered = False
        self._killed = threading.Event()
        self._thread = threading.Thread(target=self._main, name=name, daemon=True)
        ctx.processes.append(self)

    def start(self) -> None:
        self.end = WorkerEnd(Connection(os.dup(self.args[0].fileno())), self)
        self.ctx.by_thread[self._thread] = self
        self._thread.start()

    def _main(self) -> None:
        code = 0
        try:
            self.target(self.end, *self.args[1:])
        except Died as exc:
            code = exc.code
        except BaseException:  # an uncaught error ends a Python process with 1
            code = 1
        finally:
            self.end.close()
            self.exitcode = code
            os.close(self._done)

    def check(self, terminate: bool = True) -> None:
        """Where a signal sent to this process takes effect."""
        if self._killed.is_set():
            raise Died(-9)
        if terminate and self._terminated.is_set() and not self._delivered:
            self._delivered = True
            self.ctx.signal.deliver_sigterm()

    @property
    def terminated(self) -> bool:
        return self._terminated.is_set()

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def join(self, timeout=None) -> None:
        self.calls.append(f"join {timeout}")
        self._thread.join(timeout)

    def terminate(self) -> None:
        self.calls.append("terminate")
        self._terminated.set()

    def kill(self) -> None:
        self.calls.append("kill")
        self._killed.set()


class FakeContext:
    """multiprocessing.get_context("spawn"), with threads for processes."""

    def __init__(self, signal: FakeSignal) -> None:
        self.signal = signal
        self.processes: list[ThreadProcess] = []
        self.by_thread: dict = {}
        self.methods: list[str] = []

    def Pipe(self):  # noqa: N802 - multiprocessing's name
        return Pipe()

    def Process(self, target, args, name, daemon):  # noqa: N802
        return ThreadProcess(self, target, args, name, daemon)

    def current(self) -> ThreadProcess | None:
        return self.by_thread.get(threading.current_thread())  # None: called directly

    def close(self) -> None:
        for p in self.processes:
            p._killed.set()
        for p in self.processes:
            p._thread.join(5)
            os.close(p.sentinel)


class FakeRunner:
    """The worker's JobRunner: what each job does is in its id.

    ``ok-*`` finishes at once; ``die-*`` leaves a temporary file and the process dies
    (exit code -9); ``last-*`` finishes, and the process dies right after sending its
    result; ``hold-*`` renders until SIGTERM (its writer then removes its temporary
    file); ``finish-*`` finishes just as SIGTERM comes; ``stuck-*`` leaves a
    temporary file and ignores SIGTERM (it dies when killed); ``wait-*`` finishes
    when its gate (``world.gates[id]``) opens.
    """

    def __init__(self, world, outdir, backend=None) -> None:
        self.world, self.outdir, self.backend = world, Path(outdir), backend
        self.closed = False
        self.ran: list[str] = []
        if world.fail_start:
            raise Died(world.fail_start)
        world.runners.append(self)

    def partial(self, job) -> Path:
        out = self.outdir / job.output
        out.parent.mkdir(parents=True, exist_ok=True)
        temp = out.with_name(f".{out.name}.partial-0123abcd{out.suffix}")
        temp.write_bytes(b"half a video")
        return temp

    def run(self, job) -> JobResult:
        process = self.world.ctx.current()
        self.ran.append(job.id)
        self.world.started.append(job.id)
        self.world.seen.append(job)
        kind = job.id.split("-")[0]
        if kind == "die":
            self.partial(job)
            raise Died(-9)
        if kind == "last":
            process.die_after_send = True
        if kind == "orphan":  # its pipe end stays open after it died
            self.world.leaked.append(os.dup(process.end.conn.fileno()))
            raise Died(-11)
        if kind == "hold":
            temp = self.partial(job)
            try:
                while True:
                    process.check()
                    time.sleep(0.002)
            except KeyboardInterrupt:
                temp.unlink()
                raise
        if kind == "finish":
            while not process.terminated:
                process.check(terminate=False)
                time.sleep(0.002)
        if kind == "stuck":
            self.partial(job)
            while True:
                process.check(terminate=False)
                time.sleep(0.002)
        if kind == "wait":
            while not self.world.gates[job.id].wait(0.002):
                process.check()
        return JobResult(job.id, job.line, "done", job.output, frames=job.line, seconds=0.5)

    def close(self) -> None:
        self.closed = True


class World:
    """The stand-ins of one test: the context, the signal module, the runners made."""

    def __init__(self, monkeypatch, tmp_path) -> None:
        self.signal = FakeSignal()
        self.ctx = FakeContext(self.signal)
        self.runners: list[FakeRunner] = []
        self.started: list[str] = []
        self.seen: list[Job] = []
        self.leaked: list[int] = []
        self.gates: dict[str, threading.Event] = {}
        self.fail_start = 0
        self.out = tmp_path / "out"
        self.results: list[JobResult] = []
        self.pending: list = []
        monkeypatch.setattr(local, "signal", self.signal)
        monkeypatch.setattr(local, "JobRunner", lambda outdir, backend=None: FakeRunner(
            self, outdir, backend))  # fmt: skip
        monkeypatch.setattr(local, "remove_pending", lambda: self.pending.append(1))
        monkeypatch.setattr(local, "_STOP_GRACE", 2.0)
        monkeypatch.setenv("LP_NUM_THREADS", "unset")

        def get_context(method):
            self.ctx.methods.append(method)
            return self.ctx

        monkeypatch.setattr(local.multiprocessing, "get_context", get_context)

    def jobs(self, *ids: str, groups: str = "") -> list[Job]:
        """Jobs named ``ids``; ``groups``: one letter per job, its base set (default all a)."""
        groups = groups or "a" * len(ids)
        return [
            Job(i, n, self.out.parent / f"faces-{g}", self.out.parent / "t.json", f"{g}/{i}.mp4")
            for n, (i, g) in enumerate(zip(ids, groups, strict=True), start=1)
        ]

    def run(self, jobs, workers=2, threads=3, **kwargs) -> None:
        local.run_local(jobs, self.out, workers, threads, self.results.append, **kwargs)

    def ids(self) -> list[str]:
        return [r.id for r in self.results]

    def by_id(self) -> dict[str, JobResult]:
        return {r.id: r for r in self.results}


@pytest.fixture
def world(monkeypatch, tmp_path):
    w = World(monkeypatch, tmp_path)
    yield w
    w.ctx.close()


def test_local_runs_every_job_and_reports_each_as_it_finishes(world):
    # each job but the first finishes once the one before it in this order is reported
    order = ["ok-2", "wait-1", "wait-4", "wait-3"]
    jobs = world.jobs("wait-1", "ok-2", "wait-3", "wait-4", groups="abab")
    world.gates.update({i: threading.Event() for i in order})
    ready = []

    def on_result(result):
        world.results.append(result)
        following = order[order.index(result.id) + 1 :]
        if following:
            world.gates[following[0]].set()

    local.run_local(jobs, world.out, 2, 3, on_result, backend="egl-x",
                    on_ready=lambda *a: ready.append(a))  # fmt: skip
    assert world.ids() == order
    assert all(r.status == "done" and r.frames == r.line for r in world.results)
    assert ready == [(2, 3)]
    assert world.ctx.methods == ["spawn"]
    assert [p.name for p in world.ctx.processes] == ["lipgl-batch-0", "lipgl-batch-1"]
    assert all(p.daemon and p.target is local._worker_main for p in world.ctx.processes)
    # each worker kept to its base set: one ran a's jobs, the other b's
    assert sorted(r.ran for r in world.runners) == [["ok-2", "wait-4"], ["wait-1", "wait-3"]]
    for runner in world.runners:
        assert runner.backend == "egl-x" and runner.outdir == world.out and runner.closed
    assert os.environ["LP_NUM_THREADS"] == "3"
    # the end: every worker was told (None), left by itself, and was not killed
    for p in world.ctx.processes:
        assert p.end.received[-1] is None and p.exitcode == 0
        assert p.calls[0] == f"join {local._STOP_GRACE}" and "kill" not in p.calls
        assert "terminate" not in p.calls
    # signals: Ctrl-C is the parent's; SIGTERM becomes KeyboardInterrupt
    for handlers in world.signal.handlers.values():
        assert handlers == {
            real_signal.SIGINT: real_signal.SIG_IGN,
            real_signal.SIGTERM: local._on_sigterm,
        }
    assert len(world.signal.handlers) == 2 and world.pending == []


@pytest.mark.parametrize(("workers", "started"), [(5, 3), (1, 1), (0, 1)])
def test_local_starts_at_most_one_worker_per_job(world, workers, started):
    ready = []
    world.run(world.jobs("ok-1", "ok-2", "ok-3"), workers=workers, threads=1,
              on_ready=lambda *a: ready.append(a))  # fmt: skip
    assert len(world.ctx.processes) == started and ready == [(started, 1)]
    assert sorted(world.ids()) == ["ok-1", "ok-2", "ok-3"]


def test_local_tells_ready_once_every_worker_is_up(world, monkeypatch):
    events = []
    up = threading.Event()
    real = local.JobRunner

    def slow_second(outdir, backend=None):
        if len(world.ctx.processes) == 2 and threading.current_thread().name.endswith("-1"):
            up.wait(5)  # the second worker starts once the first has finished a job
        return real(outdir, backend)

    monkeypatch.setattr(local, "JobRunner", slow_second)

    def on_result(result):
        events.append(result.id)
        up.set()

    local.run_local(world.jobs("ok-1", "ok-2", "ok-3", groups="aab"), world.out, 2, 1, on_result,
                    on_ready=lambda *a: events.append(a))  # fmt: skip
    assert events.index((2, 1)) > events.index("ok-1")
    assert events.count((2, 1)) == 1 and len(events) == 4


def test_a_worker_that_dies_fails_its_job_and_is_replaced(world):
    jobs = world.jobs("wait-1", "die-2", "ok-3", "ok-4", "ok-5", groups="abbab")
    world.gates["wait-1"] = threading.Event()  # the other worker is busy until the death
    ready = []

    def on_result(result):
        world.results.append(result)
        world.gates["wait-1"].set()

    before = time.monotonic()
    local.run_local(jobs, world.out, 2, 3, on_result, backend="egl-d",
                    on_ready=lambda *a: ready.append(a))  # fmt: skip
    took = time.monotonic() - before
    dead = world.by_id()["die-2"]
    assert (dead.status, dead.line, dead.output, dead.frames) == ("failed", 2, "b/die-2.mp4", 0)
    assert dead.error == "the worker process died (exit code -9) while rendering"
    assert 0 < dead.seconds <= took
    assert sorted(world.ids()) == ["die-2", "ok-3", "ok-4", "ok-5", "wait-1"]
    assert all(r.status == "done" for r in world.results if r.id != "die-2")
    assert not partials(world.out)  # the dead worker's temporary file is removed
    assert [p.name for p in world.ctx.processes] == [f"lipgl-batch-{i}" for i in range(3)]
    assert ready == [(2, 3)]  # the replacement's start is not another "ready"
    assert world.ctx.processes[-1].target is local._worker_main
    # the replacement is started as the others were
    assert len(world.runners) == 3 and world.runners[2].ran
    for runner in world.runners:
        assert runner.outdir == world.out and runner.backend == "egl-d"
    assert os.environ["LP_NUM_THREADS"] == "3"


def test_a_worker_that_dies_between_jobs_hands_its_next_job_on(world):
    done = threading.Event()

    def on_result(result):
        world.results.append(result)
        if result.id == "last-1":  # the worker is gone before it is sent another job
            world.ctx.processes[0]._thread.join(5)
            done.set()

    local.run_local(world.jobs("last-1", "ok-2"), world.out, 1, 1, on_result)
    assert done.is_set() and world.ctx.processes[0].exitcode == -9
    assert world.ids() == ["last-1", "ok-2"]
    assert [r.status for r in world.results] == ["done", "done"]
    assert len(world.ctx.processes) == 2 and world.runners[1].ran == ["ok-2"]


def test_a_worker_that_cannot_start_stops_the_run(world):
    world.fail_start = 3
    with pytest.raises(LipglError) as info:
        world.run(world.jobs("ok-1", "ok-2"), workers=2)
    assert str(info.value) == (
        "a batch worker process could not start (exit code 3; its error is printed above). "
        "A script that calls lipgl.batch.run must guard its entry point with "
        "'if __name__ == \"__main__\":', since worker processes are started with "
        "multiprocessing's 'spawn', which imports the script again"
    )
    assert world.results == [] and not any(p.is_alive() for p in world.ctx.processes)
    assert len(world.ctx.processes) == 2


@pytest.mark.parametrize(("workers", "jobs"), [(1, 6), (2, 10)])
def test_workers_that_keep_dying_are_restarted_three_times_each(world, workers, jobs):
    ids = [f"die-{i}" for i in range(jobs)]
    world.run(world.jobs(*ids), workers=workers)
    started = 4 * workers  # the first ones and three restarts each
    assert len(world.ctx.processes) == started
    died = [r for r in world.results if "died" in r.error]
    kept = [r for r in world.results if r.error == "the worker processes kept dying; not run"]
    assert len(died) == started and len(kept) == jobs - started
    assert sorted(world.ids()) == sorted(ids) and all(r.status == "failed" for r in kept)
    assert [r.id for r in kept] == ids[started:]


def test_ctrl_c_stops_the_workers_and_keeps_what_finished(world, monkeypatch):
    monkeypatch.setattr(local, "_STOP_GRACE", 0.3)
    jobs = world.jobs("hold-1", "finish-2", "stuck-3", "ok-4", groups="abcd")

    def interrupted_wait(objects):
        while not (ready := real_wait(objects, timeout=0.002)):
            if len(world.started) == 3:  # Ctrl-C while all three render
                raise KeyboardInterrupt
        return ready

    monkeypatch.setattr(local, "wait", interrupted_wait)
    with pytest.raises(KeyboardInterrupt):
        world.run(jobs, workers=3)
    # the job that finished as the signal came is recorded; the others are not
    assert world.ids() == ["finish-2"] and world.results[0].status == "done"
    assert not partials(world.out)  # the stuck worker's file too, after its kill
    hold, finish, stuck = world.ctx.processes
    for p in (hold, finish, stuck):
        assert p.calls.count("terminate") == 1 and not p.is_alive()
    assert "kill" not in hold.calls and "kill" not in finish.calls
    assert stuck.calls.count("kill") >= 1 and stuck.exitcode == -9
    assert hold.exitcode == finish.exitcode == 0  # SIGTERM became KeyboardInterrupt
    assert world.pending == [1, 1]  # both cleaned up what the writer might have left
    assert "ok-4" not in world.started


def test_ctrl_c_before_any_worker_is_up(world, monkeypatch):
    def interrupted(objects):
        raise KeyboardInterrupt

    monkeypatch.setattr(local, "wait", interrupted)
    with pytest.raises(KeyboardInterrupt):
        world.run(world.jobs("hold-1", "hold-2", groups="ab"))
    assert world.results == [] and not partials(world.out)
    assert not any(p.is_alive() for p in world.ctx.processes)
    assert all(p.calls[0] == "terminate" for p in world.ctx.processes)


def test_the_worker_runs_jobs_until_told_to_stop(world):
    parent, child = Pipe()
    j = world.jobs("ok-1")[0]
    parent.send(j)
    parent.send(None)
    local._worker_main(child, str(world.out), 4, "egl-y")
    assert parent.recv() == ("ready", os.getpid())
    kind, result = parent.recv()
    assert kind == "result" and result.id == "ok-1" and result.status == "done"
    assert not parent.poll()
    (runner,) = world.runners
    assert runner.closed and runner.backend == "egl-y" and runner.outdir == world.out
    assert os.environ["LP_NUM_THREADS"] == "4" and world.pending == []
    assert world.signal.handlers[threading.get_ident()] == {
        real_signal.SIGINT: real_signal.SIG_IGN,
        real_signal.SIGTERM: local._on_sigterm,
    }


def test_the_worker_ends_when_the_parent_is_gone(world):
    parent, child = Pipe()
    parent.close()  # before the worker could say it is ready
    local._worker_main(child, str(world.out), 1, None)
    (runner,) = world.runners
    assert runner.closed and world.pending == [1]
    parent, child = Pipe()
    world.runners.clear()
    # the parent gone while the worker waits for a job
    thread = threading.Thread(target=lambda: (parent.recv(), parent.close()))
    thread.start()
    local._worker_main(child, str(world.out), 1, None)
    thread.join()
    (runner,) = world.runners
    assert runner.closed and world.pending == [1]  # EOF: nothing left to clean


def test_the_worker_stops_cleanly_on_sigterm(world, monkeypatch):
    parent, child = Pipe()
    parent.send(world.jobs("ok-1")[0])

    class Interrupted(FakeRunner):
        def run(self, job):
            local._on_sigterm(real_signal.SIGTERM, None)

    monkeypatch.setattr(local, "JobRunner", lambda outdir, backend=None: Interrupted(
        world, outdir, backend))  # fmt: skip
    local._worker_main(child, str(world.out), 1, None)  # returns: no KeyboardInterrupt
    assert parent.recv()[0] == "ready" and not parent.poll()
    assert world.runners[0].closed and world.pending == [1]


def test_sigterm_is_a_keyboard_interrupt():
    with pytest.raises(KeyboardInterrupt):
        local._on_sigterm(real_signal.SIGTERM, None)


# --------------------------------------------------------------------------- Ray engine


class RayError(Exception):
    pass


class RayActorError(RayError):
    pass


class Ref:
    """An object ref: its task runs when it is waited for (or got)."""

    def __init__(self, ray, actor, method, args) -> None:
        self.ray, self.actor, self.method, self.args = ray, actor, method, args
        self.cancelled = False
        self.ran = False
        self.value = self.error = None
        self.job = args[0] if method == "run" else None
        ray.refs.append(self)
        self.temp = None
        if self.job is not None and self.kind in ("die", "stuck", "hold"):
            self.temp = ray.partial(self.job)  # the actor has started writing it

    @property
    def kind(self) -> str:
        return self.job.id.split("-")[0] if self.job is not None else "ping"

    def ready(self, stopping: bool) -> bool:
        """Whether the task can finish now; a stuck one never does."""
        return self.kind != "stuck" and (self.cancelled or self.kind != "hold")

    def run(self) -> None:
        if self.ran:
            return
        self.ran = True
        if self.actor.dead or self.kind == "die":
            self.actor.dead = True
            self.error = RayActorError(f"The actor {self.actor.number} died unexpectedly")
            return
        if self.kind == "lost":
            self.error = RayError("the object was lost")
            return
        self.ray.current = self
        try:
            self.value = getattr(self.actor.instance, self.method)(*self.args)
            if self.value is None and self.temp is not None:
                self.temp.unlink()  # stopped: the writer removes its temporary file
        finally:
            self.ray.current = None

    def result(self):
        self.run()
        if self.error is not None:
            raise self.error
        return self.value


class Method:
    def __init__(self, ray, actor, name) -> None:
        self.ray, self.actor, self.name = ray, actor, name

    def remote(self, *args):
        return Ref(self.ray, self.actor, self.name, args)


class Actor:
    def __init__(self, ray, cls, args) -> None:
        self.number = len(ray.actors)
        self.args = args
        self.instance = cls(*args)
        self.dead = False
        self.ping = Method(ray, self, "ping")
        self.run = Method(ray, self, "run")
        ray.actors.append(self)


class ActorClass:
    def __init__(self, ray, cls, options) -> None:
        self.ray, self.cls, self.options = ray, cls, options

    def remote(self, *args):
        return Actor(self.ray, self.cls, args)


class RuntimeContext:
    def __init__(self, ray) -> None:
        self.ray = ray

    def is_canceled(self) -> bool:
        return self.ray.current is not None and self.ray.current.cancelled


class FakeRay:
    """The part of Ray's API that run_ray uses, in this process.

    ``finish``: job ids in the order their tasks finish (others after them, in the
    order they were started). A ``hold-*`` task finishes only once it is cancelled
    (it stops), a ``stuck-*`` one never; ``die-*`` kills its actor, ``lost-*`` loses
    its result. ``interrupt_after``: Ctrl-C in the run's wait once that many
    results were reported.
    """

    def __init__(self, outdir: Path) -> None:
        self.outdir = outdir
        self.initialized = False
        self.inits: list[dict] = []
        self.shutdowns = 0
        self.actors: list[Actor] = []
        self.refs: list[Ref] = []
        self.remotes: list[dict] = []
        self.killed: list[Actor] = []
        self.cancelled: list[Ref] = []
        self.waits: list[dict] = []
        self.finish: list[str] = []
        self.cpus = 3.0
        self.contexts = 0
        self.current = None
        self.interrupt = None
        self.init_error = None
        self.uncancellable: set[str] = set()
        self.exceptions = types.SimpleNamespace(RayError=RayError, RayActorError=RayActorError)

    def partial(self, job) -> Path:
        out = self.outdir / job.output
        out.parent.mkdir(parents=True, exist_ok=True)
        temp = out.with_name(f".{out.name}.partial-89abcdef{out.suffix}")
        temp.write_bytes(b"half a video")
        return temp

    # -- the API
    def is_initialized(self) -> bool:
        return self.initialized

    def init(self, **kwargs) -> None:
        self.inits.append(kwargs)
        if self.init_error is not None:
            raise self.init_error
        self.initialized = True

    def shutdown(self) -> None:
        self.shutdowns += 1
        self.initialized = False

    def remote(self, **options):
        self.remotes.append(options)
        return lambda cls: ActorClass(self, cls, options)

    def cluster_resources(self) -> dict:
        if self.cpus is None:
            return {"memory": 1e9}  # a cluster that reports no CPU
        if isinstance(self.cpus, Exception):
            raise self.cpus
        return {"CPU": self.cpus, "memory": 1e9}

    def get_runtime_context(self) -> RuntimeContext:
        self.contexts += 1
        return RuntimeContext(self)

    def get(self, refs):
        if isinstance(refs, list):
            return [r.result() for r in refs]
        return refs.result()

    def wait(self, refs, num_returns=1, timeout=None):
        self.waits.append({"refs": len(refs), "num_returns": num_returns, "timeout": timeout})
        if not isinstance(num_returns, int) or not 1 <= num_returns <= len(refs):
            raise ValueError(f"num_returns={num_returns!r} for {len(refs)} objects")
        if self.interrupt is not None and timeout is None and self.interrupt():
            raise KeyboardInterrupt
        stopping = timeout is not None
        order = sorted(refs, key=self._rank)
        done = [r for r in order if r.ready(stopping)][:num_returns]
        if len(done) < num_returns and timeout is None:
            raise AssertionError("this wait would block for ever")
        for r in done:
            r.run()
        return done, [r for r in refs if r not in done]

    def _rank(self, ref) -> tuple:
        name = ref.job.id if ref.job is not None else ""
        if name in self.finish:
            return (0, self.finish.index(name))
        return (1, self.refs.index(ref))

    def cancel(self, ref) -> None:
        self.cancelled.append(ref)
        if ref.job is not None and ref.job.id in self.uncancellable:
            raise ValueError("cannot cancel it")
        ref.cancelled = True

    def kill(self, actor) -> None:
        self.killed.append(actor)


class RayRunner:
    """The actors' JobRunner: asks ``stop`` before each of its two frames."""

    made: list = []

    def __init__(self, outdir, backend=None, stop=None) -> None:
        self.outdir, self.backend, self.stop = Path(outdir), backend, stop
        self.ran: list[str] = []
        self.jobs: list[Job] = []
        RayRunner.made.append(self)

    def run(self, job) -> JobResult:
        self.ran.append(job.id)
        self.jobs.append(job)
        if not job.id.startswith("finish"):  # finish: done before the cancel came
            for _ in range(2):
                if self.stop():
                    raise JobStopped
        return JobResult(job.id, job.line, "done", job.output, frames=2, seconds=0.25)


@pytest.fixture
def ray(monkeypatch, tmp_path):
    fake = FakeRay(tmp_path / "out")
    monkeypatch.setitem(sys.modules, "ray", fake)
    RayRunner.made = []
    monkeypatch.setattr(ray_engine, "JobRunner", RayRunner)
    monkeypatch.setattr(ray_engine, "_cores", lambda: 4)
    monkeypatch.setenv("LP_NUM_THREADS", "unset")
    monkeypatch.delenv("RAY_USAGE_STATS_ENABLED", raising=False)
    return fake


def ray_jobs(tmp_path, *ids, groups=""):
    groups = groups or "a" * len(ids)
    return [
        Job(i, n, tmp_path / f"faces-{g}", tmp_path / "t.json", f"{g}/{i}.mp4")
        for n, (i, g) in enumerate(zip(ids, groups, strict=True), start=1)
    ]


def run_ray(ray, jobs, workers=2, threads=None, **kwargs) -> list[JobResult]:
    results = []
    ray_engine.run_ray(jobs, ray.outdir, workers, threads, results.append, **kwargs)
    return results


def test_ray_runs_every_job_on_actors_that_keep_their_base_set(ray, tmp_path):
    jobs = ray_jobs(tmp_path, "ok-1", "ok-2", "ok-3", "ok-4", "ok-5", groups="ababa")
    ray.finish = ["ok-2", "ok-4", "ok-1"]
    ready = []
    results = run_ray(ray, jobs, workers=2, threads=5, backend="egl-r",
                      on_ready=lambda *a: ready.append(a))  # fmt: skip
    assert [r.id for r in results] == ["ok-2", "ok-4", "ok-1", "ok-3", "ok-5"]
    assert all(r.status == "done" and r.frames == 2 for r in results)
    assert ready == [(2, 5)]
    # the second actor stays on b, then helps with a (the first is busy on a)
    assert [runner.ran for runner in RayRunner.made] == [["ok-1", "ok-5"], ["ok-2", "ok-4", "ok-3"]]
    for runner in RayRunner.made:
        assert runner.outdir == ray.outdir and runner.backend == "egl-r"
    assert [a.args for a in ray.actors] == [(str(ray.outdir), 5, "egl-r")] * 2
    assert ray.remotes == [{"num_cpus": 1}]
    assert os.environ["LP_NUM_THREADS"] == "5"
    # every wait was for one result, every actor pinged before the first job
    assert all(w["num_returns"] == 1 and w["timeout"] is None for w in ray.waits)
    assert [r.method for r in ray.refs[:2]] == ["ping", "ping"] and all(r.ran for r in ray.refs)
    # a local Ray, started for the run, stopped after it; the actors killed
    (init,) = ray.inits
    assert init == {
        "num_cpus": 2,
        "include_dashboard": False,
        "_node_ip_address": "127.0.0.1",
        "log_to_driver": False,
        "configure_logging": True,
        "logging_level": logging.ERROR,
    }
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0"
    assert ray.shutdowns == 1 and ray.killed == ray.actors
    assert ray.cancelled == []


def test_ray_usage_statistics_stay_as_the_user_set_them(ray, tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "1")
    run_ray(ray, ray_jobs(tmp_path, "ok-1"))
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "1"


def test_ray_workers_and_threads_default_to_the_cores(ray, tmp_path):
    ready = []
    jobs = ray_jobs(tmp_path, *(f"ok-{i}" for i in range(6)))
    results = run_ray(ray, jobs, workers=None, on_ready=lambda *a: ready.append(a))
    assert ready == [(4, 1)] and ray.inits[0]["num_cpus"] == 4  # 4 cores: 4 actors
    assert len(results) == 6 and len(ray.actors) == 4
    ray2 = FakeRay(ray.outdir)
    sys.modules["ray"] = ray2
    run_ray(ray2, jobs[:1], workers=None, threads=None, on_ready=lambda *a: ready.append(a))
    assert ready[-1] == (1, 4) and ray2.inits[0]["num_cpus"] == 1  # one job: one actor
    ray3 = FakeRay(ray.outdir)
    sys.modules["ray"] = ray3
    run_ray(ray3, jobs[:3], workers=2, threads=None, on_ready=lambda *a: ready.append(a))
    assert ready[-1] == (2, 2)
    ray4 = FakeRay(ray.outdir)
    sys.modules["ray"] = ray4
    run_ray(ray4, jobs[:3], workers=3, threads=None, on_ready=lambda *a: ready.append(a))
    assert ready[-1] == (3, 1) and type(ready[-1][1]) is int  # 4 cores // 3 actors
    ray5 = FakeRay(ray.outdir)
    sys.modules["ray"] = ray5
    run_ray(ray5, jobs[:3], workers=0, on_ready=lambda *a: ready.append(a))
    assert ready[-1] == (1, 4) and ray5.inits[0]["num_cpus"] == 1  # none asked: one


def test_ray_on_a_cluster_uses_its_cpus_and_leaves_it_running(ray, tmp_path):
    ray.cpus = 2.0
    ready = []
    jobs = ray_jobs(tmp_path, *(f"ok-{i}" for i in range(5)))
    results = run_ray(ray, jobs, workers=None, address="ray://head:10001",
                      on_ready=lambda *a: ready.append(a))  # fmt: skip
    assert len(results) == 5 and ready == [(2, 1)]  # one thread per actor, not 4 cores // 2
    assert ray.inits == [
        {
            "address": "ray://head:10001",
            "log_to_driver": False,
            "configure_logging": True,
            "logging_level": logging.ERROR,
        }
    ]
    assert ray.shutdowns == 1  # it connected, so it disconnects
    assert "RAY_USAGE_STATS_ENABLED" not in os.environ


def test_a_ray_already_started_is_used_and_left_alone(ray, tmp_path):
    ray.initialized = True
    results = run_ray(ray, ray_jobs(tmp_path, "ok-1", "ok-2"), workers=2)
    assert len(results) == 2 and ray.inits == [] and ray.shutdowns == 0
    assert ray.killed == ray.actors and len(ray.actors) == 2


@pytest.mark.parametrize("error", [ConnectionError("refused"), RuntimeError("no"), ValueError("x")])
def test_a_cluster_that_cannot_be_reached_is_an_input_error(ray, tmp_path, error):
    ray.init_error = error
    with pytest.raises(InputError) as info:
        run_ray(ray, ray_jobs(tmp_path, "ok-1"), address="head:6379")
    assert str(info.value) == f"cannot connect to the Ray cluster at address='head:6379': {error}"
    assert info.value.__cause__ is error and ray.actors == []


def test_without_ray_the_engine_says_how_to_install_it(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray: ImportError
    with pytest.raises(InputError) as info:
        ray_engine.run_ray(ray_jobs(tmp_path, "ok-1"), tmp_path, 1, 1, print)
    assert str(info.value) == (
        "engine='ray' needs Ray, which is not installed: pip install 'lipgl[ray]'"
    )
    assert isinstance(info.value.__cause__, ImportError)


def test_a_dead_actor_fails_its_job_and_is_replaced(ray, tmp_path):
    jobs = ray_jobs(tmp_path, "ok-1", "die-2", "ok-3", "ok-4", "lost-5", groups="abbab")
    ray.finish = ["die-2"]
    before = time.monotonic()
    results = run_ray(ray, jobs, workers=2, threads=3, backend="egl-d")
    took = time.monotonic() - before
    got = {r.id: r for r in results}
    assert [r.id for r in results][0] == "die-2" and len(results) == 5
    dead = got["die-2"]
    assert (dead.status, dead.line, dead.output) == ("failed", 2, "b/die-2.mp4")
    assert dead.error == (
        "the Ray actor died while rendering: RayActorError: The actor 1 died unexpectedly "
        "(an internal error)"
    )
    assert 0 < dead.seconds <= took
    lost = got["lost-5"]
    assert lost.status == "failed" and lost.error == describe_error(RayError("the object was lost"))
    assert 0 < lost.seconds <= took
    assert all(got[i].status == "done" for i in ("ok-1", "ok-3", "ok-4"))
    assert not partials(ray.outdir)
    assert len(ray.actors) == 3 and ray.actors[1].dead
    assert ray.killed == [ray.actors[0], ray.actors[2]]  # the living ones
    assert RayRunner.made[2].ran  # the replacement took jobs
    assert [a.args for a in ray.actors] == [(str(ray.outdir), 3, "egl-d")] * 3


@pytest.mark.parametrize(("workers", "count"), [(1, 6), (2, 10)])
def test_actors_that_keep_dying_are_replaced_three_times_each(ray, tmp_path, workers, count):
    ids = [f"die-{i}" for i in range(count)]
    results = run_ray(ray, ray_jobs(tmp_path, *ids), workers=workers)
    made = 4 * workers
    assert len(ray.actors) == made
    died = [r for r in results if r.error.startswith("the Ray actor died while rendering")]
    kept = [r for r in results if r.error == "the Ray actors kept dying; not run"]
    assert len(died) == made and [r.id for r in kept] == ids[made:]
    assert sorted(r.id for r in results) == sorted(ids)
    assert ray.killed == [] and not partials(ray.outdir)


def test_the_last_actors_death_with_no_jobs_left_ends_the_run(ray, tmp_path):
    results = run_ray(ray, ray_jobs(tmp_path, "ok-1", "die-2"), workers=1)
    assert [r.status for r in results] == ["done", "failed"] and len(ray.actors) == 1


def test_ctrl_c_cancels_the_running_jobs_and_keeps_what_finished(ray, tmp_path):
    jobs = ray_jobs(tmp_path, "ok-1", "hold-2", "finish-3", "stuck-4", "hold-5", "ok-6",
                    groups="abcdea")  # fmt: skip
    ray.finish = ["ok-1"]
    reported = []
    ray.interrupt = lambda: len(reported) == 1  # Ctrl-C after the first result
    ray.uncancellable = {"hold-5"}  # its cancel fails: it is still waited for
    with pytest.raises(KeyboardInterrupt):
        ray_engine.run_ray(jobs, ray.outdir, 5, 1, reported.append)
    assert [r.id for r in reported] == ["ok-1", "finish-3"]
    cancelled = sorted(r.job.id for r in ray.cancelled)
    assert cancelled == ["finish-3", "hold-2", "hold-5", "ok-6", "stuck-4"]
    (stop,) = [w for w in ray.waits if w["timeout"] is not None]
    assert stop == {"refs": 5, "num_returns": 5, "timeout": ray_engine._STOP_GRACE}
    (held,) = [r for r in ray.refs if r.job is not None and r.job.id == "hold-2"]
    assert held.ran and held.value is None  # cancelled: it stopped
    assert not partials(ray.outdir)  # the stuck job's file removed
    assert ray.killed == ray.actors and ray.shutdowns == 1
    # each actor asked Ray for its runtime context once, however often it checked
    assert ray.contexts == 2


def test_ctrl_c_with_nothing_running(ray, tmp_path, monkeypatch):
    jobs = ray_jobs(tmp_path, "ok-1")
    calls = []
    monkeypatch.setattr(ray, "wait", lambda *a, **k: calls.append(k) or ([], []))

    def interrupted(result):
        raise KeyboardInterrupt

    ray.finish = []
    real_get = ray.get

    def get(refs):
        out = real_get(refs)
        if isinstance(refs, list):
            raise KeyboardInterrupt  # while the actors start
        return out

    monkeypatch.setattr(ray, "get", get)
    with pytest.raises(KeyboardInterrupt):
        ray_engine.run_ray(jobs, ray.outdir, 1, 1, interrupted)
    assert calls == [] and ray.killed == ray.actors and ray.shutdowns == 1


def test_the_ray_worker_sets_the_threads_and_runs_jobs(files, tmp_path, monkeypatch, ray):
    monkeypatch.setattr(ray_engine, "JobRunner", JobRunner)  # the real one here
    worker = ray_engine.RayWorker(str(tmp_path / "out"), 2, None)
    assert os.environ["LP_NUM_THREADS"] == "2" and worker.ping() == os.getpid()
    j = job(files["face_a"], files["short"], **FAST)
    try:
        result = worker.run(j)
        assert result.status == "done" and result.frames == 4
        # cancelled: the job stops at its next frame, and leaves nothing
        ray.current = types.SimpleNamespace(cancelled=True)
        assert worker.run(job(files["face_a"], files["short"], "x.mp4", **FAST)) is None
        assert ray.contexts == 1
    finally:
        worker._runner.close()
    assert not (tmp_path / "out" / "x.mp4").exists() and not partials(tmp_path)


def test_cores_are_this_processes_cpus(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {1, 5}, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    assert ray_engine._cores() == 2
    monkeypatch.delattr(os, "sched_getaffinity")
    assert ray_engine._cores() == 8
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert ray_engine._cores() == 1


# --------------------------------------------------------------------------- lipgl.batch.run


def manifest_of(folder: Path, files, *ids: str, **extra) -> Path:
    lines = [
        json.dumps(
            {
                "id": i,
                "bases": str(files["face_a"]),
                "track": str(files["short"]),
                "output": f"{i}.mp4",
                **extra,
            }
        )  # fmt: skip
        for i in ids
    ]
    path = folder / "m.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("engine", ["local", "ray"])
def test_lipgl_batch_run_on_the_stand_in_engines(world, ray, files, tmp_path, engine):
    manifest = manifest_of(tmp_path, files, "ok-café", "ok-2")
    out = tmp_path / "new" / "deeper"  # made, parents and all
    seen = []
    old = os.umask(0o022)
    try:
        summary = lipgl_batch.run(
            manifest, out, engine=engine, jobs=2, threads=1,
            options={"preset": "veryslow"}, on_result=seen.append,
        )  # fmt: skip
    finally:
        os.umask(old)
    assert (summary.done, summary.failed, summary.skipped) == (2, 0, 0)
    assert sorted(r.id for r in seen) == ["ok-2", "ok-café"]
    ran = world.seen if engine == "local" else [j for r in RayRunner.made for j in r.jobs]
    assert sorted(j.id for j in ran) == ["ok-2", "ok-café"]
    assert {j.options.preset for j in ran} == {"veryslow"}  # the run's options reach the jobs
    results = out / "results.jsonl"
    text = results.read_bytes().decode("utf-8")
    assert '"id": "ok-café"' in text  # as written, not \\u00e9
    assert [json.loads(t)["status"] for t in text.splitlines()] == ["done", "done"]
    assert results.stat().st_mode & 0o777 == 0o644  # a log, not a program
    if engine == "ray":
        assert [a.args[0] for a in ray.actors] == [str(out)] * 2


# --------------------------------------------------------------------------- manifest


def test_twenty_one_problems_show_twenty_and_count_one(tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text("[1]\n" * 21)
    with pytest.raises(ManifestError) as info:
        load_manifest(path)
    text = str(info.value)
    assert "line 20" in text and "line 21" not in text and "... and 1 more" in text


def test_a_bad_driver_and_a_missing_output_are_both_told(files, tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text(json.dumps({"bases": str(files["face_a"]), "text": " "}) + "\n")
    with pytest.raises(ManifestError) as info:
        load_manifest(path)
    assert {p.field for p in info.value.problems} == {"text", "output"}


def test_a_missing_base_set_and_a_bad_output_are_both_told(files, tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text(json.dumps({"track": str(files["short"]), "output": "x.avi"}) + "\n")
    with pytest.raises(ManifestError) as info:
        load_manifest(path)
    assert [p.field for p in info.value.problems] == ["bases", "output"]


def test_outputs_equal_only_by_upper_case_are_two_outputs(files, tmp_path):
    # "ß".upper() is "SS": a case-insensitive file system still holds both names
    path = manifest_of(tmp_path, files, "x")
    lines = [
        json.dumps({"bases": str(files["face_a"]), "track": str(files["short"]), "output": o})
        for o in ("straße.mp4", "strasse.mp4")
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert [j.output for j in load_manifest(path)] == ["straße.mp4", "strasse.mp4"]


def test_a_cluster_that_reports_no_cpus_gets_one_actor(ray, tmp_path):
    ray.cpus = None
    ready = []
    results = run_ray(ray, ray_jobs(tmp_path, "ok-1", "ok-2"), workers=None, address="auto",
                      on_ready=lambda *a: ready.append(a))  # fmt: skip
    assert ready == [(1, 1)] and len(results) == 2 and len(ray.actors) == 1


def test_a_failure_before_any_actor_leaves_ray_as_it_was(ray, tmp_path):
    ray.cpus = RuntimeError("the cluster went away")
    with pytest.raises(RuntimeError, match="the cluster went away"):
        run_ray(ray, ray_jobs(tmp_path, "ok-1"), workers=None, address="auto")
    assert ray.actors == [] and ray.killed == [] and ray.shutdowns == 1


def test_a_free_base_set_does_not_pull_an_actor_off_its_own(ray, tmp_path):
    # a's actors die until no replacement is left: a is free again, with a job left,
    # and the actor on b still keeps to b before it helps with a
    ids = [f"die-{i}" for i in range(7)] + ["ok-a", "ok-b1", "ok-b2", "ok-b3"]
    jobs = ray_jobs(tmp_path, *ids, groups="a" * 8 + "bbb")
    ray.finish = [f"die-{i}" for i in range(7)]
    results = run_ray(ray, jobs, workers=2)
    assert len(ray.actors) == 8 and sum(r.status == "failed" for r in results) == 7
    (survivor,) = [r for r in RayRunner.made if "ok-b1" in r.ran]
    assert survivor.ran == ["ok-b1", "ok-b2", "ok-b3", "ok-a"]


def test_local_a_free_base_set_does_not_pull_a_worker_off_its_own(world):
    # b's workers die until no restart is left: b is free again, with a job left; the
    # worker on a keeps to a, then runs b's job (the run goes on: a worker is left)
    ids = [f"die-{i}" for i in range(7)] + ["ok-b", "wait-a1", "ok-a2"]
    world.gates["wait-a1"] = threading.Event()

    def on_result(result):
        world.results.append(result)
        if sum(r.status == "failed" for r in world.results) == 7:
            world.gates["wait-a1"].set()

    jobs = world.jobs(*ids, groups="b" * 8 + "aa")
    local.run_local(jobs, world.out, 2, 1, on_result)
    assert len(world.ctx.processes) == 8
    assert sorted(world.ids()) == sorted(ids)
    (survivor,) = [r for r in world.runners if "wait-a1" in r.ran]
    assert survivor.ran == ["wait-a1", "ok-a2", "ok-b"]
    assert all(r.status == "done" for r in world.results if r.id.startswith(("ok", "wait")))


def test_a_worker_whose_pipe_outlives_it_is_seen_dead(world):
    # its pipe end held open elsewhere (a child that inherited it): only the sentinel
    # tells the parent that the worker is gone
    try:
        world.run(world.jobs("orphan-1", "ok-2"), workers=1)
    finally:
        for fd in world.leaked:
            os.close(fd)
    dead = world.by_id()["orphan-1"]
    assert dead.status == "failed"
    assert dead.error == "the worker process died (exit code -11) while rendering"
    assert world.by_id()["ok-2"].status == "done" and len(world.ctx.processes) == 2


def test_a_worker_that_cannot_be_made_stops_the_run_with_its_error(world, monkeypatch):
    def no_process(*args, **kwargs):
        raise OSError("no more processes")

    monkeypatch.setattr(world.ctx, "Process", no_process)
    with pytest.raises(OSError, match="no more processes"):
        world.run(world.jobs("ok-1"), workers=1)
    assert world.results == []


@pytest.mark.parametrize("transfer", ["match", "labels"])
def test_a_transfer_by_label_without_its_source_is_refused(files, runner, transfer):
    # as lipgl render refuses it: the track's own base set is needed
    result = runner.run(job(files["face_b"], files["short"], transfer=transfer, **FAST))
    assert result.status == "failed"
    assert result.error == (
        f"InputError: transfer={transfer!r} carries the coefficients from the base set the "
        "track was made on: give it with transfer_from="
    )
    assert not (runner.outdir / "clip.mp4").exists()


def test_the_ray_watcher_notes_the_children_of_what_it_noted():
    """An agent whose mark is gone from its environment is still found by its parent."""
    import os
    import subprocess
    import sys

    me = {os.getpid(): ray_engine._started(os.getpid())}
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        found = ray_engine._children(me)
        assert found.get(child.pid) == ray_engine._started(child.pid)
        assert os.getpid() not in found
    finally:
        child.kill()
        child.wait()
    assert child.pid not in ray_engine._children(me)  # ended: not a live child
