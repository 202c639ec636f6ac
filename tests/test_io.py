"""One writer: every file lipgl writes goes through lipgl._io, atomically, with umask modes.

Files written by the library (BaseSet.save, Track.save, write_video) and by the
commands (render, track, bases, eval --json --sheet) get the mode any new file
gets (0644 under umask 022), and an interrupted write leaves the previous file
intact with no temporary file left beside it.
"""

import ast
import importlib.util
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl import _io
from lipgl.cli import main
from lipgl.demo import demo_dir
from lipgl.errors import InputError, VideoError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.video import VideoWriter, probe, write_video

REPO = Path(__file__).resolve().parents[1]
DEMO = demo_dir()
CLIP = "grid/id2_vcd_swwp2s.mpg"


def _data_dir() -> Path:
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(old)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def files_under(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if ".partial-" in p.name)


def short_track(frames: int = 4) -> Track:
    track = Track.load(DEMO / "konnichiwa.track.json")
    return Track(
        points=track.points[:frames],
        indices=track.indices,
        fps=track.fps,
        image_size=track.image_size,
    )


def frames(count: int, fail_at: int | None = None, exc: BaseException | None = None):
    for i in range(count):
        if i == fail_at:
            raise exc
        yield np.full((32, 48, 3), 10 * i, np.uint8)


# --- modes: 0644 under umask 022, whoever writes -------------------------------


def test_baseset_and_track_save_are_0644(tmp_path, umask_022):
    folder = tmp_path / "bases"
    assert BaseSet.load(DEMO / "face_a").save(folder) == folder / "baseset.json"
    written = files_under(folder)
    assert {p.suffix for p in written} == {".json", ".png"}
    assert {p.name: mode(p) for p in written} == {p.name: 0o644 for p in written}
    track = short_track().save(tmp_path / "t.track.json")
    assert mode(Path(track)) == 0o644
    assert leftovers(tmp_path) == []


def test_the_umask_decides(tmp_path):
    old = os.umask(0o077)
    try:
        _io.atomic_write_text(tmp_path / "private.txt", "x")
        write_video(tmp_path / "private.mp4", frames(2), fps=25, preset="ultrafast")
    finally:
        os.umask(old)
    assert mode(tmp_path / "private.txt") == 0o600
    assert mode(tmp_path / "private.mp4") == 0o600


def test_write_video_and_lipgl_render_are_0644(tmp_path, umask_022):
    out = write_video(tmp_path / "lib.mp4", frames(3), fps=25, preset="ultrafast")
    assert mode(out) == 0o644
    track = short_track().save(tmp_path / "t.track.json")
    rendered = tmp_path / "cli.mp4"
    args = ["render", str(DEMO / "face_a"), str(track), "-o", str(rendered), "--size", "64x64"]
    assert main([*args, "--method", "joint", "-q", "--preset", "ultrafast"]) == 0
    assert probe(rendered)["frames"] == 4
    assert mode(rendered) == 0o644
    assert leftovers(tmp_path) == []


@pytest.mark.realdata
def test_lipgl_track_bases_eval_write_0644(tmp_path, umask_022):
    if importlib.util.find_spec("mediapipe") is None:
        pytest.skip("lipgl track/bases/eval need mediapipe: pip install 'lipgl[track]'")
    clip = _data_dir() / CLIP
    if not clip.is_file():
        pytest.skip(f"shared clip not found at {clip} (set LIPGL_DATA)")
    track = tmp_path / "clip.track.json"
    assert main(["track", str(clip), "-o", str(track), "--max-frames", "5", "-q"]) == 0
    assert Track.load(track).T == 5
    bases = tmp_path / "bases"
    assert main(["bases", str(clip), "-o", str(bases), "-q"]) == 0  # no --max-frames there
    report, sheet = tmp_path / "eval.json", tmp_path / "eval.png"
    args = ["eval", str(bases), str(clip), "--max-frames", "6", "--sheet-frames", "2"]
    assert main([*args, "--json", str(report), "--sheet", str(sheet), "-q"]) == 0
    written = [track, report, sheet, *files_under(bases)]
    assert len(written) == 3 + 7  # six base images and baseset.json
    assert {str(p): mode(p) for p in written} == {str(p): 0o644 for p in written}
    assert leftovers(tmp_path) == []


# --- interrupted writes: the previous file stays, no temporary file -------------


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), RuntimeError("disk on fire")])
def test_interrupted_atomic_write_keeps_the_previous_file(tmp_path, exc):
    target = tmp_path / "report.json"
    target.write_text("the previous report")

    def write(path: Path) -> None:
        with open(path, "w", encoding="utf-8") as f:
            f.write('{"half": ')  # half a file ...
            f.flush()
            raise exc  # ... then Ctrl-C, or a bug

    with pytest.raises(type(exc)):
        _io.atomic_write(target, write)
    assert target.read_text() == "the previous report"
    assert leftovers(tmp_path) == []
    with pytest.raises(type(exc)):
        with _io.temp_path(target) as temp:
            temp.write_text("half")
            raise exc
    assert target.read_text() == "the previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]


def test_interrupted_baseset_save_keeps_the_previous_set(tmp_path, monkeypatch):
    other = BaseSet.load(DEMO / "face_b")
    folder = tmp_path / "bases"
    BaseSet.load(DEMO / "face_a").save(folder)
    before = {p.name: p.read_bytes() for p in files_under(folder)}
    calls = []
    real = Image.Image.save

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:  # Ctrl-C after two images of the new set
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    # Pillow writes every PNG, whatever BaseSet.save does around it.
    monkeypatch.setattr(Image.Image, "save", interrupted)
    with pytest.raises(KeyboardInterrupt):
        other.save(folder, overwrite=True)
    monkeypatch.undo()
    assert len(calls) == 3
    after = {p.name: p.read_bytes() for p in files_under(folder)}
    assert sorted(after) == sorted(before) and after["baseset.json"] == before["baseset.json"]
    for name in after:  # each file whole: the old one, or (file by file) a complete new one
        if after[name] != before[name]:
            with Image.open(folder / name) as picture:
                picture.load()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), RuntimeError("renderer broke")])
def test_interrupted_video_keeps_the_previous_file(tmp_path, exc):
    target = tmp_path / "out.mp4"
    first = write_video(target, frames(3), fps=25, preset="ultrafast")
    before = first.read_bytes()
    with pytest.raises(type(exc)):
        write_video(target, frames(10, fail_at=5, exc=exc), fps=25, preset="ultrafast")
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_video_writer_streams_into_a_pending_file(tmp_path, umask_022):
    target = tmp_path / "out.mkv"
    with VideoWriter(target, fps=25, preset="ultrafast") as writer:
        writer.write(np.zeros((32, 32, 3), np.uint8))
        (temp,) = [p for p in tmp_path.iterdir()]
        assert temp.name.startswith(".out.mkv.partial-") and temp.suffix == ".mkv"
        assert mode(temp) == 0o644 and not target.exists()
    assert mode(target) == 0o644 and probe(target)["frames"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mkv"]


def test_pending_file_commit_and_abort(tmp_path, umask_022):
    target = tmp_path / "data.bin"
    target.write_bytes(b"old")
    pending = _io.PendingFile(target)
    pending.temp.write_bytes(b"new")
    pending.abort()
    pending.commit()  # after abort: nothing
    assert pending.done and target.read_bytes() == b"old" and not pending.temp.exists()
    pending = _io.PendingFile(target)
    pending.temp.write_bytes(b"new")
    assert pending.commit() == target
    pending.abort()  # after commit: nothing to remove
    assert target.read_bytes() == b"new" and mode(target) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.bin"]
    with pytest.raises(VideoError, match="cannot write"):
        _io.PendingFile(tmp_path / "missing" / "x.mp4", error=VideoError)
    with pytest.raises(InputError, match="cannot write"):
        _io.PendingFile(tmp_path / "missing" / "x.json")


def test_no_other_temp_file_code_in_lipgl():
    """_io.py is the only module that makes temporary files or renames over a target."""
    forbidden = {"replace", "rename", "mkstemp", "NamedTemporaryFile", "token_hex"}
    for path in sorted((REPO / "lipgl").rglob("*.py")):
        if path.name == "_io.py" and path.parent.name == "lipgl":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                base = node.func.value
                name = node.func.attr
                if name in {"replace", "rename"} and not (
                    isinstance(base, ast.Name) and base.id in {"os", "shutil"}
                ):
                    continue  # str.replace and the like
                assert name not in forbidden, f"{path}:{node.lineno}: {name}(); use lipgl._io"
