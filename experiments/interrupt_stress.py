"""How often does an interrupted ``lipgl render`` end with anything but 0 or 130/143?

From the repository root:

    .venv/bin/python experiments/interrupt_stress.py --runs 500 --delay 0.05 0.12

Runs ``tests/test_interrupt.py``'s render child (``lipgl render`` on the demo face,
40 frames) again and again, and sends SIGINT (``--signal TERM``: SIGTERM) at a
random moment ``--delay`` seconds after the child's imports are done. Each child
runs with ``-X faulthandler``, so a crash prints its Python stack. At the end the
exit statuses are counted: 0 (the signal came after the render), 130/143
(interrupted, cleaned up), minus the signal number (the signal came during the
interpreter's exit, after main() returned), -11 (SIGSEGV, a crash).

``--code DIR`` runs another checkout's lipgl (``PYTHONPATH=DIR``), so that the code
before a fix and after it can be stressed with the same random delays. Measured
(2026-12-14, the 2-core machine, previous HEAD against the signal fix of
``Renderer``): 350 runs at 0.005-0.2 s and 500 at 0.05-0.12 s gave 5 SIGSEGVs
before, all inside Mesa's shader compile (``ctx.program``), and none after.
"""

from __future__ import annotations

import argparse
import collections
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _child_signals() -> None:
    # A background job of a non-interactive shell ignores SIGINT, and Python then
    # installs no KeyboardInterrupt handler: give the child the default back.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument(
        "--delay", type=float, nargs=2, default=(0.005, 0.2), metavar=("MIN", "MAX")
    )
    parser.add_argument("--signal", choices=("INT", "TERM"), default="INT")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--code", type=Path, default=None, help="another checkout's lipgl")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(REPO / "tests"))
    import test_interrupt as t

    sig = signal.SIGINT if args.signal == "INT" else signal.SIGTERM
    env = dict(os.environ)
    if args.code is not None:
        env["PYTHONPATH"] = str(args.code.resolve())
    rng = random.Random(args.seed)
    codes = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        render = t._render_args(Path(tmp), Path(tmp) / "out.mp4")
        for run in range(args.runs):
            delay = rng.uniform(*args.delay)
            child = subprocess.Popen(
                [sys.executable, "-X", "faulthandler", "-c", t._RENDER, *render],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
                preexec_fn=_child_signals,
            )
            child.stdout.readline()  # "go": the imports are done
            time.sleep(delay)
            child.send_signal(sig)
            _, err = child.communicate(timeout=120)
            codes[child.returncode] += 1
            if child.returncode not in (0, 130, 143, -sig):
                print(f"run {run}: exit status {child.returncode} after {delay:.3f} s")
                print(err[-4000:], flush=True)
    print(dict(codes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
