"""One writer: every file lipgl writes goes through lipgl._io, atomically, with umask modes.

Files written by the library (BaseSet.save, Track.save, write_video) and by the
commands (render, track, bases, eval --json --sheet) get the mode any new file
gets (0644 under umask 022), and an interrupted write leaves the previous file
intact with no temporary file left beside it.
"""

import ast
import ctypes
import errno
import fcntl
import importlib.util
import locale
import os
import re
import resource
import shutil
import signal
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl import _io, _signals, _temps
from lipgl.cli import main
from lipgl.demo import demo_dir
from lipgl.errors import InputError, LipglWarning, VideoError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.video import VideoWriter, probe, write_video

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _nothing_left_pending():
    """Every write here ends committed or removed: none stays on lipgl._io's pending list."""
    yield
    left = sorted(_temps._PENDING)
    _temps._PENDING.clear()
    assert left == [], "left pending"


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
    """_io.py (and _temps.py, its list of temporaries) alone make temporary files or rename."""
    forbidden = {"replace", "rename", "mkstemp", "NamedTemporaryFile", "token_hex"}
    for path in sorted((REPO / "lipgl").rglob("*.py")):
        if path.name in ("_io.py", "_temps.py") and path.parent.name == "lipgl":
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


# --- the temporary file: its name, its clean-up, its errors ---------------------

PARTIAL = r"\.{name}\.partial-[0-9a-f]{{8}}{suffix}"


def test_the_temporary_file_is_hidden_beside_the_target_with_its_suffix(tmp_path):
    pending = _io.PendingFile(tmp_path / "data.bin")
    assert re.fullmatch(PARTIAL.format(name=r"data\.bin", suffix=r"\.bin"), pending.temp.name)
    assert pending.temp.parent == tmp_path and pending.temp.read_bytes() == b""
    pending.abort()
    bare = _io.PendingFile(tmp_path / "data")  # no suffix to keep: .tmp
    assert re.fullmatch(PARTIAL.format(name="data", suffix=r"\.tmp"), bare.temp.name)
    bare.abort()
    assert list(tmp_path.iterdir()) == []


def test_a_taken_temporary_name_is_skipped_then_given_up(tmp_path, monkeypatch):
    target = tmp_path / "data.bin"
    taken = tmp_path / ".data.bin.partial-deadbeef.bin"
    taken.write_bytes(b"someone else's")
    held = os.open(taken, os.O_RDONLY)  # a live writer's: it holds its lock
    fcntl.flock(held, fcntl.LOCK_EX)
    names = iter(["deadbeef", "0badcafe"])
    monkeypatch.setattr(_io.secrets, "token_hex", lambda n: next(names))
    pending = _io.PendingFile(target)  # the first name is taken: the next one is used
    assert pending.temp.name == ".data.bin.partial-0badcafe.bin"
    assert pending.commit() == target and taken.read_bytes() == b"someone else's"
    tries = []
    monkeypatch.setattr(_io.secrets, "token_hex", lambda n: tries.append(n) or "deadbeef")
    with pytest.raises(InputError) as caught:
        _io.PendingFile(target)
    assert str(caught.value) == f"cannot create a temporary file next to {str(target)!r}"
    assert tries == [4] * 100  # a hundred names tried, then a clear error, not a hang
    assert sorted(p.name for p in tmp_path.iterdir()) == [taken.name, "data.bin"]
    os.close(held)


_KILLED_WRITER = """
import os, signal, sys
from lipgl import _io, _signals, _temps
_io.PendingFile(sys.argv[1])
_io.atomic_folder(sys.argv[2], lambda temp: os.kill(os.getpid(), signal.SIGKILL))
"""


def test_a_killed_runs_temporaries_are_removed_by_the_next_write(tmp_path):
    # SIGKILL leaves .partial files and folders that no handler could remove; the
    # kernel drops their locks, so the next writer of the same output knows them.
    out, folder = tmp_path / "a.mp4", tmp_path / "set"
    killed = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(out), str(folder)])
    assert killed.returncode == -signal.SIGKILL
    stale = sorted(p.name for p in tmp_path.iterdir())
    assert len(stale) == 2 and all(".partial-" in name for name in stale)
    other = tmp_path / ".b.mp4.partial-00000000.mp4"  # another output's: not looked at
    other.write_bytes(b"")
    with pytest.warns(LipglWarning) as told:
        _io.atomic_write_text(out, "new")
    (file_note,) = [str(w.message) for w in told]
    assert file_note == (
        "removed the temporary files of an earlier lipgl run that was killed: "
        f"{str(tmp_path / stale[0])!r}"
    )
    with pytest.warns(LipglWarning, match="removed the temporary files of an earlier"):
        _io.atomic_folder(folder, lambda temp: (temp / "x").write_text("x"))
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "a.mp4", "set"]


def test_temporary_file_errors_name_the_target(tmp_path):
    missing = tmp_path / "missing" / "x.json"
    with pytest.raises(InputError) as caught:
        _io.PendingFile(missing)
    assert str(caught.value) == f"cannot write {str(missing)!r}: No such file or directory"
    nul = tmp_path / "a\x00b.json"
    with pytest.raises(VideoError) as caught:
        _io.PendingFile(nul, error=VideoError)
    assert str(caught.value) == f"cannot write {str(nul)!r}: embedded null byte"
    pipe = tmp_path / "pipe.json"
    os.mkfifo(pipe)
    with pytest.raises(InputError) as caught:
        _io.atomic_write_text(pipe, "x")
    assert str(caught.value) == (
        f"cannot write output {str(pipe)!r}: it is a FIFO (named pipe), not a regular file; "
        "lipgl replaces only regular files: choose a file name"
    )
    assert stat.S_ISFIFO(os.lstat(pipe).st_mode) and leftovers(tmp_path) == []


def test_a_node_of_an_unknown_kind_is_refused_too(tmp_path, monkeypatch):
    """Not a file, folder, device, FIFO nor socket (a BSD whiteout, a Solaris door)."""
    target = tmp_path / "odd.json"
    real_stat = os.stat

    def odd_stat(path, *args, **kwargs):
        if os.fspath(path) == str(target):
            return os.stat_result((0o160000 | 0o644, 1, 1, 1, 0, 0, 0, 0, 0, 0))
        return real_stat(path, *args, **kwargs)

    monkeypatch.setattr(os, "stat", odd_stat)
    with pytest.raises(InputError, match=r"it is not a regular file, not a regular file; lipgl"):
        _io.check_output(target)
    with pytest.raises(
        InputError, match=r"^cannot write output '.*odd\.json': it is not a regular"
    ):
        _io.atomic_write_text(target, "x")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("gone", [False, True], ids=["temp-left", "temp-gone"])
def test_an_interruption_while_closing_the_new_temp_file_removes_it(tmp_path, monkeypatch, gone):
    real_close = os.close

    def interrupted(fd):
        real_close(fd)
        if gone:  # already removed: the clean-up must not replace the interruption
            for temp in tmp_path.glob(".*.partial-*"):
                temp.unlink()
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "close", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _io.PendingFile(tmp_path / "x.json")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make", ["file", "folder"])
def test_an_interruption_as_the_temp_is_made_removes_it(tmp_path, monkeypatch, make):
    # The signal lands as os.open / mkdir returns, before the name is held by anyone
    # (a signal is raised at the next bytecode): what the CI saw once in 20 SIGTERMs.
    real_open, real_mkdir = os.open, Path.mkdir

    def open_then_signal(*args, **kwargs):
        real_open(*args, **kwargs)
        raise KeyboardInterrupt

    def mkdir_then_signal(self, *args, **kwargs):
        real_mkdir(self, *args, **kwargs)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        if make == "file":
            monkeypatch.setattr(os, "open", open_then_signal)
            _io.PendingFile(tmp_path / "x.json")
        else:
            monkeypatch.setattr(Path, "mkdir", mkdir_then_signal)
            _io.atomic_folder(tmp_path / "set", _write_new)
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == [] and not _temps._PENDING


def test_remove_pending_removes_only_the_unfinished_temps(tmp_path):
    # A writer interrupted after its temp file was made but before it held on to it
    # (the file is made, its name lost to the caller): remove_pending() finds it.
    lost = _io._new_temp(tmp_path / "a.mp4")
    committed = _io.PendingFile(tmp_path / "b.json")
    committed.commit()
    aborted = _io.PendingFile(tmp_path / "c.json")
    aborted.abort()
    held = _io.PendingFile(tmp_path / "d.json")
    held.temp.unlink()  # its writer removed it already: nothing to do, no error
    folder = tmp_path / ".set.partial-00000000"
    folder.mkdir()
    (folder / "A.png").write_bytes(b"x")
    _temps._PENDING.add(folder)
    (tmp_path / ".e.json.partial-12345678.json").write_bytes(b"not ours")
    assert sorted(_temps.remove_pending()) == sorted([lost, folder])
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        ".e.json.partial-12345678.json",
        "b.json",
    ]
    assert not _temps._PENDING and _temps.remove_pending() == []


def test_remove_pending_keeps_what_it_cannot_remove(tmp_path, monkeypatch):
    # A temp that cannot be removed stays listed (no error: the run is ending anyway),
    # and the ones after it are still removed.
    stuck_file = tmp_path / ".a.mp4.partial-00000000.mp4"
    stuck_folder = tmp_path / ".b.partial-00000000"
    free = tmp_path / ".c.json.partial-00000000.json"
    stuck_file.write_bytes(b"x")
    stuck_folder.mkdir()
    free.write_bytes(b"x")
    _temps._PENDING.update({stuck_file, stuck_folder, free})
    real_unlink, real_rmdir = Path.unlink, os.rmdir

    def unlink(self, *args, **kwargs):
        if self == stuck_file:
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real_unlink(self, *args, **kwargs)

    def rmdir(path, *args, **kwargs):
        if os.fspath(path).endswith(stuck_folder.name):
            raise PermissionError(errno.EACCES, "Permission denied", os.fspath(path))
        return real_rmdir(path, *args, **kwargs)

    monkeypatch.setattr(Path, "unlink", unlink)
    monkeypatch.setattr(os, "rmdir", rmdir)
    assert _temps.remove_pending() == [free]
    assert _temps._PENDING == {stuck_file, stuck_folder}
    monkeypatch.undo()
    assert sorted(_temps.remove_pending()) == [stuck_file, stuck_folder]
    assert list(tmp_path.iterdir()) == []


def test_an_interruption_before_the_temp_folder_exists(tmp_path, monkeypatch):
    # The signal lands inside mkdir, before the folder is made: the clean-up finds
    # nothing to remove and the interruption is what the caller sees.
    def mkdir(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(Path, "mkdir", mkdir)
    with pytest.raises(KeyboardInterrupt):
        _io.atomic_folder(tmp_path / "set", _write_new)
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == [] and not _temps._PENDING


def test_an_interrupted_command_removes_its_unheld_temps(tmp_path, monkeypatch, capsys):
    # The signal between the temporary file's making and the writer holding it:
    # main() removes what is left, and says "interrupted" as always.
    import lipgl.cli.render as render

    def interrupted_write(path, frames, **kwargs):
        _io._new_temp(Path(path))
        raise KeyboardInterrupt

    monkeypatch.setattr(render, "write_video", interrupted_write)
    out = tmp_path / "out.mp4"
    args = ["render", str(DEMO / "face_a"), str(DEMO / "konnichiwa.track.json"), "-o", str(out)]
    assert main(args + ["-q"]) == 130
    assert list(tmp_path.iterdir()) == []
    assert capsys.readouterr().err.strip().endswith("lipgl: interrupted")


def test_signals_deferred_holds_a_signal_another_thread_receives():
    # With other threads alive (llvmpipe's, the encoder) a SIGINT may be delivered to
    # one of them; Python still raises it in the main thread at its next bytecode.
    # Blocking the signal in this thread alone would not hold it back.
    import signal
    import threading

    ready, go, done = threading.Event(), threading.Event(), threading.Event()

    def other():
        ready.set()
        go.wait()
        done.set()

    thread = threading.Thread(target=other)
    thread.start()
    ready.wait()
    steps = []
    # Python's own Ctrl-C handler, whatever the test runner installed (mutmut has its own)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with _signals.signals_deferred():
                signal.pthread_kill(thread.ident, signal.SIGINT)
                go.set()
                done.wait()
                for _ in range(1000):  # many bytecodes: the signal had every chance
                    steps.append(1)
                steps.append("end")
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)
    thread.join()
    assert steps[-1] == "end" and len(steps) == 1001


# --- PendingFile: commit and abort, each once -----------------------------------


def test_pending_file_commits_once(tmp_path):
    target = tmp_path / "data.bin"
    pending = _io.PendingFile(target)
    assert pending.done is False and not target.exists()
    pending.temp.write_bytes(b"new")
    assert pending.commit() == target and pending.done is True
    target.write_bytes(b"changed since")
    assert pending.commit() == target  # a second commit does nothing
    assert pending.done is True and target.read_bytes() == b"changed since"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.bin"]


def test_pending_file_abort_when_the_writer_removed_its_file(tmp_path):
    target = tmp_path / "out.mp4"
    target.write_bytes(b"old")
    pending = _io.PendingFile(target)
    pending.temp.unlink()  # a failed encoder may remove its own output
    pending.abort()
    assert pending.done is True and target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_commit_refuses_a_target_made_non_regular_meanwhile(tmp_path):
    target = tmp_path / "out.mp4"
    pending = _io.PendingFile(target, error=VideoError)
    pending.temp.write_bytes(b"new")
    os.mkfifo(target)  # made while the video was being written
    with pytest.raises(VideoError, match=r"^cannot write output '.*out\.mp4': it is a FIFO"):
        pending.commit()
    assert pending.done is True and stat.S_ISFIFO(os.lstat(target).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]


def test_atomic_write_text_is_utf8_whatever_the_locale(tmp_path):
    if sys.flags.utf8_mode:
        pytest.skip("Python's UTF-8 mode makes every locale encoding UTF-8")
    text = "こんにちは, café\n"
    old = locale.setlocale(locale.LC_CTYPE)
    try:
        try:
            locale.setlocale(locale.LC_CTYPE, "C")
        except locale.Error:
            pytest.skip("no C locale here")
        if locale.getpreferredencoding(False).lower().replace("-", "") == "utf8":
            pytest.skip("the C locale is UTF-8 here")
        _io.atomic_write_text(tmp_path / "hello.txt", text)
    finally:
        locale.setlocale(locale.LC_CTYPE, old)
    assert (tmp_path / "hello.txt").read_bytes() == text.encode("utf-8")


# --- inside: a name from a file, resolved inside its folder ---------------------


def _loops_raise() -> bool:
    """Whether Path.resolve raises on a link loop here (RuntimeError before Python 3.13)."""
    return sys.version_info < (3, 13)


@pytest.fixture
def folder(tmp_path):
    root = tmp_path / "set"
    (root / "sub").mkdir(parents=True)
    (tmp_path / "secret.png").write_bytes(b"outside")
    (root / "out.png").symlink_to(tmp_path / "secret.png")
    (root / "in.png").symlink_to("sub/a.png")
    (root / "loop.png").symlink_to("loop.png")
    return root


@pytest.mark.parametrize(
    ("name", "message"),
    [
        (5, "path must be a file name, got 5"),
        ("", "path must be a file name, got ''"),
        (None, "path must be a file name, got None"),
        ("a\x00b.png", r"path 'a\x00b.png' contains a NUL character"),
        ("/etc/passwd", "path '/etc/passwd' is absolute; paths must be relative to the folder"),
        ("C:\\x.png", r"path 'C:\\x.png' is absolute; paths must be relative to the folder"),
        ("C:x.png", "path 'C:x.png' is absolute; paths must be relative to the folder"),
        ("../x.png", "path '../x.png' leaves the folder ('..' is refused)"),
        ("..\\x.png", r"path '..\\x.png' leaves the folder ('..' is refused)"),
        ("sub\\..\\..\\x.png", r"path 'sub\\..\\..\\x.png' leaves the folder ('..' is refused)"),
    ],
)
def test_inside_refuses_a_name_that_is_not_a_relative_path_in_the_folder(folder, name, message):
    with pytest.raises(InputError) as caught:
        _io.inside(folder, name, "baseset.json")
    assert str(caught.value) == f"baseset.json: {message}"


def test_inside_refuses_links_out_of_the_folder_and_link_loops(folder):
    with pytest.raises(VideoError) as caught:
        _io.inside(folder, "out.png", "set.json", VideoError, what="image path")
    secret = folder.parent.resolve() / "secret.png"
    assert str(caught.value) == (
        f"set.json: image path 'out.png' leads outside the folder (through a link to {secret}); "
        f"keep the files inside {folder.resolve()}"
    )
    if _loops_raise():
        with pytest.raises(InputError, match=r"^f\.json: path 'loop\.png' cannot be resolved: "):
            _io.inside(folder, "loop.png", "f.json")


def test_inside_accepts_names_inside_the_folder(folder):
    for name in ["sub/a.png", "in.png", "a..b.png", "sub/./a.png", "new/x.png"]:
        assert _io.inside(folder, name, "baseset.json") == folder / name


# --- atomic_folder: a whole folder swapped in -------------------------------------

_libc = ctypes.CDLL(None, use_errno=True)


def _kernel_exchanges(where: Path) -> bool:
    """Whether renameat2(RENAME_EXCHANGE) works here (asked of the kernel, not of _io)."""
    if getattr(_libc, "renameat2", None) is None:
        return False
    a, b = where / ".probe-a", where / ".probe-b"
    a.mkdir(), b.mkdir()
    try:
        return _libc.renameat2(-100, bytes(a), -100, bytes(b), 2) == 0
    finally:
        a.rmdir(), b.rmdir()


def _old_folder(root: Path) -> dict[str, int]:
    """An existing base-set folder with the user's own files beside it; their inodes."""
    (root / "notes").mkdir(parents=True)
    (root / "A.png").write_bytes(b"old A")
    (root / "stale.png").write_bytes(b"old, not written again")
    (root / "baseset.json").write_text("old json")
    (root / "mine.txt").write_text("the user's own")
    os.utime(root / "mine.txt", (1_000_000_000, 1_000_000_000))
    (root / "notes" / "n.txt").write_text("note")
    (root / "notes" / "latest").symlink_to("n.txt")
    (root / "link.txt").symlink_to("mine.txt")
    (root / "notes-link").symlink_to("notes")
    return {"mine.txt": (root / "mine.txt").stat().st_ino}


OWN = {"mine.txt", "notes", "link.txt", "notes-link", "baseset.json"}


def _write_new(temp: Path) -> None:
    assert re.fullmatch(r"\.bases\.partial-[0-9a-f]{8}", temp.name)
    (temp / "A.png").write_bytes(b"new A")
    (temp / "baseset.json").write_text("new json")


def _check_new(root: Path) -> None:
    assert sorted(p.name for p in root.parent.iterdir()) == ["bases"]  # nothing left beside
    assert sorted(p.name for p in root.iterdir()) == sorted(OWN | {"A.png"})
    assert (root / "A.png").read_bytes() == b"new A"
    assert (root / "baseset.json").read_text() == "new json"  # written anew: not carried
    assert (root / "mine.txt").read_text() == "the user's own"
    assert (root / "mine.txt").stat().st_mtime == 1_000_000_000
    assert os.readlink(root / "link.txt") == "mine.txt"
    assert os.readlink(root / "notes-link") == "notes"
    assert os.readlink(root / "notes" / "latest") == "n.txt"
    assert (root / "notes" / "n.txt").read_text() == "note"


def test_atomic_folder_swaps_in_one_step_and_carries_the_users_files(tmp_path, monkeypatch):
    if not _kernel_exchanges(tmp_path):
        pytest.skip("no renameat2(RENAME_EXCHANGE) on this system or file system")
    monkeypatch.chdir(tmp_path)
    root = Path("bases")  # relative: the paths are taken from the working folder
    inodes = _old_folder(root)
    present = []
    real_rename = os.rename

    def watched(a, b):
        real_rename(a, b)
        present.append(root.is_dir())

    monkeypatch.setattr(os, "rename", watched)
    assert _io.atomic_folder(root, _write_new, keep=OWN.__contains__) == root
    monkeypatch.undo()
    assert all(present)  # ``bases`` was there at every moment
    _check_new(tmp_path / "bases")
    assert (tmp_path / "bases" / "mine.txt").stat().st_ino == inodes["mine.txt"]  # a hard link


def _set_errno(code: int):
    def renameat2(*args):
        ctypes.set_errno(code)
        return -1

    return renameat2


@pytest.mark.parametrize(
    "exchange",
    [None, _set_errno(errno.ENOSYS), _set_errno(errno.EINVAL), _set_errno(errno.ENOTSUP)],
    ids=["no-renameat2", "ENOSYS", "EINVAL", "ENOTSUP"],
)
def test_atomic_folder_falls_back_on_two_renames(tmp_path, monkeypatch, exchange):
    root = tmp_path / "bases"
    _old_folder(root)
    monkeypatch.setattr(_io, "_renameat2", exchange)
    renames = []
    real_rename = os.rename

    def watched(a, b):
        renames.append((Path(a).name, Path(b).name))
        real_rename(a, b)

    monkeypatch.setattr(os, "rename", watched)
    assert _io.atomic_folder(root, _write_new, keep=OWN.__contains__) == root
    monkeypatch.undo()
    _check_new(root)
    # the old folder steps aside under a hidden name, the new one takes its place
    (old, aside), (new, back) = renames
    assert (old, back) == ("bases", "bases") and re.fullmatch(r"\.bases\.old-[0-9a-f]{8}", aside)
    assert re.fullmatch(r"\.bases\.partial-[0-9a-f]{8}", new)


def test_atomic_folder_copies_what_it_cannot_link(tmp_path, monkeypatch):
    root = tmp_path / "bases"
    inodes = _old_folder(root)

    def no_links(*args, **kwargs):
        raise OSError(errno.EXDEV, "Invalid cross-device link")

    monkeypatch.setattr(os, "link", no_links)
    _io.atomic_folder(root, _write_new, keep=OWN.__contains__)
    monkeypatch.undo()
    _check_new(root)
    assert (root / "mine.txt").stat().st_ino != inodes["mine.txt"]  # a copy, mtime kept


def test_atomic_folder_swap_error_keeps_the_old_folder(tmp_path, monkeypatch):
    root = tmp_path / "bases"
    _old_folder(root)
    before = {p.name: p.read_bytes() for p in files_under(root)}
    monkeypatch.setattr(_io, "_renameat2", _set_errno(errno.EXDEV))
    with pytest.raises(OSError) as caught:
        _io.atomic_folder(root, _write_new, keep=OWN.__contains__)
    assert caught.value.errno == errno.EXDEV
    assert caught.value.strerror == os.strerror(errno.EXDEV)
    assert caught.value.filename == str(root)
    assert {p.name: p.read_bytes() for p in files_under(root)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bases"]


def test_atomic_folder_interrupted_or_impossible(tmp_path):
    root = tmp_path / "bases"
    _old_folder(root)
    before = {p.name: p.read_bytes() for p in files_under(root)}

    def gone(temp: Path) -> None:  # the writer removed its folder before failing:
        shutil.rmtree(temp)  # the clean-up must not hide the writer's error
        raise RuntimeError("the writer broke")

    with pytest.raises(RuntimeError, match="the writer broke"):
        _io.atomic_folder(root, gone)
    assert {p.name: p.read_bytes() for p in files_under(root)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bases"]
    missing = tmp_path / "missing" / "bases"
    with pytest.raises(InputError) as caught:
        _io.atomic_folder(missing, _write_new)
    assert str(caught.value) == f"cannot write {str(missing)!r}: No such file or directory"


# --- reading: only regular files, of a sane size ---------------------------------


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_text_inputs_that_would_block_or_never_end_are_refused(tmp_path, kind, capsys):
    """A FIFO as a track, cue file or viseme map blocked for ever; /dev/zero as a track
    read until memory ran out. Each is refused at once, naming what it is."""
    if kind == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)
        what = "a FIFO (named pipe)"
    elif kind == "device":
        path, what = Path("/dev/zero"), "a character device"
    else:
        path, what = tmp_path, "a folder"
    refused = rf"^it is {re.escape(what)}, not a regular file$"
    with pytest.raises(_io.UnreadableInput, match=refused):
        _io.read_text_file(path)
    from lipgl.errors import TrackError
    from lipgl.speech import SpeechError
    from lipgl.speech.cues import read_cues
    from lipgl.speech.visemes import load_map

    with pytest.raises(TrackError, match=rf"cannot read it as JSON \(it is {re.escape(what)},"):
        Track.load(path)
    with pytest.raises(SpeechError, match=rf"cannot read it \(it is {re.escape(what)},"):
        read_cues(path)
    with pytest.raises(SpeechError, match=rf"cannot read it as JSON \(it is {re.escape(what)},"):
        load_map(path)
    args = ["render", str(DEMO / "face_a"), str(path), "-o", str(tmp_path / "o.mp4")]
    assert main(args) == 1
    said = "is a folder; give a file" if kind == "folder" else f"it is {what}, not a regular file"
    assert said in capsys.readouterr().err


def test_text_inputs_are_read_in_the_encoding_asked(tmp_path):
    path = tmp_path / "bom.txt"
    path.write_bytes("\ufeffcafé".encode("utf-8"))
    assert _io.read_text_file(path, encoding="utf-8-sig") == "café"  # the BOM dropped
    assert _io.read_text_file(path) == "\ufeffcafé"
    path.write_bytes("café".encode("latin-1"))
    assert _io.read_text_file(path, encoding="latin-1") == "café"
    with pytest.raises(FileNotFoundError):
        _io.read_text_file(tmp_path / "missing.txt")


def test_a_text_input_past_the_limit_is_refused_unread(tmp_path, monkeypatch):
    path = tmp_path / "big.json"
    path.write_text("{}" + " " * 100)
    monkeypatch.setattr(_io, "MAX_TEXT_BYTES", 101)
    with pytest.raises(_io.UnreadableInput) as caught:
        _io.read_text_file(path)
    assert str(caught.value) == "it holds 102 bytes, more than the 101 lipgl reads as a text input"
    monkeypatch.setattr(_io, "MAX_TEXT_BYTES", 102)
    assert _io.read_text_file(path) == "{}" + " " * 100  # at the limit: read


_KILLED_RUN = """
import os, signal, sys
from lipgl import _io, _signals, _temps
with _temps.work_folder(sys.argv[1]) as work:
    (work / "speech.wav").write_bytes(b"RIFF")
    print(work, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_killed_runs_work_folder_is_removed_by_the_next_run(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(_temps.tempfile, "tempdir", None)  # read TMPDIR again
    code = [sys.executable, "-c", _KILLED_RUN, "lipgl-speak-"]
    killed = subprocess.run(code, capture_output=True, text=True, env=os.environ)
    assert killed.returncode == -signal.SIGKILL
    left = Path(killed.stdout.strip())
    assert left.parent == tmp_path and (left / "speech.wav").is_file()
    unmarked = tmp_path / "lipgl-speak-user"  # not made by work_folder: not judged
    unmarked.mkdir()
    with pytest.warns(LipglWarning, match="removed the temporary files of an earlier") as told:
        with _temps.work_folder("lipgl-speak-") as mine:
            assert not left.exists() and mine.is_dir()
            with _temps.work_folder("lipgl-speak-") as second:  # a run beside it keeps it
                assert mine.is_dir() and second != mine
    assert str(left) in str(told[0].message) and len(told) == 1
    assert sorted(tmp_path.iterdir()) == [unmarked]


def test_a_full_disk_names_the_output_not_the_temporary(tmp_path, file_size_limit):
    out = tmp_path / "e.json"
    out.write_text("old")
    file_size_limit(10)
    with pytest.raises(_io.UnwritableOutput) as caught:
        _io.atomic_write_text(out, "x" * 100)
    file_size_limit(resource.RLIM_INFINITY)
    assert str(caught.value) == f"cannot write {str(out)!r}: File too large"
    assert isinstance(caught.value, OSError) and caught.value.filename is None
    assert out.read_text() == "old" and sorted(tmp_path.iterdir()) == [out]


def test_all_or_none_writes_both_outputs_or_neither(tmp_path, file_size_limit):
    first, second = tmp_path / "a.json", tmp_path / "b.png"
    with _io.all_or_none():
        _io.atomic_write_text(first, "small")
        assert not first.exists()  # the renames wait for the block's end
        _io.atomic_write_text(second, "fits")
    assert (first.read_text(), second.read_text()) == ("small", "fits")
    file_size_limit(100)
    with pytest.raises(_io.UnwritableOutput, match=r"b\.png'"):
        with _io.all_or_none():
            _io.atomic_write_text(first, "new")
            _io.atomic_write_text(second, "x" * 1000)  # the disk fills here
    file_size_limit(resource.RLIM_INFINITY)
    assert (first.read_text(), second.read_text()) == ("small", "fits")  # neither replaced
    assert sorted(tmp_path.iterdir()) == [first, second]
