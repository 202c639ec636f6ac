"""The ``lipgl`` program's first steps: signal handlers before the commands' imports.

Importing the commands takes about 2 s (numpy, scipy, Pillow, PyAV, moderngl). The
console script starts here, with the standard library only, and installs its
handlers first: a Ctrl-C or SIGTERM during the imports ends the program with one
line and exit status 130 or 143, as it does later (:func:`lipgl.cli.main.run`),
not with a traceback from inside an import or a silent death by the signal.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

__all__ = ["run"]


class _Terminated(BaseException):
    """A SIGTERM during the imports (a BaseException, like KeyboardInterrupt)."""


def _on_sigterm(signum: int, frame: object) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the exit below is quick
    raise _Terminated


def _quit(code: int, word: str) -> None:
    """End at once with one line: nothing was started yet, nothing is to be cleaned up."""
    try:
        print(f"lipgl: {word}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # a closed pipe: nothing left to say
        pass
    os._exit(code)


def run() -> None:
    """The ``lipgl`` program (console script, ``python -m lipgl``): imports, then the command."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        # imported here, after the handlers (importlib: the name is the program's to start)
        commands = importlib.import_module("lipgl.cli.main")
    except KeyboardInterrupt:
        _quit(130, "interrupted")
    except _Terminated:
        _quit(143, "terminated")
    commands.run()  # main() installs the command's own SIGTERM handler first thing
