"""The batch manifest: one job per line of a JSON Lines file, checked whole before any work.

A line is a JSON object::

    {"id": "anna-s1", "bases": "faces/anna", "track": "tracks/s1.track.json",
     "output": "anna/s1.mp4", "options": {"method": "joint", "preset": "veryfast"}}

- ``bases`` (required): a base-set folder (or its ``baseset.json``).
- exactly one driver (:data:`DRIVERS`): ``track`` (a track file, as ``lipgl render``),
  ``text`` (+ ``lang``: ``"en"`` or ``"ja"``), ``audio`` (+ ``transcript``: the words,
  or a text file of them) or ``cues`` (+ ``audio``, their sound), as ``lipgl speak``.
- ``footage`` (optional): dub that video with the driver, as ``lipgl dub``.
- ``output`` (required): the video to write, a path relative to the output folder
  (suffix ``.mp4``, ``.m4v``, ``.mov`` or ``.mkv``).
- ``id`` (optional): the job's name in the results file; default the output path.
- ``options`` (optional): the commands' flags as JSON values, :data:`OPTIONS`, each for
  the jobs that take it (:func:`option_problem`): refused on a line of another job, and
  a default (``load_manifest``'s ``defaults``) is left out of the jobs that do not take it.

Sound: ``options.audio`` when given; else a speech job's speech, and a track job
the sound of the clip its track records, where that file is still there (a note in
the results when not); ``options.mute`` none.

Relative paths (every field's, ``options.audio``, ``map``, ``transfer_from``) are the
manifest's folder's. Blank lines and lines starting with ``#`` are skipped. Every line
is checked (JSON, fields, values, which fields go together, that the files exist, that
ids and outputs are unique) before anything runs; :class:`ManifestError` lists every
problem with its line number and field.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

from lipgl._checks import check_fps, check_video_size
from lipgl._io import read_text_file
from lipgl.drive.choose import TRANSFER_MODES
from lipgl.dub.footage import LOOPS
from lipgl.errors import InputError
from lipgl.model.fit import MAX_SMOOTH
from lipgl.settings import DEFAULTS, X264_PRESET
from lipgl.speech.inputs import speech_input_problems
from lipgl.speech.phones import transcript_file
from lipgl.speech.tts import LANGUAGES
from lipgl.video import VIDEO_SUFFIXES, X264_PRESETS

__all__ = [
    "DRIVERS", "FIELDS", "OPTIONS", "Job", "ManifestError", "Options", "Problem",
    "load_manifest", "option_problem", "parse_options",
]  # fmt: skip

#: Fields a manifest line may have.
FIELDS = tuple("id bases track text lang audio transcript cues footage output options".split())
#: The fields that drive the mouth: a line has one (``audio`` beside ``cues`` is their sound).
DRIVERS = ("track", "text", "audio", "cues")
#: The options, named as the commands' flags (``transfer_from`` = ``--transfer-from``):
#: ``lipgl render``'s, ``lipgl speak``'s ``map`` and ``dat_fps``, ``lipgl dub``'s; and
#: ``mute``: no sound at all (not the speech's, nor the track's clip's) unless ``audio``.
OPTIONS = tuple(
    "fps size method k power smooth align crf preset audio transfer_from transfer "
    "map dat_fps loop track_every force retarget mute".split()
)


class ManifestError(InputError):
    """A manifest that cannot run: every problem, each naming its line and field.

    Attributes
    ----------
    path : Path
        The manifest.
    problems : tuple of Problem
        One per fault, in line order.
    """

    def __init__(self, path: str | os.PathLike, problems: list[Problem]) -> None:
        self.path = Path(path)
        self.problems = tuple(problems)
        shown = [str(p) for p in self.problems[:20]]
        if len(self.problems) > 20:
            shown.append(f"... and {len(self.problems) - 20} more")
        count = len(self.problems)
        super().__init__(
            f"{self.path}: {count} problem{'s' if count != 1 else ''}, nothing was run:\n  "
            + "\n  ".join(shown)
        )


@dataclass(frozen=True)
class Problem:
    """One fault of a manifest: the line (1-based), the field (``""`` for the line) and why."""

    line: int
    field: str
    message: str

    def __str__(self) -> str:
        if not self.line:  # the whole manifest's fault ("holds no job"): there is no line 0
            return self.message
        where = f"line {self.line}" + (f", field {self.field!r}" if self.field else "")
        return f"{where}: {self.message}"


@dataclass(frozen=True)
class Options:
    """Options of one job, as the flags of ``lipgl render``, ``speak`` and ``dub``.

    Paths are absolute (resolved against the manifest's folder). ``None`` is the
    command's default: the track's frame rate (speech: 25 fps), the bases' size, the
    job's own sound, no transfer (with ``transfer_from``: ``default_transfer``'s
    mode), 24 fps for a ``.dat`` cue file. ``method`` and ``power`` are the tool's
    (``lipgl.settings.DEFAULTS``), ``align`` None ``lipgl render``'s: a track of
    lipgl's scheme aligned on its stable points, a hand-marked one as it is.
    """

    fps: float | None = None
    size: tuple[int, int] | None = None
    method: str = DEFAULTS.method
    k: int | float | None = None
    power: float = DEFAULTS.power
    smooth: float = DEFAULTS.smooth
    align: bool | None = None
    crf: float = 18
    preset: str = X264_PRESET
    audio: Path | None = None
    transfer_from: Path | None = None
    transfer: str | None = None
    map: Path | None = None
    dat_fps: float | None = None
    loop: str = "pingpong"
    track_every: int = 1
    force: bool = False
    retarget: bool = False
    mute: bool = False


@dataclass(frozen=True)
class Job:
    """One line of a manifest, checked: what to render and where (pickled to the workers).

    Attributes
    ----------
    id : str
        The job's name in the results file.
    line : int
        The manifest line it came from (1-based).
    bases : Path
        The base set (absolute).
    track : Path or None
        The driving track file (absolute); None for a speech job.
    output : str
        The video, relative to the output folder (POSIX separators).
    options : Options
        The command's options.
    text, lang, audio, transcript, cues, footage :
        The fields of those names (None where not given; ``lang`` ``"en"``); a
        ``transcript`` is the words, or (a Path) the text file holding them.
    """

    id: str
    line: int
    bases: Path
    track: Path | None
    output: str
    options: Options = field(default_factory=Options)
    text: str | None = None
    lang: str = "en"
    audio: Path | None = None
    transcript: str | Path | None = None
    cues: Path | None = None
    footage: Path | None = None

    @property
    def group(self) -> tuple[Path, Path | None]:
        """The base sets the job loads: jobs with equal groups share a worker's renderer."""
        return (self.bases, self.options.transfer_from)

    @property
    def driver(self) -> str:
        """What drives the mouth: ``"track"``, ``"text"``, ``"cues"`` or ``"audio"``."""
        return _driver_of([name for name in DRIVERS if getattr(self, name) is not None])

    @property
    def inputs(self) -> tuple[Path, ...]:
        """Every file the job reads, which no output may be (base sets: :attr:`group`; a
        track's recorded clip is known once the track is read, and the job guards it)."""
        transcript = self.transcript if isinstance(self.transcript, Path) else None
        files = (self.track, self.audio, transcript, self.cues, self.footage)
        files += (self.options.audio, self.options.map)
        return tuple(dict.fromkeys(p for p in files if p is not None))


# --------------------------------------------------------------------------- values


class _Bad(Exception):
    """A value's fault; the caller adds line and field."""


def _number(value: Any, what: str, low: float, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Bad(f"{what} must be a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # a JSON integer too long for a float: not finite either
        value = math.inf if value > 0 else -math.inf
    if not math.isfinite(value) or value < low or (strict and value == low):
        raise _Bad(
            f"{what} must be a finite number {'>' if strict else '>='} {low:g}, got {value!r}"
        )
    return value


def _size(value: Any) -> tuple[int, int]:
    pair = value  # the refusal shows the value as written ("0x5", not [0, 5])
    if isinstance(value, str):
        parts = value.lower().split("x")
        if len(parts) == 2 and all(p.isdecimal() for p in parts):
            try:
                pair = [int(p) for p in parts]
            except ValueError:  # over 4300 digits, which int() refuses: refused below
                pass
    if (
        isinstance(pair, list)
        and len(pair) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in pair)
    ):
        return int(pair[0]), int(pair[1])
    raise _Bad(f'size must be "WxH" or [W, H] with whole numbers > 0, got {value!r}')


def _k(value: Any) -> int | float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Bad(f"k must be a number, got {value!r}")
    # float() of a JSON integer too long for a float overflows: ints are whole already
    if (isinstance(value, int) or value.is_integer()) and value >= 1:
        return int(value)
    if 0 < value < 1:
        return float(value)
    raise _Bad(
        f"k must be a whole number of components >= 1 or a variance fraction in (0, 1), "
        f"got {value!r}"
    )


def _path(value: Any, root: Path, what: str, folder: bool | None) -> Path:
    """``value`` as a path (relative to ``root``) that exists; ``folder``: must be one."""
    if not isinstance(value, str) or not value.strip():
        raise _Bad(f"{what} must be a path (a string), got {value!r}")
    if "\x00" in value:
        raise _Bad(f"{what} {value!r} contains a NUL character")
    path = Path(value)
    path = path if path.is_absolute() else root / path
    path = Path(os.path.abspath(path))
    try:
        exists = path.exists()
    except OSError as exc:  # e.g. a name too long: a fault of this line, not a crash
        raise _Bad(f"{what} {value!r}: {exc.strerror or exc} ({path})") from None
    if not exists:
        raise _Bad(f"{what} {value!r}: no such file or folder ({path})")
    if folder is True and not path.is_dir():
        raise _Bad(f"{what} {value!r} is not a folder")
    if folder is False and path.is_dir():
        raise _Bad(f"{what} {value!r} is a folder, expected a file")
    return path


def _bases(value: Any, root: Path, what: str) -> Path:
    path = _path(value, root, what, folder=None)
    if path.is_dir() and not (path / "baseset.json").is_file():
        raise _Bad(f"{what} {value!r}: the folder has no baseset.json")
    return path


def _output(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _Bad(f"output must be a path relative to the output folder, got {value!r}")
    if "\x00" in value:
        raise _Bad(f"output {value!r} contains a NUL character")
    text = value.replace("\\", "/")
    if PurePosixPath(text).is_absolute() or PureWindowsPath(value).drive:
        raise _Bad(f"output {value!r} is absolute; give a path relative to the output folder")
    parts = PurePosixPath(text).parts
    if ".." in parts:
        raise _Bad(f"output {value!r} leaves the output folder ('..' is refused)")
    name = PurePosixPath(*parts)
    if name.suffix.lower() not in VIDEO_SUFFIXES:
        raise _Bad(
            f"output {value!r} must end in one of {', '.join(VIDEO_SUFFIXES)} "
            "(the suffix picks the container)"
        )
    return str(name)


def _choice(value: Any, what: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise _Bad(f"{what} must be one of {', '.join(choices)}, got {value!r}")
    return value


_CHOICES = {"method": ("paper", "joint"), "preset": X264_PRESETS, "loop": LOOPS}


def _option(name: str, value: Any, root: Path) -> Any:
    if name in ("fps", "dat_fps"):
        return None if value is None else check_fps(value, name, _Bad)
    if name == "size":
        if value is None:
            return None
        size = _size(value)
        check_video_size(*size, "size", _Bad)  # before any worker renders a frame of it
        return size
    if name in _CHOICES:
        return _choice(value, name, _CHOICES[name])
    if name == "k":
        return _k(value)
    if name in ("power", "smooth"):
        number = _number(value, name, 0.0)
        if name == "smooth" and number > MAX_SMOOTH:
            raise _Bad(f"smooth (sigma in frames) must be at most {MAX_SMOOTH:g}, got {value!r}")
        return number
    if name in ("align", "force", "retarget", "mute"):
        if not isinstance(value, bool):
            raise _Bad(f"{name} must be true or false, got {value!r}")
        return value
    if name == "crf":
        crf = _number(value, "crf", 0.0)
        if crf > 51:
            raise _Bad(f"crf must be in 0-51, got {value!r}")
        return crf
    if name in ("audio", "map"):
        return None if value is None else _path(value, root, name, folder=False)
    if name == "transfer_from":
        return None if value is None else _bases(value, root, "transfer_from")
    if name == "transfer":
        return None if value is None else _choice(value, "transfer", TRANSFER_MODES)
    if name == "track_every":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise _Bad(f"track_every must be a whole number >= 1, got {value!r}")
        return value
    raise AssertionError(name)  # pragma: no cover - the callers check the name


#: The jobs that take each option not every job takes: (the jobs in words, a test of the
#: job's driver and whether it dubs footage).
_RENDER = ("track jobs without footage", lambda driver, dub: driver == "track" and not dub)
_FRAMES = ("jobs without footage (a dub has no fps or size of its own)", lambda d, dub: not dub)
_DUB = ("footage (dub) jobs", lambda driver, dub: dub)
_OPTION_JOBS = {
    **dict.fromkeys(("method", "k", "smooth", "align", "transfer_from", "transfer"), _RENDER),
    **dict.fromkeys(("fps", "size"), _FRAMES),
    **dict.fromkeys(("loop", "track_every", "force"), _DUB),
    "map": ("speech jobs (text, audio or cues)", lambda driver, dub: driver != "track"),
    "dat_fps": ("cue jobs (the frame rate of a .dat file)", lambda driver, dub: driver == "cues"),
    "retarget": ("footage (dub) jobs driven by a track", lambda d, dub: dub and d == "track"),
}


def option_problem(name: str, driver: str, footage: bool) -> str | None:
    """Why a job of ``driver`` (:data:`DRIVERS`), dubbing ``footage`` or not, takes no ``name``."""
    if name not in _OPTION_JOBS:
        return None
    jobs, takes = _OPTION_JOBS[name]
    return None if takes(driver, footage) else f"{name} is an option of {jobs}"


def _unknown(name: str, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {name!r}{hint}; known: {', '.join(known)}"


def parse_options(
    values: Any, root: str | os.PathLike, base: Options | None = None
) -> tuple[Options, list[tuple[str, str]]]:
    """Check a JSON object of render options and merge it over ``base``.

    Parameters
    ----------
    values : dict
        Option names (:data:`OPTIONS`) to JSON values.
    root : path
        The folder relative paths (``audio``, ``map``, ``transfer_from``) are relative to.
    base : Options, optional
        The options the given ones override (default: the render defaults).

    Returns
    -------
    options : Options
    problems : list of (option, message)
        Empty when every option is valid; ``options`` then holds them all.
    """
    merged = base or Options()
    if not isinstance(values, dict):
        return merged, [("", f"options must be a JSON object, got {type(values).__name__}")]
    problems: list[tuple[str, str]] = []
    changes: dict[str, Any] = {}
    for name, value in values.items():
        if name not in OPTIONS:
            problems.append((name, _unknown(name, OPTIONS)))
            continue
        try:
            changes[name] = _option(name, value, Path(root))
        except _Bad as exc:
            problems.append((name, str(exc)))
    if changes.get("mute") and changes.get("audio") is not None:
        problems.append(("mute", "mute and audio: give a sound to mux, or mute for none"))
    return replace(merged, **changes), problems


# --------------------------------------------------------------------------- lines


def _words(value: Any, what: str, means: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _Bad(f"{what} must be {means} (a non-empty string), got {value!r}")
    return value


def _transcript(value: Any, root: Path) -> str | Path:
    """The words, or (a Path) the text file holding them, as ``--transcript`` tells them apart."""
    path = Path(_words(value, "transcript", "the words of audio or a text file of them"))
    found = transcript_file(str(path if path.is_absolute() else root / path))
    return value if found is None else Path(os.path.abspath(found))


def _driver_of(present: Any) -> str | None:
    """The driver of a line with the fields ``present`` (cues before the audio of theirs)."""
    return next((name for name in ("track", "text", "cues", "audio") if name in present), None)


def _driver_problems(data: dict[str, Any]) -> list[tuple[str, str]]:
    """Which driver fields of a line do not go together (present ones only: values aside)."""
    out: list[tuple[str, str]] = []
    if not any(name in data for name in DRIVERS):
        out.append(("track", "missing (the driver: track, text, audio [+ transcript] or cues)"))
    if "track" in data:
        one = f"a line has one driver ({', '.join(DRIVERS)}): this one has track too"
        out += [(name, one) for name in ("text", "cues") if name in data]
        if "audio" in data and "cues" not in data:
            out.append(("audio", f"{one}; a sound for a track's video is options.audio"))
    speech = {name: data[name] for name in ("text", "audio", "transcript", "cues") if name in data}
    out += [(name, message) for name, message in speech_input_problems(**speech) if name]
    if "lang" in data and "text" not in data:
        out.append(("lang", "lang goes with text (the language of the speech made of it)"))
    return out


def _job(data: Any, number: int, root: Path, defaults: Options) -> tuple[Job | None, list[Problem]]:
    if not isinstance(data, dict):
        return None, [Problem(number, "", f"expected a JSON object, got {type(data).__name__}")]
    problems: list[Problem] = []

    def bad(name: str, message: str) -> None:
        problems.append(Problem(number, name, message))

    for name in data:
        if name not in FIELDS:
            bad(name, _unknown(name, FIELDS))
    values: dict[str, Any] = {}
    checks = (
        ("bases", lambda v: _bases(v, root, "bases")),
        ("track", lambda v: _path(v, root, "track", folder=False)),
        ("text", lambda v: _words(v, "text", "the words to say")),
        ("lang", lambda v: _choice(v, "lang", tuple(LANGUAGES))),
        ("audio", lambda v: _path(v, root, "audio", folder=False)),
        ("transcript", lambda v: _transcript(v, root)),
        ("cues", lambda v: _path(v, root, "cues", folder=False)),
        ("footage", lambda v: _path(v, root, "footage", folder=False)),
        ("output", _output),
    )
    for name, check in checks:
        if name not in data:
            if name in ("bases", "output"):
                bad(name, "missing (required)")
            continue
        try:
            values[name] = check(data[name])
        except _Bad as exc:
            bad(name, str(exc))
    problems += [Problem(number, name, message) for name, message in _driver_problems(data)]
    job_id = data.get("id", values.get("output"))
    if "id" in data and (
        isinstance(job_id, bool) or not isinstance(job_id, (str, int)) or str(job_id) == ""
    ):
        bad("id", f"id must be a non-empty string or a whole number, got {job_id!r}")
    given = data.get("options", {})
    options, option_problems = parse_options(given, root, defaults)
    driver, dub = _driver_of(data), "footage" in data
    if driver is not None and isinstance(given, dict):  # options of other jobs, named
        option_problems += [(n, option_problem(n, driver, dub)) for n in given if n in OPTIONS]
    for name, message in option_problems:
        if message is not None:
            bad(f"options.{name}" if name else "options", message)
    if problems:
        return None, problems
    # the defaults this kind of job does not take are left out (a dub has no --fps)
    dropped = {n: getattr(Options(), n) for n in _OPTION_JOBS if option_problem(n, driver, dub)}
    extra = ("text", "lang", "audio", "transcript", "cues", "footage")
    job = Job(
        str(job_id), number, values["bases"], values.get("track"), values["output"],
        replace(options, **dropped), **{name: values[name] for name in extra if name in values},
    )  # fmt: skip
    return job, []


def load_manifest(
    path: str | os.PathLike, defaults: Options | dict[str, Any] | None = None
) -> list[Job]:
    """Read and check a manifest: every line, before anything runs.

    Parameters
    ----------
    path : path
        The JSON Lines file; relative paths in it are relative to its folder.
    defaults : Options or dict, optional
        Options for every job; a line's ``options`` override them. A dict is
        checked like a line's options (its paths relative to the current folder).

    Returns
    -------
    list of Job
        In manifest order.

    Raises
    ------
    ManifestError
        Any line is not valid JSON, not an object, lacks or misnames a field, has
        a bad value or a missing file, or repeats another line's id or output;
        the message lists every problem with its line number and field. Also when
        the manifest holds no job.
    InputError
        The manifest cannot be read.
    """
    path = Path(path)
    try:
        # utf-8-sig: a byte-order mark, as some Windows editors write, is no JSON of line 1
        text = read_text_file(path, encoding="utf-8-sig")  # no FIFO, device or huge file
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the manifest {str(path)!r}: {exc}") from exc
    if isinstance(defaults, dict):
        defaults, problems = parse_options(defaults, Path.cwd())
        if problems:
            faults = "; ".join(f"{name}: {message}" for name, message in problems)
            raise InputError(f"defaults: {faults}")
    defaults = defaults or Options()
    root = Path(os.path.abspath(path)).parent
    jobs: list[Job] = []
    problems: list[Problem] = []
    ids: dict[str, int] = {}
    outputs: dict[str, int] = {}
    # Lines end at \n (\r\n, \r): not splitlines(), which also breaks at U+2028, U+0085
    # ..., characters a JSON string may hold raw, and would misnumber every later line.
    for number, raw in enumerate(re.split(r"\r\n|\r|\n", text), start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as exc:
            # the column in the line as written, its leading blanks (stripped above) counted
            column = exc.colno + len(raw) - len(raw.lstrip())
            problems.append(Problem(number, "", f"not valid JSON: {exc.msg} (column {column})"))
            continue
        except (ValueError, RecursionError) as exc:  # > 4300 digits, nesting too deep
            problems.append(Problem(number, "", f"cannot be read as JSON: {exc}"))
            continue
        job, faults = _job(data, number, root, defaults)
        problems += faults
        if job is None:
            continue
        # Outputs compare case-insensitively: on a case-insensitive file system two
        # jobs writing A.mp4 and a.mp4 would overwrite each other.
        for value, seen, name in ((job.id, ids, "id"), (job.output.lower(), outputs, "output")):
            if value in seen:
                shown = job.id if name == "id" else job.output
                problems.append(
                    Problem(number, name, f"{shown!r} is already line {seen[value]}'s {name}")
                )
            else:
                seen[value] = number
        jobs.append(job)
    if not jobs and not problems:
        problems.append(Problem(0, "", "the manifest holds no job"))
    if problems:
        raise ManifestError(path, problems)
    return jobs
