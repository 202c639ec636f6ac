"""Interrupted saves leave the old output or the new one, never a mix, and no temporary files.

A child process saves (or renders) while the test sends SIGINT or SIGTERM at a
random moment; afterwards the output must be exactly the previous one or
exactly the new one, and nothing hidden may be left beside it. The child
handles SIGTERM as the ``lipgl`` command does (an exit that runs the cleanup).
"""

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from lipgl.model.baseset import BaseSet
from lipgl.testing import tiny_baseset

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


def _interrupt(script: str, args: list[str], delay: float, sig: int) -> int:
    child = subprocess.Popen(
        [sys.executable, "-c", script, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert child.stdout.readline().strip() == "go"
    time.sleep(delay)
    child.send_signal(sig)
    child.wait(timeout=60)
    return child.returncode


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
