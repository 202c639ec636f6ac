"""``--json FILE``: the figures a command prints, also as JSON, for scripts.

Every command that reports figures takes ``--json FILE`` (eval and transfer
their scores; pca its table; track, bases, speak, dub and batch what they made).
The file is checked before any work, like every output, and written atomically
once the command has succeeded.

Also what every command reports besides: its lines of what it did, unless
``--quiet`` (:func:`say`), and two outputs that are one file (:func:`same_path`).
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lipgl._io import atomic_write_text, check_output
from lipgl.errors import InputError

__all__ = [
    "add_json_option",
    "default_output",
    "json_output",
    "same_path",
    "say",
    "writable_output",
    "write_report",
]


def writable_output(
    path: str | Path,
    inputs: Sequence[str | None] = (),
    input_folders: Sequence[str | None] = (),
    what: str = "output",
) -> Path:
    """Refuse, before any work, an output that cannot be written or would replace an input.

    The folder must exist and be writable; the path must not be a folder or other
    non-regular file, one of ``inputs``, or inside one of ``input_folders``.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a folder; give a file name")
    if not folder.is_dir():
        raise InputError(f"{what} {str(path)!r}: the folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{what} {str(path)!r}: the folder {str(folder)!r} is not writable")
    return check_output(path, inputs, input_folders, what=what)


def add_json_option(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--json FILE`` (``what``: what the file holds, for --help)."""
    parser.add_argument("--json", metavar="FILE", help=f"also write {what} as JSON")


def json_output(
    args: argparse.Namespace,
    inputs: Sequence[str | os.PathLike | None] = (),
    input_folders: Sequence[str | os.PathLike | None] = (),
    outputs: Sequence[str | os.PathLike | None] = (),
) -> Path | None:
    """``--json``'s file, checked against the inputs and the command's other outputs."""
    if not getattr(args, "json", None):
        return None
    path = writable_output(
        args.json,
        [os.fspath(p) if p is not None else None for p in inputs],
        [os.fspath(p) if p is not None else None for p in input_folders],
        what="--json",
    )
    for other in outputs:
        if other is not None and Path(other).resolve() == path.resolve():
            raise InputError(f"--json {args.json!r} is the command's other output; give two names")
    return path


def write_report(path: Path | None, doc: dict[str, Any], args: argparse.Namespace) -> None:
    """Write ``doc`` to ``path`` (``--json``; None: not asked) and say so unless --quiet."""
    if path is None:
        return
    atomic_write_text(path, json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    if not getattr(args, "quiet", False):
        print(f"wrote {path}")


def default_output(given: str | None, default: str) -> str:
    """``-o`` as given, else ``default`` in the current folder, which must not exist yet.

    A name the user did not type never replaces a file: the second run without
    ``-o`` is refused rather than losing the first one's output.
    """
    if given is not None:
        return given
    if os.path.lexists(default):
        raise InputError(
            f"{default} (the default output) exists already: name the output with -o, or "
            "remove it first"
        )
    return default


def say(args: argparse.Namespace, text: str) -> None:
    """Print a line of what a command did, unless ``--quiet``."""
    if not args.quiet:
        print(text)


def same_path(a: str | Path, b: str | Path) -> bool:
    """True when two outputs name one file (symbolic links followed)."""
    return Path(a).resolve() == Path(b).resolve()
