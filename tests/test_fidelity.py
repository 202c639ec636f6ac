"""Issue #11 in the library: base frames left out, another face flagged, transfer modes."""

import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from lipgl.drive.choose import (
    check_track,
    default_transfer,
    face_difference,
    match_labels,
    transfer_driver,
)
from lipgl.drive.mouth import RETARGET_BLEND, MouthDriver
from lipgl.errors import InputError, LipglWarning, TrackError
from lipgl.eval.run import base_frames_of, evaluate
from lipgl.model.baseset import BaseSet
from lipgl.model.blend import blend_weights
from lipgl.model.fit import smooth_frames
from lipgl.model.provenance import Clip, FrameSource, Scheme
from lipgl.model.scheme import align_to_stable
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.realface import landmarks as lm
from lipgl.settings import Settings
from lipgl.video import write_video

UNALIGNED = Settings(align=False)  # the clip as it is, in the bases' frame

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA", REPO.parent / "shared" / "data"))


def _bases(sources=None, labels=("B0", "B1", "B2")) -> BaseSet:
    """Three 64x48 bases with the scheme's 48 points (mouth opening grows with j)."""
    rng = np.random.default_rng(7)
    mean = np.column_stack([rng.uniform(8, 56, lm.SCHEME.n), rng.uniform(8, 40, lm.SCHEME.n)])
    points = np.stack([mean + rng.normal(0, 1.0, mean.shape) for _ in range(3)])
    images = np.stack([np.full((48, 64, 3), 60 * (j + 1), np.uint8) for j in range(3)])
    return BaseSet(images, points, labels, scheme=lm.SCHEME_ID, sources=sources)


def _clip(tmp_path: Path, bases: BaseSet, name: str = "clip.mp4") -> Path:
    frames = [bases.images[j % 3].copy() for j in range(6)]
    return write_video(tmp_path / name, frames, fps=25)


def _fake_tracker(monkeypatch, points):
    monkeypatch.setattr(lm, "_face_mesh", lambda: None)
    monkeypatch.setattr(lm, "detect_landmarks", lambda image: points.copy())


def test_evaluate_leaves_out_the_base_frames_of_its_own_clip(tmp_path, monkeypatch):
    clip = _clip(tmp_path, _bases())
    bases = _bases(sources=[FrameSource(Clip.of(clip), f, f / 25) for f in (1, 3, 4)])
    _fake_tracker(monkeypatch, bases.points.mean(axis=0))
    assert base_frames_of(bases, clip) == (1, 3, 4)
    result = evaluate(bases, clip, settings=UNALIGNED)
    assert result.frames == (0, 2, 5)
    assert result.skipped["base_frames"] == (1, 3, 4)
    # the same file elsewhere (same name and size) is the same clip
    (tmp_path / "copy").mkdir()
    moved = Path(shutil.copy(clip, tmp_path / "copy" / clip.name))
    assert evaluate(bases, moved, settings=UNALIGNED).frames == (0, 2, 5)
    # another clip: nothing is left out
    other = _clip(tmp_path, _bases(), "other.mp4")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipglWarning)
        assert evaluate(bases, other, settings=UNALIGNED).frames == tuple(range(6))
    assert base_frames_of(_bases(), clip) == ()  # no provenance, nothing known


def _textured(bases: BaseSet, seed: int) -> BaseSet:
    """The bases with one face texture (random 8 px blocks of the seed: coarse enough for
    H.264 to keep) on every image."""
    blocks = np.random.default_rng(seed).integers(0, 255, (6, 8, 3), dtype=np.uint8)
    pattern = np.kron(blocks, np.ones((8, 8, 1), dtype=np.uint8))
    images = np.stack([pattern for _ in range(bases.m)])
    return BaseSet(images, bases.points, bases.labels, scheme=lm.SCHEME_ID)


def test_evaluate_refuses_another_face_unless_forced(tmp_path, monkeypatch):
    """A clip whose face looks unlike the bases' is another person: experiment A is the
    same person's re-synthesis (lipgl.drive.likeness); force=True scores it anyway."""
    bases = _textured(_bases(), seed=1)
    _fake_tracker(monkeypatch, bases.points.mean(axis=0))
    stranger = _clip(tmp_path, _textured(_bases(), seed=2), "stranger.mp4")
    with pytest.raises(InputError, match=r"stranger\.mp4 shows another person than the bases"):
        evaluate(bases, stranger, settings=UNALIGNED)
    assert evaluate(bases, stranger, settings=UNALIGNED, force=True).frames == tuple(range(6))
    own = _clip(tmp_path, bases, "own.mp4")
    with warnings.catch_warnings():
        warnings.simplefilter("error", LipglWarning)
        evaluate(bases, own, settings=UNALIGNED)  # the bases' own look: no error, no warning


def _track_of(points: np.ndarray, clip=None, size=(64, 48)) -> Track:
    return Track(points, np.arange(lm.SCHEME.n), 25.0, size, scheme=lm.SCHEME_ID, clip=clip)


def test_check_track_names_align_for_a_track_off_the_bases():
    bases = _bases()
    moved = bases.points + np.array([30.0, 0.0])  # the face 30 px to the right
    with pytest.warns(LipglWarning, match="align=True"):
        check_track(_track_of(moved, size=(128, 96)), bases, align=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LipglWarning)
        check_track(_track_of(moved, size=(128, 96)), bases, align=True)  # aligned: fine
        check_track(_track_of(bases.points), bases, align=False)  # sits on the bases: fine


def test_check_track_is_silent_for_the_bases_own_clip(tmp_path):
    bases = _bases(sources=[FrameSource(Clip("s.mpg", None, 10), f, f / 25) for f in range(3)])
    far = bases.points + np.array([30.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", LipglWarning)
        check_track(_track_of(far, clip=Clip("s.mpg", "/x/s.mpg", 10)), bases, align=False)


def test_scheme_mismatch_is_refused_before_any_fit():
    bases = _bases()
    track = Track(bases.points, np.arange(lm.SCHEME.n), 25.0, (64, 48), Scheme("dlib-68"))
    with pytest.raises(TrackError, match="landmark scheme dlib-68 v1"):
        track.check_baseset(bases)


def test_default_transfer_and_its_refusals():
    auto, named = _bases(), _bases(labels=("A", "I", "N"))
    assert default_transfer(auto) == "retarget"
    assert default_transfer(auto, _bases()) == "retarget"
    assert default_transfer(named, _bases(labels=("A", "I", "N"))) == "labels"
    track = _track_of(auto.points)
    with pytest.raises(InputError, match="transfer='match'.*transfer_from="):
        transfer_driver("match", track, auto)
    with pytest.raises(InputError, match="chosen automatically"):
        transfer_driver("labels", track, auto, _bases())
    with pytest.raises(InputError, match="retargeting needs all 48 points"):
        MouthDriver(Track(auto.points[:, :5], range(5), 25.0), retarget=True).motion(auto)


def test_match_labels_pairs_bases_by_lip_shape():
    source = _bases()
    # the target holds the source's lip shapes in another order (and is another face)
    order = [2, 0, 1]
    target = BaseSet(source.images[order], source.points[order] * 0.9 + 2.0, ("B0", "B1", "B2"))
    matched = match_labels(source, target)
    assert matched.labels == tuple(source.labels[j] for j in order)
    np.testing.assert_array_equal(matched.points, target.points)


def test_retarget_driver_moves_the_lips_like_the_driver():
    bases = _bases()
    driver = np.repeat(bases.points.mean(axis=0)[None], 4, axis=0) * 1.5 + 7.0  # bigger, moved
    mouth = list(lm.MOUTH)
    driver[2, mouth, 1] += 3.0 * 1.5  # one frame moves its lips down (the face is 1.5x)
    lips = MouthDriver(_track_of(driver, size=(200, 200)), retarget=True).lip_points(bases)
    # the most closed base's lips, aligned on the stable points onto the mean face
    closed = bases.points[[int(np.argmin(lm.mouth_opening(bases.points)))]]
    neutral = align_to_stable(closed, reference=bases.points.mean(axis=0))[0][mouth]
    assert np.abs(neutral - closed[0][mouth]).max() > 0.1  # the alignment moves them here
    np.testing.assert_allclose(lips[0], neutral, atol=1e-9)  # the still frames: closed mouth
    np.testing.assert_allclose(lips[2] - neutral, np.tile([0.0, 3.0], (len(mouth), 1)), atol=1e-9)


def test_retargeted_motion_draws_the_retargeted_lips():
    bases = _bases()
    rng = np.random.default_rng(4)
    driver = np.repeat(bases.points.mean(axis=0)[None], 6, axis=0) * 1.5 + 7.0
    mouth = list(lm.MOUTH)
    driver[:, mouth] += rng.normal(0, 1.5, (6, len(mouth), 2))  # lips the bases cannot hold
    track = _track_of(driver, size=(200, 200))
    for smooth in (0.0, 0.5):
        drive = MouthDriver(track, smooth=smooth, retarget=True)
        motion = drive.motion(bases)
        assert motion.head == "mean" and motion.blend is RETARGET_BLEND
        lips = drive.lip_points(bases)
        np.testing.assert_allclose(motion.points[:, mouth], smooth_frames(lips, smooth))
        fitted = motion.model.reconstruct(motion.coeffs)
        rest = [i for i in range(lm.SCHEME.n) if i not in set(mouth) | set(lm.BROWS)]
        np.testing.assert_array_equal(motion.points[:, rest], fitted[:, rest])
        assert np.abs(fitted[:, mouth] - motion.points[:, mouth]).max() > 0.5  # not the fit's
    # the same person's lips stay the fit's (experiment A, the dub)
    same = MouthDriver(track).motion(bases)
    np.testing.assert_array_equal(
        same.points[:, mouth], same.model.reconstruct(same.coeffs)[:, mouth]
    )
    assert same.blend is None


def _brow_track(bases, lift: float):
    """A bigger, moved copy of the bases' mean face whose brows rise by ``lift`` in frame 2."""
    driver = np.repeat(bases.points.mean(axis=0)[None], 5, axis=0) * 1.5 + 7.0
    driver[2, list(lm.BROWS), 1] -= lift * 1.5  # up on the image (the face is 1.5x)
    return _track_of(driver, size=(200, 200))


def test_mouth_driver_draws_the_tracked_brows():
    bases = _bases()
    brows, mouth = list(lm.BROWS), list(lm.MOUTH)
    mean = bases.points.mean(axis=0)
    for retarget in (False, True):
        track = _brow_track(bases, lift=4.0)
        motion = MouthDriver(track, smooth=0.0, retarget=retarget).motion(bases)
        # aligned on the stable points onto the mean face: the brows as tracked, un-scaled
        lifted = mean[brows] - [0.0, 4.0]
        np.testing.assert_allclose(motion.points[2, brows], lifted, atol=1e-9)
        np.testing.assert_allclose(motion.points[0, brows], mean[brows], atol=1e-9)
        fitted = motion.model.reconstruct(motion.coeffs)
        assert np.abs(fitted[2, brows] - lifted).max() > 1.0  # the fit would not lift them
        others = [i for i in range(lm.SCHEME.n) if i not in set(brows) | set(mouth)]
        np.testing.assert_array_equal(motion.points[:, others], fitted[:, others])
    # brows=False: the paper's lip-only fit, nothing drawn of its own
    assert MouthDriver(_brow_track(bases, 4.0), brows=False).motion(bases).points is None


def test_retargeted_brows_carry_the_displacement_not_the_shape():
    bases = _bases()
    brows = list(lm.BROWS)
    driver = np.repeat(bases.points.mean(axis=0)[None], 5, axis=0) * 1.5 + 7.0
    driver[:, brows, 1] -= 6.0  # another person's brows sit higher all along ...
    driver[2, brows, 1] -= 3.0  # ... and rise once
    drive = MouthDriver(_track_of(driver, size=(200, 200)), smooth=0.0, retarget=True)
    drawn = drive.motion(bases).points[:, brows]
    mean = bases.points.mean(axis=0)[brows]
    np.testing.assert_allclose(drawn[0], mean, atol=1e-9)  # at rest: the target's own brows
    np.testing.assert_allclose(drawn[2] - mean, np.tile([0.0, -2.0], (len(brows), 1)), atol=1e-9)


def test_retargeted_mouth_takes_the_cavity_of_the_bases_open_as_far():
    bases = _bases()
    model = ShapeModel.from_baseset(bases, method="joint")
    shape = bases.points[0].copy()
    for a, b in RETARGET_BLEND.mouth_gaps:  # base 1's inner-lip gaps, base 0's lips otherwise
        shape[b] = shape[a] + (bases.points[1][b] - bases.points[1][a])
    _, mouth = blend_weights(RETARGET_BLEND, model, model.base_coeffs[0], 3.0, shape=shape)
    np.testing.assert_allclose(mouth, [0.0, 1.0, 0.0], atol=1e-12)
    assert RETARGET_BLEND.mouth == tuple(lm.INNER_LIP)


@pytest.mark.realdata
def test_face_difference_tells_the_clear_cases_apart():
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    paths = [DATA / "grid" / n for n in ("id2_vcd_swwp2s.mpg", "pwij3p.mpg", "bbaf2n.mpg")]
    if not all(p.is_file() for p in paths):
        pytest.skip(f"shared clips not found at {DATA} (set LIPGL_DATA)")
    s2, s2_other, stranger = (lm.track_video(p, step=3).points for p in paths)
    bases = BaseSet(np.zeros((6, 288, 360, 3), np.uint8), s2[::4][:6], [f"B{j}" for j in range(6)])
    same, other = face_difference(s2_other, bases), face_difference(stranger, bases)
    assert same < 0.05 < other


def test_render_draws_still_brows_with_region_auto(tmp_path, monkeypatch):
    """--region auto keeps the first frame outside the face region, whose top edge is
    the brows: render's MouthDriver draws them as tracked only for whole frames."""
    from lipgl.cli import render as render_cli
    from lipgl.cli.main import main

    bases = _bases()
    bases.save(tmp_path / "bases")
    track = _track_of(np.repeat(bases.points.mean(axis=0)[None], 4, axis=0))  # their face
    track.save(tmp_path / "t.track.json")
    chosen = []

    def spy(*args, **kwargs):  # what render's one decision gave
        chosen.append(render_cli_track_driver(*args, **kwargs))
        return chosen[-1]

    render_cli_track_driver = render_cli.track_driver
    monkeypatch.setattr(render_cli, "track_driver", spy)
    for n, (region, transfer) in enumerate(
        [(None, None), ("auto", None), (None, "retarget"), ("auto", "retarget")]
    ):
        argv = ["render", str(tmp_path / "bases"), str(tmp_path / "t.track.json"), "-q"]
        argv += ["-o", str(tmp_path / f"{n}.mp4"), "--preset", "ultrafast"]
        argv += ["--region", region] if region else []
        argv += ["--transfer", transfer] if transfer else []
        assert main(argv) == 0
        target, drive, _ = chosen[-1]
        assert isinstance(drive, MouthDriver) and target.labels == bases.labels
        assert drive.brows is (region is None) and drive.retarget is (transfer == "retarget")
