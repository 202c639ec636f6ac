"""Track: validation, JSON round trip, checks against a base set."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lipgl.errors import TrackError
from lipgl.model.track import Track
from lipgl.testing import LIP_INDICES, face_shapes, tiny_baseset


def _track(T=4, p=3, fps=25.0, **kw):
    rng = np.random.default_rng(0)
    return Track(rng.uniform(0, 64, size=(T, p, 2)), np.arange(p) * 2, fps, **kw)


def test_construct_and_properties():
    tr = _track(T=5, p=3, fps=30)
    assert (tr.T, tr.p, len(tr), tr.fps) == (5, 3, 5, 30.0)
    assert tr.points.dtype == np.float64 and tr.indices.dtype == np.int64
    assert np.isclose(tr.duration, 5 / 30)
    with pytest.raises(ValueError):
        tr.points[0, 0, 0] = 1.0  # read-only


def test_from_shapes_takes_the_tracked_columns():
    shapes = face_shapes(4)
    tr = Track.from_shapes(shapes, LIP_INDICES, fps=25, image_size=(256, 256))
    assert tr.points.shape == (4, 10, 2)
    np.testing.assert_array_equal(tr.points, shapes[:, LIP_INDICES])
    with pytest.raises(TrackError, match=r"column 1: point index 99 is out of range 0..31"):
        Track.from_shapes(shapes, [0, 99], fps=25)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_inf_names_frame_and_point(bad):
    pts = np.ones((4, 3, 2))
    pts[2, 1, 0] = bad
    with pytest.raises(TrackError, match=r"frame 2, point 1: .* not finite"):
        Track(pts, [0, 1, 2], 25)


def test_duplicate_indices_named():
    with pytest.raises(TrackError, match=r"point index 5 appears in columns \[0, 2\]"):
        Track(np.ones((2, 3, 2)), [5, 1, 5], 25)


@pytest.mark.parametrize("fps", [0, -25, np.nan, np.inf, "x"])
def test_bad_fps(fps):
    with pytest.raises(TrackError, match=r"fps must be"):
        Track(np.ones((2, 3, 2)), [0, 1, 2], fps)


def test_bad_shapes_and_indices():
    with pytest.raises(TrackError, match=r"\(T, p, 2\)"):
        Track(np.ones((3, 2)), [0, 1], 25)
    with pytest.raises(TrackError, match=r"\(T, p, 2\)"):
        Track(np.ones((0, 2, 2)), [0, 1], 25)
    with pytest.raises(TrackError, match=r"expected \(2,\)"):
        Track(np.ones((3, 2, 2)), [0, 1, 2], 25)
    with pytest.raises(TrackError, match=r"column 1: point index -3 is negative"):
        Track(np.ones((3, 2, 2)), [0, -3], 25)
    with pytest.raises(TrackError, match=r"integer"):
        Track(np.ones((3, 2, 2)), [0, 1.5], 25)
    with pytest.raises(TrackError, match=r"image_size"):
        Track(np.ones((3, 2, 2)), [0, 1], 25, image_size=(0, 10))


def test_save_load_round_trip(tmp_path):
    tr = _track(image_size=(64, 48))
    path = tr.save(tmp_path / "t.json")
    doc = json.loads(path.read_text())
    assert doc["format"] == "lipgl-track" and doc["version"] == 1
    assert doc["indices"] == [0, 2, 4] and doc["image_size"] == [64, 48]
    assert len(doc["frames"]) == 4 and len(doc["frames"][0]) == 3
    back = Track.load(path)
    assert back == tr and np.array_equal(back.points, tr.points)
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]  # no temporary left
    plain = _track()
    plain.save(tmp_path / "u.json")
    assert Track.load(tmp_path / "u.json").image_size is None


def test_load_errors_name_the_file(tmp_path):
    path = tmp_path / "t.json"
    with pytest.raises(TrackError, match=r"t.json: no such track file"):
        Track.load(path)
    path.write_text("[1, 2")
    with pytest.raises(TrackError, match=r"t.json: cannot read it as JSON"):
        Track.load(path)
    path.write_text(json.dumps({"format": "lipgl-baseset", "version": 1}))
    with pytest.raises(TrackError, match=r"not a lipgl track"):
        Track.load(path)
    path.write_text(json.dumps({"format": "lipgl-track", "version": 7}))
    with pytest.raises(TrackError, match=r"unsupported version 7"):
        Track.load(path)
    path.write_text(json.dumps({"format": "lipgl-track", "version": 1, "fps": 25}))
    with pytest.raises(TrackError, match=r"missing indices, frames"):
        Track.load(path)
    doc = {"format": "lipgl-track", "version": 1, "fps": 25, "indices": [0, 1]}
    path.write_text(json.dumps({**doc, "frames": [[[1, 2], [3, 4]], [[1, 2]]]}))
    with pytest.raises(TrackError, match=r"same length"):
        Track.load(path)
    path.write_text(json.dumps({**doc, "frames": [[[1, 2], [3, 4]], [[1, 2], [None, 4]]]}))
    with pytest.raises(TrackError, match=r"t.json: frame 1, point 1"):
        Track.load(path)


def test_check_baseset():
    bs = tiny_baseset(3, (64, 64))
    Track(np.ones((2, 2, 2)), [0, 31], 25).check_baseset(bs)
    with pytest.raises(TrackError, match=r"column 1 tracks point 32, .* points 0..31"):
        Track(np.ones((2, 2, 2)), [0, 32], 25).check_baseset(bs)
    other = Track(np.ones((2, 2, 2)), [0, 1], 25, image_size=(640, 480))
    with pytest.raises(TrackError, match=r"640x480 frames but the base images are 64x64.*align"):
        other.check_baseset(bs)
    other.check_baseset(bs, allow_other_size=True)
    Track(np.ones((2, 2, 2)), [0, 1], 25, image_size=(64, 64)).check_baseset(bs)
