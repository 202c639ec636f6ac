"""Parsers of the CLI's option values (``--at``, ``--fit-points``, ``--k``, ``--size``)."""

from __future__ import annotations

import argparse
import math
import os
import re

from lipgl._checks import check_fps, check_power, check_video_size
from lipgl.errors import InputError
from lipgl.realface import landmarks as lm

__all__ = [
    "fps_value",
    "input_file",
    "int_list",
    "k_value",
    "origin_value",
    "parse_at",
    "parse_points",
    "power_value",
    "size_value",
    "whole_number",
]

_AT_ITEM = re.compile(r"^([^=,\s]+)=([0-9]*\.?[0-9]+)s?$")


def parse_at(text: str) -> dict[str, float]:
    """Parse ``"A=1.04s,I=2.0s"`` into ``{"A": 1.04, "I": 2.0}`` (label -> seconds).

    The unit suffix ``s`` is optional; labels must be unique.

    Raises
    ------
    InputError
        An item is not ``LABEL=SECONDS``, or a label repeats.
    """
    out: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip().replace(" ", "")
        if not item:
            continue
        match = _AT_ITEM.match(item)
        if match is None:
            raise InputError(
                f"cannot read {item!r} in --at {text!r}: write LABEL=SECONDS, e.g. A=1.04s,I=2.0s"
            )
        label, seconds = match.group(1), float(match.group(2))
        if label in out:
            raise InputError(f"label {label!r} appears twice in --at {text!r}")
        out[label] = seconds
    if not out:
        raise InputError(f"--at {text!r} names no frames: write LABEL=SECONDS, e.g. A=1.04s")
    return out


def parse_points(text: str) -> tuple[int, ...]:
    """Parse ``--fit-points``: scheme group names and/or point indices, comma separated.

    ``"MOUTH"``, ``"OUTER_LIP,JAW"``, ``"0,3,6,9"`` or a mix; groups are those of
    :data:`lipgl.realface.landmarks.SCHEME` (OUTER_LIP, INNER_LIP, MOUTH, JAW, NOSE, EYES,
    STABLE, EYE_OUTER). Returns the unique indices in the order given.
    """
    out: list[int] = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        if item.upper() in lm.SCHEME.groups:
            out.extend(lm.SCHEME.groups[item.upper()])
        elif item.isdigit() and int(item) < lm.SCHEME.n:
            out.append(int(item))
        else:
            raise InputError(
                f"cannot read {item!r} in --fit-points {text!r}: give point indices "
                f"0..{lm.SCHEME.n - 1} or groups {', '.join(lm.SCHEME.groups)}"
            )
    if not out:
        raise InputError(f"--fit-points {text!r} names no points")
    return tuple(dict.fromkeys(out))


def k_value(text: str) -> int | float:
    """``--k``: an int (number of components) or a variance fraction in (0, 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--k must be a number, not {text!r}") from None
    if value.is_integer() and value >= 1:
        return int(value)
    if 0 < value < 1:
        return value
    raise argparse.ArgumentTypeError(
        f"--k must be a whole number of components >= 1 or a variance fraction in (0, 1), "
        f"not {text!r}"
    )


def size_value(text: str) -> tuple[int, int]:
    """``--size``: ``WxH`` in pixels."""
    parts = text.lower().split("x")
    if len(parts) == 2 and all(p.isdigit() and int(p) > 0 for p in parts):
        width, height = int(parts[0]), int(parts[1])
        try:
            check_video_size(width, height, what="--size")
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return width, height
    raise argparse.ArgumentTypeError(f"--size must look like 640x480, not {text!r}")


def whole_number(text: str) -> int:
    """A count >= 1 (``--frames``, ``--track-every``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def input_file(path: str, what: str, must_exist: bool = False) -> str:
    """Refuse an input file that is a folder, unreadable or (``must_exist``) missing, in one
    line naming it (``what`` is its flag or argument); without ``must_exist`` the reader
    names a missing file itself."""
    if os.path.isdir(path):
        raise InputError(f"{what} {path!r} is a folder; give a file")
    if must_exist and not os.path.isfile(path):
        raise InputError(f"{what} {path!r} does not exist")
    if os.path.exists(path) and not os.access(path, os.R_OK):
        raise InputError(f"{what} {path!r} cannot be read (permission denied)")
    return path


def origin_value(text: str) -> str | tuple[float, float]:
    """``--origin``: ``centroid``, ``corner`` or ``X,Y`` in pixels."""
    if text in ("centroid", "corner"):
        return text
    parts = text.split(",")
    try:
        point = tuple(float(p) for p in parts)
    except ValueError:
        point = ()
    if len(point) == 2 and all(math.isfinite(v) for v in point):
        return point
    raise argparse.ArgumentTypeError(f"--origin must be centroid, corner or X,Y, not {text!r}")


def power_value(text: str) -> float:
    """``--power``: the library's one rule (a finite number >= 0, ``check_power``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    return check_power(value, "--power", argparse.ArgumentTypeError)


def fps_value(text: str) -> float:
    """``--fps``: frames per second within the range the library accepts (FPS_MIN..FPS_MAX)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--fps must be a number of frames per second, not {text!r}"
        ) from None
    return check_fps(value, "--fps", argparse.ArgumentTypeError)  # the library's one rule


def int_list(text: str) -> tuple[int, ...]:
    """``--exclude-frames 20,22,40``: frame indices."""
    try:
        return tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise InputError(
            f"--exclude-frames wants comma-separated frame numbers, not {text!r}"
        ) from None
