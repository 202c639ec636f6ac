"""An output never replaces an input of the same run, nor anything that is not a regular file.

Every command checks its outputs before any work, and refuses in one line naming
both paths: an output that is (through links too) one of the run's input files,
a file inside an input base-set folder, or a device, FIFO, socket or folder. The
library's writers refuse the non-regular targets themselves: a rename over
``/dev/null`` run as root replaces the device node with a regular file.

``/dev/null`` and ``/dev/full`` are only ever given to the path check here, never
written: a test that wrote them without the check in place would destroy them.
"""

import json
import os
import shutil
import stat
import sys
from pathlib import Path

import numpy as np
import pytest

from lipgl import _io
from lipgl.cli import main
from lipgl.demo import demo_dir
from lipgl.errors import InputError, VideoError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.video import check_video_output, write_video

DEMO = demo_dir()


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A folder with a base set (B/), a short track and a stand-in clip; the cwd."""
    shutil.copytree(DEMO / "face_a", tmp_path / "B")
    data = json.loads((DEMO / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"][:4]
    (tmp_path / "t.track.json").write_text(json.dumps(data))
    (tmp_path / "clip.mpg").write_bytes(b"not really a video, never read: refused before")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def is_fifo(path: Path) -> bool:
    return stat.S_ISFIFO(os.lstat(path).st_mode)


def refused(capsys, argv: list[str], *needles: str) -> str:
    """Run the command in-process; it must exit 1 with one line holding every needle."""
    assert main(argv) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert "internal error" not in lines[0], lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def no_strays(folder: Path) -> None:
    assert [p.name for p in folder.rglob(".*")] == []


# --- the check itself -------------------------------------------------------------


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_a_device_is_refused_by_the_path_check(device):
    if not Path(device).exists():
        pytest.skip(f"{device} is absent here")
    with pytest.raises(InputError, match="character device, not a regular file"):
        _io.check_output(device)


def test_a_link_to_a_device_is_refused(tmp_path):
    link = tmp_path / "out.mp4"
    link.symlink_to("/dev/null")
    with pytest.raises(InputError, match="character device"):
        _io.check_output(link)
    with pytest.raises(VideoError, match="character device"):
        check_video_output(link)


def test_fifo_and_folder_are_refused_by_the_path_check(tmp_path):
    with pytest.raises(InputError, match="FIFO"):
        _io.check_output(fifo(tmp_path / "pipe.json"))
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(InputError, match="folder"):
        _io.check_output(tmp_path / "dir.json")


def test_an_input_is_refused_through_links_and_inside_folders(tmp_path):
    source = tmp_path / "in.json"
    source.write_text("{}")
    (tmp_path / "link.json").symlink_to(source)
    with pytest.raises(InputError, match="is the input"):
        _io.check_output(source, inputs=[source])
    with pytest.raises(InputError, match=r"'.*link.json' is the input '.*in.json'"):
        _io.check_output(tmp_path / "link.json", inputs=[source])
    with pytest.raises(InputError, match="inside the input folder"):
        _io.check_output(tmp_path / "sub" / "x.png", input_folders=[tmp_path])


def test_an_unrelated_regular_file_may_be_replaced(tmp_path):
    other = tmp_path / "old.json"
    other.write_text("old")
    assert _io.check_output(other, inputs=[tmp_path / "in.json", None]) == other
    _io.atomic_write_text(other, "new")
    assert other.read_text() == "new"


def test_check_output_messages_name_both_paths_and_the_way_out(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("in.json").write_text("{}")
    Path("link.json").symlink_to("in.json")
    os.link("in.json", "hard.json")
    Path("B").mkdir()
    real = repr(str(tmp_path.resolve() / "in.json"))
    tail = "; writing it would destroy the input: choose another output name"
    cases = [
        (
            "in.json",
            {"inputs": [None, "in.json"]},
            f"output 'in.json' is the input 'in.json'{tail}",
        ),
        (
            "link.json",
            {"inputs": ["in.json"]},
            f"output 'link.json' is the input 'in.json' (through {real}){tail}",
        ),
        (
            "hard.json",
            {"inputs": ["x.json", "in.json"]},
            f"output 'hard.json' is the input 'in.json' (through {real}){tail}",
        ),
        (
            "B/x.png",
            {"input_folders": [None, "B"], "what": "--sheet"},
            "--sheet 'B/x.png' is inside the input folder 'B'; "
            "lipgl does not write into a folder it reads: choose an output outside it",
        ),
    ]
    for out, kwargs, message in cases:
        with pytest.raises(InputError) as caught:
            _io.check_output(out, **kwargs)
        assert str(caught.value) == message
    assert _io.check_output("new.json", ["in.json", None], [None, "B"]) == Path("new.json")


def test_check_output_refuses_paths_it_cannot_resolve(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cases = [
        ("a\x00b.json", {}, "output 'a\\x00b.json' contains a NUL character"),
        ("a\x00b.json", {"what": "--json"}, "--json 'a\\x00b.json' contains a NUL character"),
        ("o.json", {"inputs": ["in\x00.json"]}, "input 'in\\x00.json' contains a NUL character"),
        ("o.json", {"input_folders": ["B\x00"]}, "input folder 'B\\x00' contains a NUL character"),
    ]
    if sys.version_info < (3, 13):  # Path.resolve raises on a link loop before 3.13
        Path("loop.json").symlink_to("loop.json")
        cases += [
            ("loop.json", {}, "output 'loop.json' cannot be resolved: Symlink loop from "),
            ("o.json", {"inputs": ["loop.json"]}, "input 'loop.json' cannot be resolved: "),
            ("o.json", {"input_folders": ["loop.json"]}, "input folder 'loop.json' cannot be "),
        ]
    for out, kwargs, message in cases:
        with pytest.raises(VideoError) as caught:
            _io.check_output(out, error=VideoError, **kwargs)
        assert str(caught.value).startswith(message), str(caught.value)
        if "NUL" in message:
            assert str(caught.value) == message


# --- the library's writers refuse non-regular targets ------------------------------


def test_api_writers_refuse_a_fifo(tmp_path):
    pipe = fifo(tmp_path / "out.mp4")
    with pytest.raises(InputError, match="FIFO"):
        _io.atomic_write_text(pipe, "x")
    with pytest.raises(InputError, match="FIFO"):
        _io.PendingFile(pipe)
    with pytest.raises(VideoError, match="FIFO"):
        write_video(pipe, [np.zeros((16, 16, 3), np.uint8)], fps=25, preset="ultrafast")
    track = Track.load(DEMO / "konnichiwa.track.json")
    with pytest.raises(InputError, match="FIFO"):
        track.save(fifo(tmp_path / "t.track.json"))
    assert is_fifo(pipe) and is_fifo(tmp_path / "t.track.json")
    no_strays(tmp_path)


def test_api_writers_refuse_a_folder(tmp_path):
    (tmp_path / "out.json").mkdir()
    with pytest.raises(InputError, match="folder"):
        _io.atomic_write_text(tmp_path / "out.json", "x")
    assert (tmp_path / "out.json").is_dir()
    no_strays(tmp_path)


# --- lipgl render ---------------------------------------------------------------


def test_render_refuses_its_track_as_output(work, capsys):
    track = work / "t.mp4"  # a track file of any name is read as JSON
    shutil.copy(work / "t.track.json", track)
    before = track.read_bytes()
    refused(capsys, ["render", "B", "t.mp4", "-o", "t.mp4"], "'t.mp4' is the input 't.mp4'")
    (work / "link.mp4").symlink_to(track)
    refused(capsys, ["render", "B", "t.mp4", "-o", "link.mp4"], "link.mp4", "t.mp4")
    assert track.read_bytes() == before
    no_strays(work)


def test_render_refuses_its_audio_as_output(work, capsys):
    sound = work / "talk.mp4"
    write_video(sound, [np.zeros((16, 16, 3), np.uint8)] * 2, fps=25, preset="ultrafast")
    before = sound.read_bytes()
    argv = ["render", "B", "t.track.json", "-o", "talk.mp4", "--audio", "talk.mp4"]
    refused(capsys, argv, "'talk.mp4' is the input 'talk.mp4'")
    assert sound.read_bytes() == before


def test_render_refuses_an_output_inside_the_base_set(work, capsys):
    (work / "B" / "preview.mp4").write_bytes(b"the user's own preview")
    argv = ["render", "B", "t.track.json", "-o", "B/preview.mp4"]
    refused(capsys, argv, "'B/preview.mp4' is inside the input folder 'B'")
    shutil.copytree(DEMO / "face_b", work / "B2")
    argv = ["render", "B2", "t.track.json", "-o", "B/new.mp4", "--transfer-from", "B"]
    refused(capsys, argv, "'B/new.mp4' is inside the input folder 'B'")
    assert (work / "B" / "preview.mp4").read_bytes() == b"the user's own preview"
    assert not (work / "B" / "new.mp4").exists()


def test_render_refuses_a_fifo_and_a_folder(work, capsys):
    pipe = fifo(work / "out.mp4")
    refused(capsys, ["render", "B", "t.track.json", "-o", "out.mp4"], "'out.mp4'", "FIFO")
    assert is_fifo(pipe)
    (work / "dir.mp4").mkdir()
    refused(capsys, ["render", "B", "t.track.json", "-o", "dir.mp4"], "'dir.mp4'", "folder")
    no_strays(work)


def test_demo_refuses_a_fifo(work, capsys):
    pipe = fifo(work / "demo.mp4")
    refused(capsys, ["demo", "-o", "demo.mp4"], "FIFO")
    assert is_fifo(pipe)


# --- lipgl track ----------------------------------------------------------------


def test_track_refuses_its_video_as_output(work, capsys):
    before = (work / "clip.mpg").read_bytes()
    refused(capsys, ["track", "clip.mpg", "-o", "clip.mpg"], "'clip.mpg' is the input 'clip.mpg'")
    assert (work / "clip.mpg").read_bytes() == before


def test_track_refuses_a_fifo(work, capsys):
    pipe = fifo(work / "clip.track.json")
    refused(capsys, ["track", "clip.mpg", "-o", "clip.track.json"], "FIFO")
    assert is_fifo(pipe)


# --- lipgl eval -----------------------------------------------------------------


def test_eval_refuses_its_video_as_json(work, capsys):
    before = (work / "clip.mpg").read_bytes()
    refused(capsys, ["eval", "B", "clip.mpg", "--json", "clip.mpg"], "--json 'clip.mpg'", "input")
    assert (work / "clip.mpg").read_bytes() == before


def test_eval_refuses_a_sheet_inside_the_base_set(work, capsys):
    before = (work / "B" / "A.png").read_bytes()
    argv = ["eval", "B", "clip.mpg", "--sheet", "B/A.png"]
    refused(capsys, argv, "--sheet 'B/A.png' is inside the input folder 'B'")
    assert (work / "B" / "A.png").read_bytes() == before
    assert BaseSet.load(work / "B") == BaseSet.load(DEMO / "face_a")


def test_eval_refuses_one_file_for_json_and_sheet(work, capsys):
    argv = ["eval", "B", "clip.mpg", "--json", "out.png", "--sheet", "out.png"]
    refused(capsys, argv, "--json and --sheet", "out.png")


def test_eval_refuses_a_fifo(work, capsys):
    pipe = fifo(work / "eval.json")
    refused(capsys, ["eval", "B", "clip.mpg", "--json", "eval.json"], "--json", "FIFO")
    assert is_fifo(pipe)


# --- lipgl bases ----------------------------------------------------------------


def test_bases_refuses_a_folder_of_the_users_own_files(work, capsys):
    own = work / "mine"
    own.mkdir()
    (own / "B0.png").write_bytes(b"the user's own picture")
    line = refused(capsys, ["bases", "clip.mpg", "-o", "mine"], "'mine'", "--overwrite")
    assert "empty or new folder" in line
    refused(capsys, ["bases", "clip.mpg", "-o", "mine", "--overwrite"], "'mine'", "no lipgl base")
    assert (own / "B0.png").read_bytes() == b"the user's own picture"
    assert sorted(p.name for p in own.iterdir()) == ["B0.png"]


def test_bases_asks_for_overwrite_over_a_base_set(work, capsys):
    argv = ["bases", "clip.mpg", "-o", "B"]
    refused(capsys, argv, "'B'", "holds a lipgl base set", "--overwrite")
    assert BaseSet.load(work / "B") == BaseSet.load(DEMO / "face_a")


def test_bases_refuses_the_folder_holding_its_video(work, capsys):
    (work / "clips").mkdir()
    shutil.move(work / "clip.mpg", work / "clips" / "clip.mpg")
    argv = ["bases", "clips/clip.mpg", "-o", "clips", "--overwrite"]
    refused(capsys, argv, "'clips'", "holds the input video 'clips/clip.mpg'")
    refused(capsys, ["bases", "clips/clip.mpg", "-o", "."], "names no folder of its own")
    refused(capsys, ["bases", "clips/clip.mpg", "-o", "clips/clip.mpg"], "is the input video")
    assert (work / "clips" / "clip.mpg").is_file()
