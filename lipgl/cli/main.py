"""The ``lipgl`` command: a thin layer over the public API.

Every command maps onto library calls a Python user can make directly (named in
each command's help). Exit codes: 0 on success, 2 on a usage error (argparse),
1 on any other error, reported as one line without a traceback unless
``--debug`` is given; 130 on SIGINT (Ctrl-C) and 143 on SIGTERM, after the
temporary files are removed (the previous output is left as it was).
``--quiet`` and ``--debug`` go before or after the command.

No output may replace an input of the same run, a file inside an input base
set, or anything that is not a regular file (``/dev/null``, a FIFO, a folder):
each command checks its outputs before any work (:func:`lipgl._io.check_output`).

The library's messages name Python parameters ("pass overwrite=True"); the
one-line error names the command's flags instead ("pass --overwrite"), through
the table :data:`_PARAMETER_FLAGS`, read off the commands' parsers.

Each command is a module of :mod:`lipgl.cli` that adds its own subparser
(``add_<name>_command``); :func:`build_parser` only calls them in turn.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import textwrap
import threading
import warnings
from collections.abc import Sequence

from lipgl import __version__
from lipgl._signals import signals_deferred
from lipgl._temps import remove_pending
from lipgl.cli import app, bases, batch, demo, dub, pca, render, show, speak, track, transfer
from lipgl.cli import eval as evaluation
from lipgl.errors import InputError, LipglError, LipglWarning

__all__ = ["main", "run", "build_parser", "EXAMPLES"]

#: the examples of ``lipgl --help``
EXAMPLES = {
    "demo": demo.EXAMPLE,
    "render": render.EXAMPLE,
    "pca": pca.EXAMPLE,
    "track": track.EXAMPLE,
    "bases": bases.EXAMPLE,
    "eval": evaluation.EXAMPLE,
    "transfer": transfer.EXAMPLE,
    "batch": batch.EXAMPLE,
    "dub": dub.EXAMPLE,
    "app": app.EXAMPLE,
    **speak.EXAMPLES,
}

#: each command module adds its own subcommand(s), in the order ``lipgl --help`` lists them
_ADD_COMMANDS = (
    demo.add_demo_command,
    render.add_render_command,
    pca.add_pca_command,
    track.add_track_command,
    bases.add_bases_command,
    evaluation.add_eval_command,
    transfer.add_transfer_command,
    batch.add_batch_command,
    dub.add_dub_command,
    show.add_show_command,
    speak.add_speech_commands,
    app.add_app_command,
)


# --- parser ----------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """``lipgl``'s parser: the program's own options, then every command's subparser."""
    parser = argparse.ArgumentParser(
        prog="lipgl",
        description="Talking-face synthesis from several real views "
        "(Gao, Mukaigawa, Ohta), rendered in one headless OpenGL pass.",
        epilog="example:\n  " + "\n  ".join(EXAMPLES.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"lipgl {__version__}")
    # --quiet and --debug are accepted before the command and after it. The
    # command's copies default to SUPPRESS, so that an option given before the
    # command is not reset to False by the subparser's default.
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar or notes")
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        default=argparse.SUPPRESS,
        help="no progress bar or notes",
    )
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show a traceback on errors",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add_command in _ADD_COMMANDS:
        add_command(sub, [common])
    return parser


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt so that clean-up runs.

    A BaseException, not an Exception: no ``except Exception`` on the way may
    swallow it, and every ``finally`` and ``except BaseException`` (the atomic
    writers' abort, the video encoder's stop) runs as for Ctrl-C.
    """


def _on_sigterm(signum: int, frame: object) -> None:
    # Once: a second SIGTERM during the clean-up must not cut it short.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise _Terminated


# Positional arguments that name files; the others are shown as --flags.
_POSITIONALS = frozenset({"baseset", "track", "video", "clip", "speech"})


def _refuse_nul(args: argparse.Namespace) -> None:
    """A NUL byte cannot be in a file name: say so for the argument, in one line."""
    for dest, given in vars(args).items():
        for value in given if isinstance(given, list) else [given]:  # nargs="+": a list
            if isinstance(value, str) and "\x00" in value:
                name = dest if dest in _POSITIONALS else "--" + dest.replace("_", "-")
                raise InputError(f"{name} {value!r} contains a NUL character; no file name can")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``lipgl`` command; returns the exit code.

    SIGTERM is handled like SIGINT while the command runs: the temporary files are
    removed, the previous output stays, and the exit code is 143 (130 for SIGINT).
    """
    # First thing, before the parser: a SIGTERM at any moment after this runs the clean-up.
    in_main_thread = threading.current_thread() is threading.main_thread()
    old_handler = signal.signal(signal.SIGTERM, _on_sigterm) if in_main_thread else None
    try:
        try:
            code = _main(argv)
        except _Terminated:
            print("lipgl: terminated", file=sys.stderr)
            code = 143
        except KeyboardInterrupt:  # during start-up, before the command's own handler
            print("lipgl: interrupted", file=sys.stderr)
            code = 130
        if code in (130, 143):
            # A signal that landed between a temporary file's making and the moment its
            # writer held on to it left the file to nobody: remove it. A second Ctrl-C
            # waits until this is done, and then changes nothing.
            try:
                with signals_deferred():
                    remove_pending()
            except (KeyboardInterrupt, _Terminated):
                pass
        return code
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, old_handler)


def run() -> None:
    """The ``lipgl`` program (console script, ``python -m lipgl.cli``): :func:`main`, then exit.

    After an interruption (exit 130 or 143) the clean-up has already run inside
    :func:`main`: the temporary files are gone and the previous outputs intact.
    The process then ends at once (``os._exit``): nothing is left to do, and the
    interpreter's teardown of the native libraries (Mesa's llvmpipe threads, EGL,
    FFmpeg) after a signal gains nothing. The rare SIGSEGV an interrupted
    ``lipgl render`` used to end with was the signal landing in Mesa's shader
    compile, which :class:`~lipgl.gl.renderer.Renderer` now holds signals back from.
    """
    code = main()
    if code in (130, 143):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing left to say
                pass
        os._exit(code)
    sys.exit(code)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", LipglWarning)
            _refuse_nul(args)
            args.func(args)
        # lipgl's warnings become one "note:" line each, after the command's output,
        # in the CLI's terms like the errors.
        said = set()
        for warning in caught:
            if issubclass(warning.category, LipglWarning):
                note = _cli_terms(str(warning.message), args.command)
                if note not in said:
                    said.add(note)
                    print(f"note: {note}", file=sys.stderr)
            else:
                warnings.showwarning(
                    warning.message, warning.category, warning.filename, warning.lineno
                )
    except KeyboardInterrupt:
        print("lipgl: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one line for every failure; --debug for the traceback
        if args.debug:
            raise
        print(f"lipgl {args.command}: error: {_one_line(exc, args.command)}", file=sys.stderr)
        return 1
    return 0


#: library parameter -> the dest of the flag that sets it, where the two names differ
_PARAMETER_ALIASES = {"mapping": "map", "fmt": "format", "fit_indices": "fit_points"}

#: the flags whose values are true or false: "x=True" reads "--x", "x=False" "without --x"
_SWITCHES = (argparse._StoreTrueAction, argparse.BooleanOptionalAction)


def _parameter_flags(
    parser: argparse.ArgumentParser,
) -> tuple[tuple[str, str, bool, frozenset[str]], ...]:
    """The table that names library parameters as flags, read off ``parser``'s commands.

    Returns
    -------
    tuple of (parameter, flag, boolean, commands)
        The Python parameter named in a library message (a flag's dest, or its
        ``_PARAMETER_ALIASES`` name), the command's long flag that sets it, whether
        the flag is a switch (store_true, ``--x/--no-x``), and the commands whose
        flag it is. Hidden flags (help SUPPRESS, such as dub's refused --fps) are
        left out; so are store_false flags (none today), for which ``x=False``
        would be the flag given and the translation the other way round.
    """
    names = {dest: name for name, dest in _PARAMETER_ALIASES.items()}
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    rows: dict[tuple[str, str, bool], set[str]] = {}
    for command, command_parser in sub.choices.items():
        for action in command_parser._actions:
            long_flags = [o for o in action.option_strings if o.startswith("--")]
            if (
                not long_flags
                or action.help == argparse.SUPPRESS
                or isinstance(action, (argparse._HelpAction, argparse._StoreFalseAction))
            ):
                continue
            name = names.get(action.dest, action.dest)
            row = (name, long_flags[0], isinstance(action, _SWITCHES))
            rows.setdefault(row, set()).add(command)
    return tuple((*row, frozenset(commands)) for row, commands in rows.items())


# A parameter's value as a message shows it: quoted, or up to the next space/punctuation.
_VALUE = r"""(?:'([^']*)'|"([^"]*)"|([^\s,;:()'"]+))?"""


def _cli_terms(text: str, command: str) -> str:
    """Rewrite the Python parameters named in ``text`` as ``command``'s flags."""
    for name, flag, boolean, commands in _PARAMETER_FLAGS:
        if command not in commands:
            continue
        if boolean:
            # "align=True (--align)": a message that already names the flag says it once.
            text = re.sub(rf"\b{name}=True\b(?:\s*\({re.escape(flag)}\))?", flag, text)
            text = re.sub(rf"\b{name}=False\b", f"without {flag}", text)
        else:

            def valued(match: re.Match[str], flag: str = flag) -> str:
                value = next((g for g in match.groups() if g is not None), "")
                return f"{flag} {value}" if value else flag

            text = re.sub(rf"\b{name}={_VALUE}", valued, text)
    return text


# Python parameter named in a library message -> the CLI flag that sets it, for the
# commands that have that flag (see _parameter_flags). A boolean reads "overwrite=True"
# -> "--overwrite"; a valued one reads "method='joint'" -> "--method joint" and a bare
# "k=" -> "--k".
_PARAMETER_FLAGS = _parameter_flags(build_parser())


def _one_line(exc: BaseException, command: str = "") -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        # "B/baseset.json: Permission denied" rather than "[Errno 13] Permission denied: ..."
        text = f"{exc.filename}: {exc.strerror}"
    if isinstance(exc, LipglError):
        text = _cli_terms(text, command)
    if not isinstance(exc, (LipglError, OSError)):
        text = f"{type(exc).__name__}: {text} (an internal error; rerun with --debug)"
    return textwrap.shorten(text, width=400, placeholder=" ...")


if __name__ == "__main__":
    sys.exit(main())
