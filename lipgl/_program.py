"""The ``lipgl`` program's first steps: signal handlers before the commands' imports.

Importing the commands takes about 2 s (numpy, scipy, Pillow, PyAV, moderngl). The
console script starts here, with the standard library only, and installs its
handlers first: a Ctrl-C or SIGTERM during the imports ends the program at once with
one line and exit status 130 or 143, as it does later (:func:`lipgl.cli.main.run`),
not with a traceback from inside an import or a silent death by the signal.
"""

from __future__ import annotations

import importlib
import os
import signal

__all__ = ["run"]

#: What each signal ends the program with: the exit status and the one line, as later.
_WORDS = {
    signal.SIGINT: (130, b"lipgl: interrupted\n"),
    signal.SIGTERM: (143, b"lipgl: terminated\n"),
}


def _exit_now(signum: int, frame: object) -> None:
    """During the imports nothing is started and nothing is to be cleaned up: end here.

    No exception is raised into the import under way (a library's ``except`` could
    swallow it, a ``__del__`` print "Exception ignored"), and the line is written
    straight to the file descriptor (the stream may be in the middle of a write).
    """
    code, line = _WORDS[signum]
    try:
        os.write(2, line)
    except OSError:  # a closed pipe: nothing left to say
        pass
    os._exit(code)


def run() -> None:
    """The ``lipgl`` program (console script, ``python -m lipgl``): imports, then the command."""
    signal.signal(signal.SIGINT, _exit_now)
    signal.signal(signal.SIGTERM, _exit_now)
    # imported here, after the handlers (importlib: the name is the program's to start)
    commands = importlib.import_module("lipgl.cli.main")
    # The command's own: Ctrl-C as KeyboardInterrupt, so that its clean-up runs; main()
    # puts its SIGTERM handler in place first thing (until then this one ends it at once).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    commands.run()
