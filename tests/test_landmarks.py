"""Automatic landmarks: the scheme, detection on a real photo, the missing-face policy."""

import sys

import numpy as np
import pytest

pytest.importorskip(
    "mediapipe", reason="the tracking extra is not installed: pip install 'lipgl[track]'"
)

from lipgl.errors import LandmarkError, VideoError  # noqa: E402
from lipgl.realface import landmarks  # noqa: E402
from lipgl.realface.landmarks import (  # noqa: E402
    MOUTH,
    SCHEME,
    STABLE,
    detect_landmarks,
    fill_gaps,
    inter_ocular,
    mouth_opening,
    track_video,
)


def test_scheme_is_consistent():
    assert 40 <= SCHEME.n <= 60
    assert len(set(SCHEME.mesh_indices.tolist())) == SCHEME.n  # no FaceMesh point twice
    assert SCHEME.mesh_indices.min() >= 0 and SCHEME.mesh_indices.max() < 478
    assert len(set(SCHEME.names)) == SCHEME.n
    for name, group in SCHEME.groups.items():
        assert group, name
        assert all(0 <= i < SCHEME.n for i in group), name
    assert MOUTH == SCHEME.groups["OUTER_LIP"] + SCHEME.groups["INNER_LIP"]
    assert not set(MOUTH) & set(STABLE)
    assert SCHEME.mesh_indices[SCHEME.index("mouth_corner_right")] == 61
    with pytest.raises(LandmarkError, match="unknown landmark"):
        SCHEME.index("third_eye")


def test_finds_the_lips_on_a_real_photo():
    skdata = pytest.importorskip("skimage.data")
    image = skdata.astronaut()  # public domain, 512x512, frontal face
    pts = detect_landmarks(image)
    assert pts is not None and pts.shape == (SCHEME.n, 2) and pts.dtype == np.float64
    lips = pts[list(MOUTH)]
    # the astronaut's mouth lies around x 200..245, y 138..155 in this photo
    assert np.all((lips[:, 0] > 185) & (lips[:, 0] < 260)), lips
    assert np.all((lips[:, 1] > 125) & (lips[:, 1] < 170)), lips
    # anatomy: the right mouth corner (subject's) is left on the image, the eyes above the mouth,
    # the upper lip above the lower lip, the chin below everything on the lips
    right, left = pts[SCHEME.index("mouth_corner_right")], pts[SCHEME.index("mouth_corner_left")]
    assert right[0] < left[0]
    assert pts[SCHEME.index("eye_right_outer"), 1] < lips[:, 1].min()
    assert pts[SCHEME.index("lip_outer_upper_mid"), 1] < pts[SCHEME.index("lip_outer_lower_mid"), 1]
    assert pts[SCHEME.index("chin"), 1] > lips[:, 1].max()
    assert 40 < inter_ocular(pts) < 90
    assert 0 <= mouth_opening(pts) < 20


def test_no_face_gives_none():
    assert detect_landmarks(np.full((120, 160, 3), 90, np.uint8)) is None


def test_bad_image_is_a_clear_error():
    with pytest.raises(LandmarkError, match=r"\(H, W, 3\) uint8"):
        detect_landmarks(np.zeros((10, 10), np.uint8))


def test_missing_mediapipe_says_how_to_install(monkeypatch):
    landmarks._face_mesh.cache_clear()
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # makes `import mediapipe` fail
    try:
        with pytest.raises(LandmarkError, match=r"pip install 'lipgl\[track\]'"):
            detect_landmarks(np.zeros((8, 8, 3), np.uint8))
    finally:
        monkeypatch.undo()
        landmarks._face_mesh.cache_clear()


def _frames(values):
    return [None if v is None else np.full((3, 2), float(v)) for v in values]


def test_fill_gaps_interpolates_inner_and_holds_ends():
    filled, missing = fill_gaps(_frames([None, 0, None, None, 3, None]), max_gap=2)
    assert missing == (0, 2, 3, 5)
    assert filled[:, 0, 0].tolist() == [0, 0, 1, 2, 3, 3]


def test_fill_gaps_refuses_a_long_gap_and_lists_it():
    with pytest.raises(LandmarkError, match=r"frames 1-3") as info:
        fill_gaps(_frames([0, None, None, None, 4]), max_gap=2, source="clip.mp4")
    assert "clip.mp4" in str(info.value)


def test_fill_gaps_no_face_at_all_names_the_source():
    with pytest.raises(LandmarkError, match="no face found in any of the 3 frames of clip.mp4"):
        fill_gaps([None, None, None], source="clip.mp4")


def _write_flat_clip(path, count=8, size=(64, 48)):
    from lipgl.video import write_video

    frames = [np.full((size[1], size[0], 3), 40 + 10 * i, np.uint8) for i in range(count)]
    write_video(path, frames, fps=25)
    return path


def test_track_video_reports_and_fills_missing_frames(tmp_path, monkeypatch):
    clip = _write_flat_clip(tmp_path / "flat.mp4", count=8)
    base = np.arange(SCHEME.n * 2, dtype=np.float64).reshape(SCHEME.n, 2)
    calls = []

    def fake_detect(image):  # a face everywhere except frames 2 and 3
        i = len(calls)
        calls.append(i)
        return None if i in (2, 3) else base + i

    monkeypatch.setattr(landmarks, "detect_landmarks", fake_detect)
    result = track_video(clip, max_gap=2)
    assert result.missing == (2, 3)
    assert result.image_size == (64, 48)
    assert result.track.T == 8 and result.track.fps == pytest.approx(25.0)
    assert result.track.indices.tolist() == list(range(SCHEME.n))
    np.testing.assert_allclose(result.points[2], base + 2)  # linear between frames 1 and 4
    np.testing.assert_allclose(result.points[3], base + 3)
    np.testing.assert_allclose(result.points[5], base + 5)

    calls.clear()
    with pytest.raises(LandmarkError, match="frames 2-3"):
        track_video(clip, max_gap=1)

    calls.clear()
    every_other = track_video(clip, step=2)  # frames 0, 2, 4, 6 -> detector calls 0..3
    assert every_other.frame_numbers == (0, 2, 4, 6)
    assert every_other.track.fps == pytest.approx(12.5)
    assert every_other.missing == (2, 3)


def test_video_without_a_face_names_the_file(tmp_path):
    clip = _write_flat_clip(tmp_path / "no_face.mp4", count=5)
    with pytest.raises(LandmarkError, match="no_face.mp4"):
        track_video(clip)


def test_file_that_is_not_a_video(tmp_path):
    bogus = tmp_path / "notes.mp4"
    bogus.write_text("this is not a video\n")
    with pytest.raises(VideoError, match="notes.mp4"):
        track_video(bogus)
    with pytest.raises(VideoError, match="does not exist"):
        track_video(tmp_path / "absent.mp4")


def test_tracker_failure_names_file_and_frame(tmp_path, monkeypatch):
    clip = _write_flat_clip(tmp_path / "flat.mp4", count=3)

    def broken(image):
        raise RuntimeError("graph error")

    monkeypatch.setattr(landmarks, "detect_landmarks", broken)
    with pytest.raises(LandmarkError, match=r"flat.mp4, frame 0: mediapipe FaceMesh failed"):
        track_video(clip)
