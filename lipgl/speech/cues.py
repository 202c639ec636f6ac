"""Mouth-cue files: the four formats of Rhubarb Lip Sync, and a plain ``start end label`` TSV.

Animation tools read Rhubarb's outputs (its ``-f`` names are used here):

* ``tsv``: one cue per line, ``time<TAB>shape``, each lasting until the next;
  the last line marks the end with the rest shape.
* ``xml``: ``<rhubarbResult>`` with ``<metadata>`` (``soundFile``, ``duration``)
  and ``<mouthCues>`` of ``<mouthCue start= end=>SHAPE</mouthCue>``.
* ``json``: ``{"metadata": {...}, "mouthCues": [{"start", "end", "value"}]}``.
* ``dat``: Moho's switch file, ``MohoSwitch1`` then ``FRAME SHAPE`` lines
  (frames from 1, at 24 fps unless told; Rhubarb's ``--datFrameRate``), the last
  one the rest shape at the end; Preston Blair names (``MBP``, ``etc``, ...) are
  read as the letters they stand for.
* ``plain``: lipgl's own ``start end label`` TSV.

Written layouts follow Rhubarb's exporters (two decimals, its indentation).
Cues read here become :class:`~lipgl.speech.phones.Phone` items whose labels
are the file's labels (to be mapped by ``RHUBARB_MAP`` or a map file).
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from lipgl._io import atomic_write_text, read_text_file
from lipgl.speech.phones import SILENCE, Phone, SpeechError, check_phones
from lipgl.speech.visemes import DEFAULT_MAP, RHUBARB_SHAPES, rhubarb_shape, viseme_of

__all__ = [
    "CUE_FORMATS",
    "CUE_SUFFIXES",
    "DAT_FPS",
    "check_cue_labels",
    "cue_format_of",
    "format_cues",
    "phones_to_cues",
    "read_cues",
    "write_cues",
]

#: Cue formats, by Rhubarb's ``-f`` names, and lipgl's plain ``start end label`` TSV.
CUE_FORMATS = ("tsv", "xml", "json", "dat", "plain")

#: The format a written file's suffix chooses.
CUE_SUFFIXES = {".tsv": "tsv", ".txt": "tsv", ".xml": "xml", ".json": "json", ".dat": "dat"}

#: Frame rate of a Moho .dat file unless told (Rhubarb's default ``--datFrameRate``).
DAT_FPS = 24.0

#: Rhubarb's Preston Blair names of its shapes (``--datUsePrestonBlair``).
_PRESTON_BLAIR = {
    "MBP": "A", "etc": "B", "E": "C", "AI": "D", "O": "E", "U": "F", "FV": "G", "L": "H",
    "rest": "X",
}  # fmt: skip


def _check_dat_fps(fps: float) -> float:
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 1000):
        raise SpeechError(f"dat_fps must be a frame rate from 1 to 1000 fps, got {fps!r}")
    return float(fps)


def _shown(text: str) -> str:
    """A field as a message shows it: a long one cut, with its length."""
    return repr(text) if len(text) <= 24 else f"{text[:12]!r}... ({len(text)} characters)"


def read_cues(path: str | os.PathLike[str], dat_fps: float = DAT_FPS) -> tuple[list[Phone], str]:
    """Cues from a file, with its format, told by its content (any suffix).

    Parameters
    ----------
    path : path
        A cue file in one of :data:`CUE_FORMATS`.
    dat_fps : float
        The frame rate of a Moho ``.dat`` file's frame numbers.

    Returns
    -------
    cues : list of Phone
    fmt : str, one of :data:`CUE_FORMATS`

    Raises
    ------
    SpeechError
        Unreadable, a bad line or element (named), or times out of order.
    """
    path = Path(path)
    dat_fps = _check_dat_fps(dat_fps)
    try:
        text = read_text_file(path, encoding="utf-8-sig")
    except (OSError, ValueError) as exc:  # ValueError: not UTF-8, a NUL in the name
        raise SpeechError(f"cue file {path}: cannot read it ({exc})") from None
    head = text.lstrip()
    if head.startswith("{"):
        return _read_json(text, path), "json"
    if head.startswith("<"):
        return _read_xml(text, path), "xml"
    if head.split(maxsplit=1)[:1] == ["MohoSwitch1"]:
        return _read_dat(text, path, dat_fps), "dat"
    return _read_tsv(text, path)


def _seconds(value) -> float:
    """A JSON time as a float: an integer too long for one is past any speech (inf)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _read_json(text: str, path: Path) -> list[Phone]:
    try:
        doc = json.loads(text)
        items = list(doc["mouthCues"])
    except (ValueError, KeyError, TypeError, RecursionError) as exc:
        # ValueError: not JSON, or an integer of over 4300 digits; RecursionError: nesting
        raise SpeechError(f"cue file {path}: not Rhubarb JSON ({exc})") from None
    cues = []
    for number, c in enumerate(items):
        try:
            cues.append(Phone(str(c["value"]), _seconds(c["start"]), _seconds(c["end"])))
        except (ValueError, KeyError, TypeError) as exc:
            raise SpeechError(
                f"cue file {path}: not Rhubarb JSON ({exc}) in mouthCue {number}"
            ) from None
    return check_phones(cues, f"cue file {path}")


def _read_xml(text: str, path: Path) -> list[Phone]:
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise SpeechError(f"cue file {path}: not XML ({exc})") from None
    if root.tag != "rhubarbResult" or root.find("mouthCues") is None:
        raise SpeechError(
            f"cue file {path}: not Rhubarb XML (a <rhubarbResult> with <mouthCues> expected, "
            f"found <{root.tag}>)"
        )
    cues = []
    for number, cue in enumerate(root.iter("mouthCue")):
        try:
            cues.append(
                Phone((cue.text or "").strip(), float(cue.get("start")), float(cue.get("end")))
            )
        except (TypeError, ValueError):
            raise SpeechError(
                f"cue file {path}: mouthCue {number} needs start and end times in seconds, "
                f"got start={cue.get('start')!r} end={cue.get('end')!r}"
            ) from None
        if not cues[-1].label:
            raise SpeechError(f"cue file {path}: mouthCue {number} has no shape")
    return check_phones(cues, f"cue file {path}")


def _read_dat(text: str, path: Path, fps: float) -> list[Phone]:
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        fields = line.split()
        if not fields or fields == ["MohoSwitch1"] and not rows:
            continue
        if (
            len(fields) != 2
            or not (fields[0].isascii() and fields[0].isdigit())
            or not fields[0].strip("0")  # frame 0
        ):
            raise SpeechError(
                f"cue file {path}, line {number}: {line.strip()!r} is not 'FRAME SHAPE' "
                "(a frame number from 1, then a shape)"
            )
        if len(fields[0].lstrip("0")) > 15:  # past 24 h at any rate; int() reads <= 4300 digits
            raise SpeechError(
                f"cue file {path}, line {number}: frame {_shown(fields[0])} is past the 24 h "
                "of speech lipgl animates"
            )
        frame = int(fields[0])
        if rows and frame <= rows[-1][1]:
            raise SpeechError(
                f"cue file {path}, line {number}: frame {frame} does not come after frame "
                f"{rows[-1][1]} (line {rows[-1][0]})"
            )
        rows.append((number, frame, _PRESTON_BLAIR.get(fields[1], fields[1])))
    if len(rows) < 2:
        raise SpeechError(
            f"cue file {path}: a Moho switch file needs a cue and the end line, found "
            f"{len(rows)} line(s) of cues"
        )
    cues = [
        Phone(label, (frame - 1) / fps, (after - 1) / fps)
        for (_, frame, label), (_, after, _) in zip(rows, rows[1:], strict=False)
    ]
    return check_phones(cues, f"cue file {path}")


def _read_tsv(text: str, path: Path) -> tuple[list[Phone], str]:
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = line.split()
        try:
            rows.append((number, [float(f) for f in fields[:-1]], fields[-1]))
        except ValueError:
            raise SpeechError(
                f"cue file {path}, line {number}: {line.strip()!r} is not 'time label' or "
                "'start end label'"
            ) from None
        if len(fields) not in (2, 3):
            raise SpeechError(f"cue file {path}, line {number}: expected 2 or 3 columns")
        if len(fields) != len(rows[0][1]) + 1:
            raise SpeechError(
                f"cue file {path}, line {number}: {len(fields)} columns, but line {rows[0][0]} "
                f"has {len(rows[0][1]) + 1}"
            )
    if not rows:
        raise SpeechError(f"cue file {path} holds no cues")
    if len(rows[0][1]) == 2:
        cues = [Phone(label, t[0], t[1]) for _, t, label in rows]
        return check_phones(cues, f"cue file {path}"), "plain"
    cues = []
    for (number, (start,), label), (_, (end,), _) in zip(rows, rows[1:], strict=False):
        if end <= start:
            raise SpeechError(
                f"cue file {path}, line {number}: times out of order ({start:g} s, then {end:g} s)"
            )
        cues.append(Phone(label, start, end))
    if not cues:  # a single line: a cue of one frame-ish length
        _, (start,), label = rows[0]
        cues = [Phone(label, start, start + 0.04)]
    return check_phones(cues, f"cue file {path}"), "tsv"


def check_cue_labels(cues: Sequence[Phone], mapping, path: str = "cues") -> None:
    """Refuse cues whose labels the map does not know, naming them."""
    unknown = sorted({c.label for c in cues if c.label not in mapping})
    if unknown:
        raise SpeechError(
            f"{path}: unknown cue label(s) {unknown}; the map knows {sorted(mapping)}"
        )


def phones_to_cues(phones: Sequence[Phone], labels: str = "rhubarb") -> list[Phone]:
    """Phones as mouth cues: Rhubarb shapes (A-H, X) or lipgl's labels (A I U E O N).

    Phones without a lipgl target take the nearest vowel's label; neighbours with
    the same label merge into one cue.
    """
    phones = list(phones)
    if labels == "rhubarb":
        out = [Phone(rhubarb_shape(p.label), p.start, p.end) for p in phones]
    elif labels == "lipgl":
        mapped = [viseme_of(p.label, DEFAULT_MAP) for p in phones]
        vowels = [i for i, p in enumerate(phones) if mapped[i] is not None and p.label != SILENCE]
        out = []
        for i, p in enumerate(phones):
            label = mapped[i]
            if label is None:
                label = (
                    mapped[min(vowels, key=lambda j: abs(phones[j].centre - p.centre))]
                    if vowels
                    else "N"
                )
            out.append(Phone(str(label), p.start, p.end))
    else:
        raise SpeechError(f"labels must be 'rhubarb' or 'lipgl', got {labels!r}")
    merged: list[Phone] = []
    for cue in out:
        if merged and merged[-1].label == cue.label:
            merged[-1] = Phone(cue.label, merged[-1].start, cue.end)
        else:
            merged.append(cue)
    return merged


def cue_format_of(path: str | os.PathLike[str]) -> str:
    """The cue format a file name asks for by its suffix (see :data:`CUE_SUFFIXES`).

    Raises
    ------
    SpeechError
        The suffix is none of them (the format must then be named).
    """
    suffix = Path(path).suffix.lower()
    if suffix not in CUE_SUFFIXES:
        shown = f"its suffix {suffix!r}" if suffix else "it has no suffix, which"
        raise SpeechError(
            f"cannot tell the cue format of {os.fspath(path)!r}: {shown} is not one of "
            f"{' '.join(CUE_SUFFIXES)}; name the format with fmt= (one of "
            f"{', '.join(CUE_FORMATS)})"
        )
    return CUE_SUFFIXES[suffix]


def format_cues(
    cues: Sequence[Phone],
    fmt: str,
    sound_file: str | os.PathLike[str] | None = None,
    dat_fps: float = DAT_FPS,
) -> str:
    """Cues as the text of a cue file, laid out as Rhubarb writes it.

    Parameters
    ----------
    cues : sequence of Phone
        Back to back or with gaps, in order.
    fmt : str
        One of :data:`CUE_FORMATS`.
    sound_file : path, optional
        The speech the cues time, written (absolute, as Rhubarb does) into the XML
        and JSON metadata.
    dat_fps : float
        Frame rate of a ``dat`` file's frame numbers.

    Returns
    -------
    str
        The whole file, ending in a newline.
    """
    if fmt not in CUE_FORMATS:
        raise SpeechError(f"fmt must be one of {list(CUE_FORMATS)}, got {fmt!r}")
    dat_fps = _check_dat_fps(dat_fps)
    cues = check_phones(cues, "cues")
    sound = os.path.abspath(sound_file) if sound_file is not None else ""
    # Rhubarb's rest shape ends its TSV and DAT files; lipgl's labels rest at N.
    rest = "X" if all(c.label in RHUBARB_SHAPES for c in cues) else "N"
    duration = f"{cues[-1].end:.2f}"
    if fmt == "json":
        rows = ",\n".join(
            f'    {{ "start": {c.start:.2f}, "end": {c.end:.2f}, "value": {json.dumps(c.label)} }}'
            for c in cues
        )
        return (
            f'{{\n  "metadata": {{\n    "soundFile": {json.dumps(sound)},\n'
            f'    "duration": {duration}\n  }},\n  "mouthCues": [\n{rows}\n  ]\n}}\n'
        )
    if fmt == "xml":
        rows = "".join(
            f"    <mouthCue start={quoteattr(f'{c.start:.2f}')} end={quoteattr(f'{c.end:.2f}')}>"
            f"{escape(c.label)}</mouthCue>\n"
            for c in cues
        )
        return (
            '<?xml version="1.0" encoding="utf-8"?>\n<rhubarbResult>\n  <metadata>\n'
            f"    <soundFile>{escape(sound)}</soundFile>\n    <duration>{duration}</duration>\n"
            f"  </metadata>\n  <mouthCues>\n{rows}  </mouthCues>\n</rhubarbResult>\n"
        )
    if fmt == "dat":
        # As Rhubarb: frames from 1; a cue that starts on the frame of the one before
        # is dropped (a frame shows one shape), and the end is at least a frame later.
        lines, last = ["MohoSwitch1"], 0
        for cue in cues:
            frame = 1 + int(dat_fps * cue.start + 1e-9)
            if frame != last:
                lines.append(f"{frame} {cue.label}")
                last = frame
        end = 1 + int(dat_fps * cues[-1].end + 1e-9)
        lines.append(f"{max(end, last + 1)} {rest}")
        return "\n".join(lines) + "\n"
    if fmt == "plain":
        return "".join(f"{c.start:.2f}\t{c.end:.2f}\t{c.label}\n" for c in cues)
    # tsv: each cue until the next line; the last line marks the end with the rest shape
    return "".join(f"{c.start:.2f}\t{c.label}\n" for c in cues) + f"{duration}\t{rest}\n"


def write_cues(
    path: str | os.PathLike[str],
    cues: Sequence[Phone],
    fmt: str | None = None,
    sound_file: str | os.PathLike[str] | None = None,
    dat_fps: float = DAT_FPS,
) -> Path:
    """Write a cue file (atomically) in the format of ``fmt`` or else of its suffix.

    Parameters
    ----------
    path : path
        ``.tsv`` or ``.txt`` (Rhubarb TSV), ``.xml``, ``.json`` or ``.dat``; any name
        when ``fmt`` is given.
    cues, sound_file, dat_fps
        As for :func:`format_cues`.
    fmt : str, optional
        One of :data:`CUE_FORMATS`; by default the suffix's (:func:`cue_format_of`).

    Returns
    -------
    Path
        ``path``.
    """
    text = format_cues(cues, fmt or cue_format_of(path), sound_file=sound_file, dat_fps=dat_fps)
    return atomic_write_text(path, text)
