"""``lipgl track`` of several clips or folders: a track each, failures named, names checked first.

A lip-reading data set took a shell loop: ``lipgl track a.mpg b.mpg -o tracks/`` was
refused (one file only)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from lipgl.cli.main import main
from lipgl.errors import InputError
from lipgl.realface.tracks import clips_in, track_names

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA") or REPO.parent / "shared" / "data")
GRID = DATA / "grid"


def _points(path: Path) -> list:
    return json.loads(path.read_text())["frames"]


@pytest.mark.realdata
@pytest.mark.skipif(not GRID.is_dir(), reason=f"no shared clips under {DATA} (set LIPGL_DATA)")
def test_a_folder_of_clips_becomes_a_folder_of_tracks(tmp_path, capsys):
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    clips = tmp_path / "clips"
    clips.mkdir()
    for name in ("bbaf2n.mpg", "lbax4n.mpg"):
        shutil.copy(GRID / name, clips / name)
    (clips / "notes.txt").write_text("not a clip")
    (clips / "cut.mpg").write_bytes((GRID / "pwij3p.mpg").read_bytes()[:5000])  # no face
    out = tmp_path / "tracks"
    assert main(["track", str(clips), "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"failed: {clips / 'cut.mpg'}: no face found")
    assert err[-1] == (
        f"lipgl track: error: 1 of 3 clips failed (listed above); the others were tracked "
        f"into {out}"
    )
    assert sorted(p.name for p in out.iterdir()) == ["bbaf2n.track.json", "lbax4n.track.json"]
    # each is what the one-clip command writes
    one = tmp_path / "one.track.json"
    assert main(["track", str(clips / "lbax4n.mpg"), "-o", str(one), "-q"]) == 0
    assert _points(one) == _points(out / "lbax4n.track.json")


def test_clip_names_are_checked_before_any_tracking(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    for folder in (a, b):
        (folder / "s1.mpg").write_bytes(b"")
    with pytest.raises(InputError, match=r"would both be tracked to s1\.track\.json"):
        track_names(clips_in([a, b]), tmp_path / "out")
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is a file; tracks of several clips go into a folder"):
        track_names(clips_in([a]), tmp_path / "file")
    with pytest.raises(InputError, match="holds no clips"):
        clips_in([tmp_path / "file", tmp_path])  # tmp_path: folders only, no clips
    with pytest.raises(InputError, match="no such clip or folder"):
        clips_in([tmp_path / "missing.mpg"])
    assert track_names([a / "s1.mpg"], a) == [a / "s1.track.json"]
    (a / "s1.track.json").symlink_to(a / "s1.mpg")  # the track would replace the clip
    with pytest.raises(InputError, match="is the input"):
        track_names([a / "s1.mpg"], a)


def test_the_cli_refuses_colliding_clips_in_one_line(tmp_path, capsys):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "s1.mpg").write_bytes(b"")
    argv = ["track", str(tmp_path / "a"), str(tmp_path / "b"), "-o", str(tmp_path / "t")]
    assert main(argv) == 1
    assert "would both be tracked to s1.track.json" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
