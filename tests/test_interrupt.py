"""Interrupted saves leave the old output or the new one, never a mix, and no temporary files.

A child process saves (or renders) while the test sends SIGINT or SIGTERM at a
random moment; afterwards the output must be exactly the previous one or
exactly the new one, and nothing hidden may be left beside it. The base-set
child handles SIGTERM as the ``lipgl`` command does (an exit that runs the
clean-up); the render child is the command's own entry point, exit 130 or 143.
"""

import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from lipgl.demo import demo_dir
from lipgl.model.baseset import BaseSet
from lipgl.testing import tiny_baseset
from lipgl.video import probe, write_video

RUNS = int(os.environ.get("LIPGL_INTERRUPT_RUNS", "20"))

_SAVE = textwrap.dedent(
    """
    import signal, sys
    from lipgl.testing import tiny_baseset
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    new = tiny_baseset(m=12, size=(256, 256), seed=1)
    print("go", flush=True)
    new.save(sys.argv[1], overwrite=True)
    print("saved", flush=True)
    """
)


def _interrupt(script: str, args: list[str], delay: float, sig: int) -> tuple[int, str]:
    """(exit status, the end of stderr) of a child signalled ``delay`` s after "go".

    The child runs with faulthandler on, so a crash leaves its Python stack in the
    message of the assertion that catches the exit status.
    """
    with tempfile.TemporaryFile("w+") as err:
        child = subprocess.Popen(
            [sys.executable, "-X", "faulthandler", "-c", script, *args],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
        assert child.stdout.readline().strip() == "go"
        time.sleep(delay)
        child.send_signal(sig)
        child.wait(timeout=60)
        child.stdout.close()
        err.seek(0)
        return child.returncode, err.read()[-3000:]


def _strays(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_baseset_save_is_old_or_new(tmp_path, sig):
    old = tiny_baseset(m=12, size=(256, 256), seed=0)
    new = tiny_baseset(m=12, size=(256, 256), seed=1)
    rng = random.Random(sig)
    outcomes = {"old": 0, "new": 0}
    for run in range(RUNS):
        folder = tmp_path / f"run{run}" / "set"
        folder.parent.mkdir()
        old.save(folder)
        (folder / "notes.txt").write_text("the user's own file")
        _interrupt(_SAVE, [str(folder)], rng.uniform(0.0, 0.9), sig)
        loaded = BaseSet.load(folder)
        if loaded == old:
            outcomes["old"] += 1
        else:
            assert loaded == new, f"run {run}: a mix of the old and the new base set"
            outcomes["new"] += 1
        names = sorted(p.name for p in folder.iterdir())
        assert names == sorted(
            [f"{label}.png" for label in old.labels] + ["baseset.json", "notes.txt"]
        )
        assert (folder / "notes.txt").read_text() == "the user's own file"
        assert _strays(folder.parent) == [] and _strays(folder) == [], f"run {run}"
    # the random moments must have caught the save on both sides at least once
    assert outcomes["old"] > 0 and outcomes["new"] > 0, outcomes


# ``lipgl render`` itself, as the console script runs it (run(): main(), then the
# exit): main() installs the SIGTERM handler, so the child only says when the
# imports are done (the start-up before main() is not the command's).
_RENDER = textwrap.dedent(
    """
    from lipgl.cli.main import run
    print("go", flush=True)
    run()
    """
)

_RENDER_FRAMES = 40


def _render_args(tmp_path: Path, out: Path) -> list[str]:
    data = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"][:_RENDER_FRAMES]
    track = tmp_path / "short.track.json"
    track.write_text(json.dumps(data))
    face = str(demo_dir() / "face_a")
    return ["render", face, str(track), "-o", str(out), "--preset", "ultrafast", "-q"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_lipgl_render_is_old_or_new(tmp_path, sig):
    folder = tmp_path / "out"
    folder.mkdir()
    out = folder / "out.mp4"
    args = _render_args(tmp_path, out)
    # One whole run: the time it takes sets the range of the random moments.
    child = subprocess.Popen(
        [sys.executable, "-c", _RENDER, *args], stdout=subprocess.PIPE, text=True
    )
    assert child.stdout.readline().strip() == "go"
    started = time.monotonic()
    assert child.wait(timeout=120) == 0
    work = time.monotonic() - started
    child.stdout.close()
    assert probe(out)["frames"] == _RENDER_FRAMES
    write_video(out, (np.full((32, 32, 3), 7, np.uint8) for _ in range(3)), fps=25)
    previous = out.read_bytes()  # the previous output: 3 grey frames
    code = 130 if sig == signal.SIGINT else 143
    rng = random.Random(int(sig) + 7)
    outcomes = {"old": 0, "new": 0}
    for run in range(RUNS):
        if out.read_bytes() != previous:
            out.write_bytes(previous)
        rc, err = _interrupt(_RENDER, args, rng.uniform(0.005, 1.2 * work), sig)
        if out.read_bytes() == previous:
            outcomes["old"] += 1
            assert rc == code, f"run {run}: interrupted, yet exit status {rc}; stderr:\n{err}"
        else:
            outcomes["new"] += 1
            # complete; a signal after the commit may still give 130/143 (or end the
            # interpreter after main() returned)
            assert probe(out)["frames"] == _RENDER_FRAMES, f"run {run}: a partial video"
            assert rc in (0, code, -sig), f"run {run}: exit status {rc}; stderr:\n{err}"
        assert _strays(folder) == [], f"run {run}"
    assert outcomes["old"] > 0, outcomes


def test_the_shader_compile_holds_signals_back(monkeypatch):
    """A signal landing in Mesa's shader compile crashed the process (SIGSEGV inside
    ctx.program): the Renderer builds its GL objects with SIGINT and SIGTERM blocked,
    and unblocks them after. Measured by experiments/interrupt_stress.py with this
    file's render child, SIGINT 5-200 ms after start (350 runs) and 50-120 ms (500
    runs): 5 crashes in those 850 runs before, none in 850 after."""
    from lipgl.gl.renderer import Renderer

    build = Renderer._build
    seen = []

    def watched(self, *args):
        seen.append(signal.pthread_sigmask(signal.SIG_BLOCK, []))
        return build(self, *args)

    monkeypatch.setattr(Renderer, "_build", watched)
    with Renderer(tiny_baseset(m=3, size=(64, 64))):
        after = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    assert {signal.SIGINT, signal.SIGTERM} <= seen[0]
    assert signal.SIGINT not in after and signal.SIGTERM not in after


def _wait_for_handler(pid: int, sig: int, limit: float = 30.0) -> None:
    """Wait until process ``pid`` catches ``sig`` (Linux: its /proc status's SigCgt mask)."""
    bit = 1 << (int(sig) - 1)
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        status = Path(f"/proc/{pid}/status").read_text()
        caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
        if int(caught.split()[1], 16) & bit:
            return
        time.sleep(0.002)
    raise AssertionError(f"process {pid} never caught signal {sig}")


#: Interruptions during the start-up of each signal (the imports take about 2 s here).
EARLY_RUNS = int(os.environ.get("LIPGL_EARLY_RUNS", "8"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interruption_during_start_up_says_one_line(tmp_path, sig):
    """The console script installs its handlers before the commands' imports: a Ctrl-C or
    SIGTERM in the first seconds exits 130/143 with one line, no traceback (a Ctrl-C used
    to print one from inside scipy's or PyAV's import, a SIGTERM to kill silently)."""
    program = Path(sys.executable).with_name("lipgl")
    out = tmp_path / "out.mp4"
    # A render far longer than the start-up (400 frames, several seconds here): every
    # signal lands while the command runs, none after it ended.
    data = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"] * 8
    track = tmp_path / "long.track.json"
    track.write_text(json.dumps(data))
    face = str(demo_dir() / "face_a")
    args = [str(program), "render", face, str(track), "-o", str(out), "--preset", "ultrafast"]
    args.append("-q")
    code, word = (130, "interrupted") if sig == signal.SIGINT else (143, "terminated")
    rng = random.Random(int(sig) + 11)
    for run in range(EARLY_RUNS):
        child = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # From the moment lipgl's handlers are in place (its first step; before it, the
        # interpreter's own start-up, which no program controls), at a random moment of
        # the next 2.3 s: the commands' imports take about 2 s here.
        _wait_for_handler(child.pid, signal.SIGTERM)
        time.sleep(rng.uniform(0.0, 2.3))
        child.send_signal(sig)
        stdout, stderr = child.communicate(timeout=60)
        assert child.returncode == code, f"run {run}: exit {child.returncode}; stderr:\n{stderr}"
        assert stderr == f"lipgl: {word}\n", f"run {run}: stderr:\n{stderr}"
        assert not out.exists() and _strays(tmp_path) == [], f"run {run}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.track.json"]
