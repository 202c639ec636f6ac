"""Every bad base-set or track file closes with one lipgl error naming the file and the fault.

Each case here was found by trying hostile input (the hardening issue): before
the fix it raised a Python error ("an internal error" on the CLI), or was
silently accepted.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from lipgl.cli.main import main
from lipgl.errors import BaseSetError, TrackError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.testing import tiny_baseset


@pytest.fixture
def saved(tmp_path):
    path = tiny_baseset(3, (16, 16)).save(tmp_path / "set")
    return path, json.loads(path.read_text())


def _load_with(path, doc):
    path.write_text(json.dumps(doc))
    return BaseSet.load(path)


def test_version_true_is_not_version_1(saved):
    path, doc = saved
    with pytest.raises(BaseSetError, match=r"baseset\.json: unsupported version True"):
        _load_with(path, {**doc, "version": True})


def test_boolean_coordinate_is_refused(saved):
    path, doc = saved
    doc["bases"][1]["points"][0] = [1, True]
    with pytest.raises(
        BaseSetError, match=r"base 'I': \"points\" must hold numbers only, found True"
    ):
        _load_with(path, doc)


def test_image_size_as_an_object_is_refused(saved):
    path, doc = saved
    with pytest.raises(BaseSetError, match=r"\"image_size\" must be \[W, H\]"):
        _load_with(path, {**doc, "image_size": {"0": 16, "1": 16}})


def test_huge_triangle_index_is_reported_as_it_is(saved):
    path, doc = saved
    with pytest.raises(BaseSetError, match=r"point index 9223372036854775808, out of range"):
        _load_with(path, {**doc, "triangles": [[0, 1, 2**63]]})


def test_boolean_triangle_index_is_refused(saved):
    path, doc = saved
    with pytest.raises(BaseSetError, match=r"\"triangles\" must hold numbers only"):
        _load_with(path, {**doc, "triangles": [[0, 1, True]]})


def test_nul_byte_in_an_image_path(saved):
    path, doc = saved
    doc["bases"][0]["image"] = "A\x00.png"
    with pytest.raises(BaseSetError, match=r"base 'A': image path 'A\\x00.png' contains a NUL"):
        _load_with(path, doc)


def test_300_character_image_name(saved):
    path, doc = saved
    doc["bases"][0]["image"] = "x" * 300 + ".png"
    with pytest.raises(
        BaseSetError, match=r"image of base .A. cannot be opened \(File name too long\)"
    ):
        _load_with(path, doc)


def test_deeply_nested_json_is_a_lipgl_error(saved):
    path, _ = saved
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(BaseSetError, match="cannot read it as JSON"):
        BaseSet.load(path)


# ------------------------------------------------------------------ tracks


@pytest.fixture
def track_file(tmp_path):
    bases = tiny_baseset(3, (16, 16))
    path = Track(bases.points[:, :3], [0, 1, 2], 25.0, bases.size).save(tmp_path / "t.track.json")
    return path, json.loads(path.read_text())


def _track_with(path, doc):
    path.write_text(json.dumps(doc))
    return Track.load(path)


def test_track_nested_list_in_indices(track_file):
    path, doc = track_file
    with pytest.raises(TrackError, match=r"t\.track\.json: \"indices\" must be an integer"):
        _track_with(path, {**doc, "indices": [[0], 1, 2]})


def test_track_boolean_index_and_version(track_file):
    path, doc = track_file
    with pytest.raises(TrackError, match=r"\"indices\" must be an integer, found True"):
        _track_with(path, {**doc, "indices": [True, 1, 2]})
    with pytest.raises(TrackError, match="unsupported version True"):
        _track_with(path, {**doc, "version": True})


def test_track_image_size_as_an_object(track_file):
    path, doc = track_file
    with pytest.raises(TrackError, match=r"\"image_size\" must be \[W, H\]"):
        _track_with(path, {**doc, "image_size": {"0": 16}})


@pytest.mark.parametrize("fps", [1e19, 1e-9, 0.05, 5000, True, "25", None])
def test_track_fps_outside_the_sane_range(track_file, fps):
    path, doc = track_file
    with pytest.raises(TrackError, match=r"t\.track\.json: fps must be"):
        _track_with(path, {**doc, "fps": fps})


def test_track_fps_limits_are_inclusive(track_file):
    path, doc = track_file
    assert _track_with(path, {**doc, "fps": 0.1}).fps == 0.1
    assert _track_with(path, {**doc, "fps": 1000}).fps == 1000.0


def test_track_huge_index(track_file):
    path, doc = track_file
    with pytest.raises(TrackError, match="out of range"):
        _track_with(path, {**doc, "indices": [0, 1, 2**64]})


def test_track_api_refuses_boolean_fps():
    with pytest.raises(TrackError, match="fps must be a number"):
        Track(np.zeros((1, 1, 2)), [0], True)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "GRIDFACE", "CLIP", "--max-frames", "0"],
         "lipgl eval: error: --max-frames 0 is no count of frames: give a whole number >= 1"),
        (["eval", "GRIDFACE", "CLIP", "--max-frames", "-3"],
         "lipgl eval: error: --max-frames -3 is no count of frames: give a whole number >= 1"),
        (["eval", "GRIDFACE", "CLIP", "--mouth-pad", "nan"],
         "lipgl eval: error: --mouth-pad nan is no padding: give a number from 0 to 10 (of the "
         "lips' extent)"),
        (["track", "CLIP", "--max-frames", "0", "-o", "OUT"],
         "lipgl track: error: --max-frames 0 is no count of frames: give a whole number >= 1"),
    ],
)  # fmt: skip
def test_counts_and_paddings_out_of_range_are_refused_before_any_work(
    tmp_path, capsys, argv, message
):
    # these were internal errors (a zip() too short, NaN to int) or, for track, 1 frame
    from lipgl.demo import grid_face_dir

    clip = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "grid" / "swiz3n.mpg"
    if not clip.is_file():
        pytest.skip(f"{clip} not found")
    names = {"GRIDFACE": str(grid_face_dir()), "CLIP": str(clip), "OUT": str(tmp_path / "t.json")}
    assert main([names.get(a, a) for a in argv]) == 1
    assert capsys.readouterr().err == message + "\n"
    assert list(tmp_path.iterdir()) == []


def test_a_transcript_too_long_for_a_file_name_is_words(tmp_path):
    """A sentence past the system's file-name limit was an internal error ("File name too
    long") where lipgl asked whether it named a file."""
    from lipgl.speech.phones import read_transcript, transcript_file

    words = "word " * 80
    assert transcript_file(words) is None and read_transcript(words) == words
    assert transcript_file("a\x00b") is None
    path = tmp_path / "words.txt"
    path.write_text("set white")
    assert transcript_file(str(path)) == path and read_transcript(str(path)) == "set white"
    assert transcript_file(None) is None
