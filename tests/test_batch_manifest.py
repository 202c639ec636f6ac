"""lipgl.batch in this process: the manifest's checks, and the small parts that need no render.

tests/test_batch.py runs ``lipgl batch`` as a user does (fresh processes, real
renders); here every refusal of :mod:`lipgl.batch.manifest` is pinned whole (the
message, its line and field), and so are the pure parts of
:mod:`lipgl.batch.run` and :mod:`lipgl.batch.jobs`: the summary, the thread
share, the results record, the error line, the queue's order, the clean-up of
temporary files and ``run``'s argument checks (the engines replaced by fakes).
Nothing here renders, starts a process or Ray.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import re
from datetime import datetime, timezone
from pathlib import Path

import pytest

from lipgl.batch.jobs import JobQueue, JobResult, JobRunner, describe_error, remove_partials
from lipgl.batch.manifest import (
    FIELDS,
    OPTIONS,
    Job,
    ManifestError,
    Options,
    Problem,
    _path,
    load_manifest,
    parse_options,
)
from lipgl.demo import demo_dir
from lipgl.errors import BaseSetError, InputError, RenderError

# the module, not the function lipgl.batch re-exports under the same name
batch_run = importlib.import_module("lipgl.batch.run")

PRESETS = "ultrafast, superfast, veryfast, faster, fast, medium, slow, slower, veryslow, placebo"
KNOWN_OPTIONS = (
    "fps, size, method, k, power, smooth, align, crf, preset, audio, transfer_from, transfer, "
    "map, dat_fps, loop, track_every, force, retarget, mute"
)
KNOWN_FIELDS = "id, bases, track, text, lang, audio, transcript, cues, footage, output, options"
DRIVER_MISSING = "missing (the driver: track, text, audio [+ transcript] or cues)"
SUFFIXES = "must end in one of .mp4, .m4v, .mov, .mkv (the suffix picks the container)"
SIZE_MESSAGE = 'size must be "WxH" or [W, H] with whole numbers > 0, got '
K_MESSAGE = "k must be a whole number of components >= 1 or a variance fraction in (0, 1), got "


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """A manifest folder: faces/a and faces/b (the demo's), faces/fake, faces/empty (no
    baseset.json), t.track.json, sound.wav, a folder tracks/."""
    faces = tmp_path / "faces"
    faces.mkdir()
    (faces / "a").symlink_to(demo_dir() / "face_a", target_is_directory=True)
    (faces / "b").symlink_to(demo_dir() / "face_b", target_is_directory=True)
    (faces / "empty").mkdir()
    (faces / "fake").mkdir()  # a base set to the manifest's eyes (nothing here loads it)
    (faces / "fake" / "baseset.json").write_text("{}")
    (tmp_path / "t.track.json").write_text("{}")
    (tmp_path / "sound.wav").write_bytes(b"RIFF")
    (tmp_path / "tracks").mkdir()
    return tmp_path


def line(**fields) -> str:
    """A valid manifest line (bases faces/a, track t.track.json, output o.mp4), changed."""
    data = {"bases": "faces/a", "track": "t.track.json", "output": "o.mp4"}
    data.update(fields)
    return json.dumps({k: v for k, v in data.items() if v is not ...}, ensure_ascii=False)


def write(folder: Path, *lines: str, name: str = "m.jsonl") -> Path:
    path = folder / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def problems(path: Path, defaults=None) -> list[tuple[int, str, str]]:
    with pytest.raises(ManifestError) as info:
        load_manifest(path, defaults)
    return [(p.line, p.field, p.message) for p in info.value.problems]


def one_problem(folder: Path, text: str) -> tuple[int, str, str]:
    """The only problem of a one-line manifest."""
    (found,) = problems(write(folder, text))
    return found


def option_problem(root: Path, name: str, value) -> str:
    """The message of a bad option value, as a manifest line reports it."""
    number, field, message = one_problem(root, line(options={name: value}))
    assert (number, field) == (1, f"options.{name}")
    return message


def option(root: Path, name: str, value):
    """The checked value of a good option, as parse_options returns it."""
    options, found = parse_options({name: value}, root)
    assert found == []
    return getattr(options, name)


# --------------------------------------------------------------------------- dataclasses


def test_options_defaults_are_the_render_defaults():
    # the tool's method, power and smoothing (lipgl.settings: joint, 3, half a frame),
    # CRF 18 and x264's "medium" as lipgl render; None for everything taken from inputs
    assert dataclasses.asdict(Options()) == {
        "fps": None,
        "size": None,
        "method": "joint",
        "k": None,
        "power": 3.0,
        "smooth": 0.5,
        "align": None,
        "crf": 18,
        "preset": "medium",
        "audio": None,
        "transfer_from": None,
        "transfer": None,
        "map": None,
        "dat_fps": None,
        "loop": "pingpong",
        "track_every": 1,
        "force": False,
        "retarget": False,
        "mute": False,
    }
    assert OPTIONS == tuple(KNOWN_OPTIONS.split(", "))
    assert FIELDS == tuple(KNOWN_FIELDS.split(", "))


def test_job_fields_and_group():
    names = "id line bases track output options text lang audio transcript cues footage"
    assert [f.name for f in dataclasses.fields(Job)] == names.split()
    job = Job("x", 3, Path("/b"), Path("/t.json"), "x.mp4")
    assert job.options == Options()
    assert job.group == (Path("/b"), None)
    moved = Job("x", 3, Path("/b"), Path("/t.json"), "x.mp4", Options(transfer_from=Path("/s")))
    assert moved.group == (Path("/b"), Path("/s"))
    # the group is the base sets only: other options share the renderer's key elsewhere
    assert Job("y", 4, Path("/b"), Path("/u.json"), "y.mp4", Options(fps=5.0)).group == job.group


def test_problem_names_its_line_and_field():
    assert str(Problem(3, "track", "gone")) == "line 3, field 'track': gone"
    assert str(Problem(12, "", "not valid JSON")) == "line 12: not valid JSON"
    # a fault of the whole manifest has no line to name (lines count from 1)
    assert str(Problem(0, "", "the manifest holds no job")) == "the manifest holds no job"


def test_manifest_error_lists_twenty_problems_then_counts_the_rest(tmp_path):
    one = ManifestError(tmp_path / "m.jsonl", [Problem(1, "id", "bad")])
    assert (
        str(one)
        == f"{tmp_path / 'm.jsonl'}: 1 problem, nothing was run:\n  line 1, field 'id': bad"
    )
    assert one.path == tmp_path / "m.jsonl" and one.problems == (Problem(1, "id", "bad"),)
    assert isinstance(one, InputError) and isinstance(one, ValueError)
    twenty = [Problem(n, "", f"p{n}") for n in range(1, 21)]
    text = str(ManifestError("m.jsonl", twenty))
    assert text.startswith("m.jsonl: 20 problems, nothing was run:\n  line 1: p1\n  line 2: p2")
    assert text.endswith("\n  line 20: p20") and "more" not in text
    many = str(ManifestError("m.jsonl", [*twenty, Problem(21, "", "p21"), Problem(22, "", "p22")]))
    assert many.startswith("m.jsonl: 22 problems, nothing was run:\n")
    assert many.endswith("\n  line 20: p20\n  ... and 2 more") and "p21" not in many
    assert str(ManifestError("m.jsonl", [])) == "m.jsonl: 0 problems, nothing was run:\n  "


# --------------------------------------------------------------------------- option values


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("fps", 0, "fps must be between 0.1 and 1000 frames per second, got 0"),
        ("fps", -1, "fps must be between 0.1 and 1000 frames per second, got -1"),
        (
            "fps",
            1e308,
            "fps must be between 0.1 and 1000 frames per second, got 1e+308",
        ),  # the renderer's bound, before any worker starts
        ("fps", "30", "fps must be a number of frames per second, got '30'"),
        ("fps", True, "fps must be a number of frames per second, got True"),
        ("fps", [30], "fps must be a number of frames per second, got [30]"),
        ("power", -0.5, "power must be a finite number >= 0, got -0.5"),
        ("power", None, "power must be a number, got None"),
        ("smooth", -1e-9, "smooth must be a finite number >= 0, got -1e-09"),
        ("smooth", False, "smooth must be a number, got False"),
        ("crf", -1, "crf must be a finite number >= 0, got -1.0"),
        ("crf", 51.5, "crf must be in 0-51, got 51.5"),
        ("crf", 52, "crf must be in 0-51, got 52"),
        ("crf", "18", "crf must be a number, got '18'"),
        # JSON integers have no length limit; a float has
        (
            "fps",
            10**400,
            "fps must be between 0.1 and 1000 frames per second, got " + str(10**400)[:57] + "...",
        ),
        ("power", -(10**400), "power must be a finite number >= 0, got -inf"),
        # what every job would refuse after the workers started (or run out of memory)
        ("smooth", 1e12, "smooth (sigma in frames) must be at most 100000, got 1000000000000.0"),
        (
            "size",
            "16384x16384",
            "size 16384x16384 is larger than H.264 in FFmpeg encodes: each side at most 16384, "
            "and (width + 128) x (height + 128) under 268,435,455 (about 16000x16000)",
        ),
        (
            "size",
            [10**400, 20],
            f"size {str(10**400)[:57]}...x20 is larger than H.264 in FFmpeg encodes: each side at "
            "most 16384, and (width + 128) x (height + 128) under 268,435,455 (about 16000x16000)",
        ),
    ],
)
def test_numbers_are_refused_whole(root, name, value, message):
    assert option_problem(root, name, value) == message


@pytest.mark.parametrize("text", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_refused(root, text):
    # Python's json reads these words; a render option cannot be one
    shown = {"NaN": "nan", "Infinity": "inf", "-Infinity": "-inf"}[text]
    manifest = root / "m.jsonl"
    manifest.write_text(line()[:-1] + ', "options": {"smooth": ' + text + "}}\n")
    assert problems(manifest) == [
        (1, "options.smooth", f"smooth must be a finite number >= 0, got {shown}")
    ]


def test_numbers_at_their_bounds(root):
    assert option(root, "fps", 0.1) == 0.1 and option(root, "fps", 1000) == 1000.0
    assert option(root, "fps", 25) == 25.0 and isinstance(option(root, "fps", 25), float)
    assert option(root, "fps", None) is None
    assert option(root, "power", 0) == 0.0 and isinstance(option(root, "power", 0), float)
    assert option(root, "smooth", 0) == 0.0
    assert option(root, "smooth", 2.5) == 2.5
    assert option(root, "crf", 0) == 0.0
    assert option(root, "crf", 51) == 51.0
    assert option(root, "crf", 23.5) == 23.5


@pytest.mark.parametrize(
    ("value", "size"),
    [("128x96", (128, 96)), ("128X96", (128, 96)), ([64, 48], (64, 48)), ("1x1", (1, 1))],
)
def test_size_accepted(root, value, size):
    got = option(root, "size", value)
    assert got == size and type(got) is tuple and all(type(v) is int for v in got)


@pytest.mark.parametrize(
    "value",
    ["12x", "x12", "0x5", "5x0", "1x2x3", "12*34", " 12x34", "-1x5", "1.5x2", "²x3", "128",
     [0, 5], [5, 0], [-1, 5], [1.5, 2], [True, 2], [2, False], [1, 2, 3], [7], [], 128,
     {"w": 1}],
)  # fmt: skip
def test_size_refused(root, value):
    assert option_problem(root, "size", value) == SIZE_MESSAGE + repr(value)


def test_size_none_is_the_bases_size(root):
    assert option(root, "size", None) is None


@pytest.mark.parametrize(
    ("value", "k"), [(1, 1), (7, 7), (2.0, 2), (1.0, 1), (0.5, 0.5), (0.999, 0.999), (None, None)]
)
def test_k_accepted(root, value, k):
    got = option(root, "k", value)
    assert got == k and type(got) is type(k)


def test_a_huge_whole_k_is_a_whole_number(root):
    # JSON allows it; float() of it would overflow
    assert option(root, "k", 10**400) == 10**400


@pytest.mark.parametrize(
    ("value", "shown"),
    [(0, "0"), (0.0, "0.0"), (1.5, "1.5"), (2.5, "2.5"), (-1, "-1"), (-0.5, "-0.5"),
     (float("inf"), "inf"), (float("nan"), "nan")],
)  # fmt: skip
def test_k_out_of_range(root, value, shown):
    assert option_problem(root, "k", value) == K_MESSAGE + shown


@pytest.mark.parametrize("value", [True, "3", [3]])
def test_k_not_a_number(root, value):
    assert option_problem(root, "k", value) == f"k must be a number, got {value!r}"


@pytest.mark.parametrize(
    ("name", "good", "bad", "choices"),
    [
        ("method", ["paper", "joint"], ["Joint", "", None, 1], "paper, joint"),
        ("preset", ["ultrafast", "medium", "placebo"], ["Fast", None, "x"], PRESETS),
        ("transfer", ["retarget", "match", "labels"], ["label", "", 0], "retarget, match, labels"),
    ],
)
def test_choices(root, name, good, bad, choices):
    for value in good:
        assert option(root, name, value) == value
    for value in bad:
        assert option_problem(root, name, value) == (
            f"{name} must be one of {choices}, got {value!r}"
        )


def test_transfer_none_is_the_default(root):
    assert option(root, "transfer", None) is None


def test_align(root):
    assert option(root, "align", True) is True
    assert option(root, "align", False) is False
    for value in (1, 0, None, "true"):
        assert option_problem(root, "align", value) == f"align must be true or false, got {value!r}"


def test_audio_is_a_file_relative_to_the_manifest(root, tmp_path_factory, monkeypatch):
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    (root / "sub").mkdir()
    (job,) = load_manifest(write(root, line(options={"audio": "sound.wav"})))
    assert job.options.audio == root / "sound.wav"
    (job,) = load_manifest(write(root, line(options={"audio": "sub/../sound.wav"})))
    assert job.options.audio == root / "sound.wav"  # made absolute, '..' resolved
    (job,) = load_manifest(write(root, line(options={"audio": str(root / "sound.wav")})))
    assert job.options.audio == root / "sound.wav"
    assert option(root, "audio", None) is None


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("tracks", "audio 'tracks' is a folder, expected a file"),
        ("", "audio must be a path (a string), got ''"),
        ("  ", "audio must be a path (a string), got '  '"),
        (5, "audio must be a path (a string), got 5"),
        (["sound.wav"], "audio must be a path (a string), got ['sound.wav']"),
        ("a\x00b.wav", "audio 'a\\x00b.wav' contains a NUL character"),
    ],
)
def test_audio_refused(root, value, message):
    assert option_problem(root, "audio", value) == message


def test_a_missing_file_names_where_it_was_looked_for(root):
    assert option_problem(root, "audio", "nope.wav") == (
        f"audio 'nope.wav': no such file or folder ({root / 'nope.wav'})"
    )
    assert option_problem(root, "audio", "sub/../nope.wav") == (
        f"audio 'sub/../nope.wav': no such file or folder ({root / 'nope.wav'})"
    )


def test_a_name_too_long_is_a_problem_not_a_crash(root):
    name = "x" * 300 + ".wav"
    assert option_problem(root, "audio", name) == (
        f"audio {name!r}: File name too long ({root / name})"
    )


def test_path_may_require_a_folder(root):
    assert _path("faces/empty", root, "where", folder=True) == root / "faces" / "empty"
    with pytest.raises(Exception, match=r"^where 't\.track\.json' is not a folder$"):
        _path("t.track.json", root, "where", folder=True)
    # folder=None: either
    assert _path("t.track.json", root, "where", folder=None) == root / "t.track.json"
    assert _path("tracks", root, "where", folder=None) == root / "tracks"


def test_transfer_from_is_a_base_set(root):
    assert option(root, "transfer_from", "faces/b") == root / "faces" / "b"
    assert option(root, "transfer_from", "faces/b/baseset.json") == root / "faces/b/baseset.json"
    assert option(root, "transfer_from", None) is None
    assert option_problem(root, "transfer_from", "faces/empty") == (
        "transfer_from 'faces/empty': the folder has no baseset.json"
    )
    assert option_problem(root, "transfer_from", "faces/c") == (
        f"transfer_from 'faces/c': no such file or folder ({root / 'faces' / 'c'})"
    )
    assert (
        option_problem(root, "transfer_from", 3) == "transfer_from must be a path (a string), got 3"
    )


def test_unknown_options_suggest_the_closest(root):
    assert option_problem(root, "presett", "fast") == (
        f"unknown 'presett' (did you mean 'preset'?); known: {KNOWN_OPTIONS}"
    )
    assert option_problem(root, "transfer-from", "faces/b") == (
        f"unknown 'transfer-from' (did you mean 'transfer_from'?); known: {KNOWN_OPTIONS}"
    )
    assert option_problem(root, "zzzz", 1) == f"unknown 'zzzz'; known: {KNOWN_OPTIONS}"


def test_parse_options_merges_over_a_base(root):
    base = Options(preset="fast", crf=20)
    options, found = parse_options({"crf": 30, "fps": 25}, str(root), base)
    assert found == [] and options == Options(preset="fast", crf=30.0, fps=25.0)
    assert parse_options({}, root) == (Options(), [])
    assert parse_options({}, root, base) == (base, [])


def test_parse_options_lists_every_problem_in_order(root):
    options, found = parse_options({"fps": 0, "preset": "fast", "zz": 1, "k": 0}, root)
    assert found == [
        ("fps", "fps must be between 0.1 and 1000 frames per second, got 0"),
        ("zz", f"unknown 'zz'; known: {KNOWN_OPTIONS}"),
        ("k", K_MESSAGE + "0"),
    ]
    assert options.preset == "fast" and options.fps is None  # the valid ones are kept


@pytest.mark.parametrize(("values", "kind"), [([], "list"), ("fast", "str"), (None, "NoneType")])
def test_options_must_be_an_object(root, values, kind):
    base = Options(crf=10)
    assert parse_options(values, root, base) == (
        base,
        [("", f"options must be a JSON object, got {kind}")],
    )
    assert one_problem(root, line(options=values)) == (
        1,
        "options",
        f"options must be a JSON object, got {kind}",
    )


# --------------------------------------------------------------------------- lines


def test_a_valid_line_is_a_job(root):
    manifest = write(
        root,
        line(id="first", output="a/x.MOV", options={"method": "paper", "size": "64x48"}),
    )
    assert load_manifest(manifest) == [
        Job(
            id="first",
            line=1,
            bases=root / "faces" / "a",
            track=root / "t.track.json",
            output="a/x.MOV",
            options=Options(method="paper", size=(64, 48)),
        )
    ]


def test_relative_paths_are_the_manifests_folders_not_the_current_one(root, monkeypatch):
    sub = root / "jobs"
    sub.mkdir()
    write(sub, line(bases="../faces/b", track="../t.track.json"))
    monkeypatch.chdir(root)
    (job,) = load_manifest("jobs/m.jsonl")  # a relative manifest path too
    assert (job.bases, job.track) == (root / "faces" / "b", root / "t.track.json")
    assert job.bases.is_absolute()
    (job,) = load_manifest(write(sub, line(bases=str(root / "faces/a"), track="../t.track.json")))
    assert job.bases == root / "faces" / "a"


def test_a_base_set_file_is_accepted(root):
    (job,) = load_manifest(write(root, line(bases="faces/a/baseset.json")))
    assert job.bases == root / "faces" / "a" / "baseset.json"
    assert job.group == (root / "faces" / "a" / "baseset.json", None)


@pytest.mark.parametrize(
    ("bases", "message"),
    [
        ("faces/empty", "bases 'faces/empty': the folder has no baseset.json"),
        ("", "bases must be a path (a string), got ''"),
        (None, "bases must be a path (a string), got None"),
        ({"dir": "faces/a"}, "bases must be a path (a string), got {'dir': 'faces/a'}"),
        ("faces/a\x00", "bases 'faces/a\\x00' contains a NUL character"),
    ],
)
def test_bad_bases(root, bases, message):
    assert one_problem(root, line(bases=bases)) == (1, "bases", message)


def test_missing_bases_names_the_full_path(root):
    assert one_problem(root, line(bases="faces/zz")) == (
        1,
        "bases",
        f"bases 'faces/zz': no such file or folder ({root / 'faces' / 'zz'})",
    )


@pytest.mark.parametrize(
    ("track", "message"),
    [
        ("tracks", "track 'tracks' is a folder, expected a file"),
        ("", "track must be a path (a string), got ''"),
        (7, "track must be a path (a string), got 7"),
    ],
)
def test_bad_track(root, track, message):
    assert one_problem(root, line(track=track)) == (1, "track", message)


@pytest.mark.parametrize(
    ("output", "normal"),
    [
        ("o.mp4", "o.mp4"),
        ("a/b/o.m4v", "a/b/o.m4v"),
        ("X.MOV", "X.MOV"),
        ("x.Mkv", "x.Mkv"),
        ("a\\b\\o.mp4", "a/b/o.mp4"),
        ("./a//b/./o.mkv", "a/b/o.mkv"),
        ("a/o.mp4/", "a/o.mp4"),
        ("..o.mp4", "..o.mp4"),  # a name that starts with dots does not leave
    ],
)
def test_outputs_accepted_and_normalised(root, output, normal):
    (job,) = load_manifest(write(root, line(output=output)))
    assert job.output == normal and job.id == normal


@pytest.mark.parametrize(
    ("output", "message"),
    [
        ("", "output must be a path relative to the output folder, got ''"),
        (" ", "output must be a path relative to the output folder, got ' '"),
        (5, "output must be a path relative to the output folder, got 5"),
        (None, "output must be a path relative to the output folder, got None"),
        ("o\x00.mp4", "output 'o\\x00.mp4' contains a NUL character"),
        ("/abs.mp4", "output '/abs.mp4' is absolute; give a path relative to the output folder"),
        (
            "\\abs.mp4",
            "output '\\\\abs.mp4' is absolute; give a path relative to the output folder",
        ),
        ("C:x.mp4", "output 'C:x.mp4' is absolute; give a path relative to the output folder"),
        ("c:/x.mp4", "output 'c:/x.mp4' is absolute; give a path relative to the output folder"),
        (
            "\\\\srv\\share\\x.mp4",
            "output '\\\\\\\\srv\\\\share\\\\x.mp4' is absolute; give a path relative to the "
            "output folder",
        ),
        ("../up.mp4", "output '../up.mp4' leaves the output folder ('..' is refused)"),
        ("a/../b.mp4", "output 'a/../b.mp4' leaves the output folder ('..' is refused)"),
        ("a\\..\\b.mp4", "output 'a\\\\..\\\\b.mp4' leaves the output folder ('..' is refused)"),
        ("..", "output '..' leaves the output folder ('..' is refused)"),
        (
            "v.avi",
            f"output 'v.avi' {SUFFIXES}",
        ),
        (
            "mp4",
            f"output 'mp4' {SUFFIXES}",
        ),
        (
            ".mp4",
            f"output '.mp4' {SUFFIXES}",
        ),
        (
            "clip.mp4.txt",
            f"output 'clip.mp4.txt' {SUFFIXES}",
        ),
    ],
)
def test_bad_outputs(root, output, message):
    assert one_problem(root, line(output=output)) == (1, "output", message)


@pytest.mark.parametrize("name", ["bases", "output"])
def test_required_fields(root, name):
    assert one_problem(root, line(**{name: ...})) == (1, name, "missing (required)")


def test_a_line_needs_a_driver(root):
    assert one_problem(root, line(track=...)) == (1, "track", DRIVER_MISSING)


@pytest.mark.parametrize(
    ("name", "others"),
    [
        ("text", {"lang": "en"}),
        ("audio", {"transcript": "hi"}),
        ("cues", {}),
    ],
)
def test_a_speech_driver_is_a_driver_not_a_missing_track(root, name, others):
    # tests/test_batch_speech.py checks the speech fields' values; here only that a line
    # driven by speech (files of the root fixture) lacks no track
    files = {"audio": "sound.wav", "cues": "t.track.json"}
    (job,) = load_manifest(write(root, line(track=..., **{name: files.get(name, "x")}, **others)))
    assert job.track is None and job.driver == name


@pytest.mark.parametrize(
    ("name", "value", "also"),
    [
        ("lang", "en", "lang goes with text (the language of the speech made of it)"),
        ("transcript", "x", "transcript goes with audio (and not with cues, which are timed)"),
        ("footage", "sound.wav", None),
    ],
)
def test_inputs_that_are_not_drivers_still_need_a_driver(root, name, value, also):
    # dubbing over footage still needs a driver, and a lang or transcript goes with one
    found = problems(write(root, line(track=..., **{name: value})))
    assert found == [(1, "track", DRIVER_MISSING)] + ([(1, name, also)] if also else [])


def test_unknown_fields_suggest_the_closest(root):
    assert one_problem(root, line(trak="x")) == (
        1,
        "trak",
        f"unknown 'trak' (did you mean 'track'?); known: {KNOWN_FIELDS}",
    )
    assert one_problem(root, line(langs="en")) == (
        1,
        "langs",
        f"unknown 'langs' (did you mean 'lang'?); known: {KNOWN_FIELDS}",
    )
    assert one_problem(root, line(qqqq=1)) == (1, "qqqq", f"unknown 'qqqq'; known: {KNOWN_FIELDS}")


@pytest.mark.parametrize(
    ("value", "job_id"), [("anna-1", "anna-1"), (7, "7"), (0, "0"), (-3, "-3")]
)
def test_ids(root, value, job_id):
    (job,) = load_manifest(write(root, line(id=value)))
    assert job.id == job_id


@pytest.mark.parametrize("value", ["", True, False, None, 1.5, [1], {"a": 1}])
def test_bad_ids(root, value):
    assert one_problem(root, line(id=value)) == (
        1,
        "id",
        f"id must be a non-empty string or a whole number, got {value!r}",
    )


def test_without_an_id_a_bad_output_is_the_only_problem(root):
    assert problems(write(root, line(output="x.avi"))) == [
        (
            1,
            "output",
            f"output 'x.avi' {SUFFIXES}",
        )
    ]


def test_a_bad_line_lists_its_problems_in_field_order(root):
    text = json.dumps(
        {
            "zz": 1,
            "cues": "c",
            "id": "",
            "output": "/o.mp4",
            "track": "tracks",
            "bases": "faces/empty",
            "options": {"crf": 99, "method": "x"},
        }
    )
    assert problems(write(root, "# head", text)) == [
        (2, "zz", f"unknown 'zz'; known: {KNOWN_FIELDS}"),
        (2, "bases", "bases 'faces/empty': the folder has no baseset.json"),
        (2, "track", "track 'tracks' is a folder, expected a file"),
        (2, "cues", f"cues 'c': no such file or folder ({root / 'c'})"),
        (2, "output", "output '/o.mp4' is absolute; give a path relative to the output folder"),
        (2, "cues", "a line has one driver (track, text, audio, cues): this one has track too"),
        (2, "id", "id must be a non-empty string or a whole number, got ''"),
        (2, "options.crf", "crf must be in 0-51, got 99"),
        (2, "options.method", "method must be one of paper, joint, got 'x'"),
    ]


@pytest.mark.parametrize(
    ("text", "kind"), [("[1, 2]", "list"), ("5", "int"), ('"x"', "str"), ("null", "NoneType")]
)
def test_a_line_must_be_an_object(root, text, kind):
    assert one_problem(root, text) == (1, "", f"expected a JSON object, got {kind}")


# --------------------------------------------------------------------------- the file


def test_blank_lines_and_comments_are_skipped_and_counted(root):
    manifest = root / "m.jsonl"
    manifest.write_text(
        "# jobs\n\n   \n  # indented comment\n"
        + line(id="a", output="a.mp4")
        + "\r\n\t"
        + line(id="b", output="b.mp4")
        + "  \n\n"
    )
    jobs = load_manifest(manifest)
    assert [(j.id, j.line) for j in jobs] == [("a", 5), ("b", 6)]


def test_only_newlines_end_lines(root):
    # JSON may hold U+2028, U+0085 ... raw in a string; they must not split the line
    manifest = root / "m.jsonl"
    text = line(id="a\u2028b\x85c\u2029", output="a.mp4")
    assert "\u2028" in text  # raw, as json.dumps(ensure_ascii=False) writes it
    manifest.write_text(text + "\nnope\n", encoding="utf-8")
    assert problems(manifest) == [(2, "", "not valid JSON: Expecting value (column 1)")]
    # a form feed after a line is blank space to strip, not a line end
    manifest.write_text(line(output="a.mp4") + "\x0c\nnope\n", encoding="utf-8")
    assert problems(manifest) == [(2, "", "not valid JSON: Expecting value (column 1)")]
    manifest.write_text(text + "\rnope\n", encoding="utf-8")  # a lone CR ends a line too
    assert problems(manifest) == [(2, "", "not valid JSON: Expecting value (column 1)")]
    manifest.write_text(text + "\n" + line(id="d", output="d.mp4"), encoding="utf-8")
    assert [j.id for j in load_manifest(manifest)] == ["a\u2028b\x85c\u2029", "d"]


def test_bad_json_names_its_line_and_column(root):
    manifest = write(
        root,
        line(output="a.mp4"),
        "",
        "not json",
        '   {"bases": }',
        line(output="b.mp4") + " {}",
        "# fine",
        "{'bases': 'faces/a'}",
    )
    assert problems(manifest) == [
        (3, "", "not valid JSON: Expecting value (column 1)"),
        (4, "", "not valid JSON: Expecting value (column 14)"),  # the column as written
        (5, "", f"not valid JSON: Extra data (column {len(line(output='b.mp4')) + 2})"),
        (
            7,
            "",
            "not valid JSON: Expecting property name enclosed in double quotes (column 2)",
        ),
    ]


def test_json_python_cannot_read_is_a_problem_not_a_crash(root):
    huge = line()[:-1] + ', "options": {"crf": 1' + "0" * 5000 + "}}"  # > 4300 digits
    manifest = write(root, huge, "[" * 100_000, line(output="b.mp4"))
    found = problems(manifest)
    assert [(n, f) for n, f, _ in found] == [(1, ""), (2, "")]
    assert found[0][2].startswith("cannot be read as JSON: Exceeds the limit (4300 digits)")
    assert found[1][2].startswith("cannot be read as JSON: maximum recursion depth exceeded")


def test_an_empty_manifest_holds_no_job(root):
    for text in ("", "\n\n", "# only a comment\n   \n"):
        manifest = root / "m.jsonl"
        manifest.write_text(text)
        with pytest.raises(ManifestError) as info:
            load_manifest(manifest)
        assert info.value.problems == (Problem(0, "", "the manifest holds no job"),)
        assert (
            str(info.value)
            == f"{manifest}: 1 problem, nothing was run:\n  the manifest holds no job"
        )


def test_a_manifest_of_bad_lines_is_not_also_empty(root):
    assert problems(write(root, "nope")) == [(1, "", "not valid JSON: Expecting value (column 1)")]


def test_a_byte_order_mark_is_not_part_of_line_one(root):
    plain = write(root, line(id="a", output="one.mp4"))
    marked = root / "marked.jsonl"
    marked.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert load_manifest(marked) == load_manifest(plain)


def test_a_manifest_that_cannot_be_read(root):
    missing = root / "none.jsonl"
    with pytest.raises(InputError) as info:
        load_manifest(missing)
    assert type(info.value) is InputError
    assert str(info.value) == (
        f"cannot read the manifest {str(missing)!r}: [Errno 2] No such file or directory: "
        f"{str(missing)!r}"
    )
    binary = root / "bin.jsonl"
    binary.write_bytes(b"\xff\xfe{}\n")
    with pytest.raises(InputError) as info:
        load_manifest(binary)
    assert type(info.value) is InputError
    assert str(info.value) == (
        f"cannot read the manifest {str(binary)!r}: 'utf-8' codec can't decode byte 0xff in "
        "position 0: invalid start byte"
    )
    for path, kind in [(root / "tracks", "a folder"), ("/dev/zero", "a character device")]:
        with pytest.raises(InputError) as info:
            load_manifest(path)
        assert str(info.value) == (
            f"cannot read the manifest {str(path)!r}: it is {kind}, not a regular file"
        )


def test_a_manifest_that_is_a_fifo_is_refused_not_waited_for(root):
    # it blocked for ever (a reader waits for a writer that never comes)
    fifo = root / "m.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match=r"it is a FIFO \(named pipe\), not a regular file$"):
        load_manifest(fifo)


def test_ids_and_outputs_are_unique(root):
    manifest = write(
        root,
        line(id="a", output="one.mp4"),
        line(id="b", output="two.mp4"),
        line(id="a", output="three.mp4"),
        line(id="c", output="ONE.mp4"),  # the same file on a case-insensitive file system
        line(id="a", output="./two.mp4"),  # the same path as line 2's, written otherwise
        line(id=1, output="y.mp4"),
        line(id="1", output="z.mp4"),  # ids are compared as the strings they become
        line(id="two.mp4", output="w.mp4"),  # an id may equal another line's output
    )
    assert problems(manifest) == [
        (3, "id", "'a' is already line 1's id"),
        (4, "output", "'ONE.mp4' is already line 1's output"),
        (5, "id", "'a' is already line 1's id"),
        (5, "output", "'two.mp4' is already line 2's output"),
        (7, "id", "'1' is already line 6's id"),
    ]


def test_the_id_defaults_to_the_output_so_both_repeat(root):
    manifest = write(root, line(output="o.mp4"), "", line(output="o.mp4"))
    assert problems(manifest) == [
        (3, "id", "'o.mp4' is already line 1's id"),
        (3, "output", "'o.mp4' is already line 1's output"),
    ]


def test_a_bad_line_takes_no_id_or_output(root):
    # only checked lines are compared: a bad line's id is not "already" anyone's
    manifest = write(root, line(id="a", output="o.avi"), line(id="a", output="o.mp4"))
    assert [p[:2] for p in problems(manifest)] == [(1, "output")]


def test_every_line_is_checked_and_problems_come_in_line_order(root):
    manifest = write(
        root,
        line(output="a.mp4", options={"fps": 0}),
        line(output="b.mp4"),
        "oops",
        line(output="c.mp4", bases="faces/empty"),
    )
    assert [p[:2] for p in problems(manifest)] == [(1, "options.fps"), (3, ""), (4, "bases")]


def test_jobs_come_in_manifest_order(root):
    outputs = [f"c{i}.mp4" for i in (3, 1, 2)]
    manifest = write(root, *(line(output=o) for o in outputs))
    jobs = load_manifest(manifest)
    assert [(j.output, j.line) for j in jobs] == [("c3.mp4", 1), ("c1.mp4", 2), ("c2.mp4", 3)]


def test_defaults_merge_under_each_lines_options(root):
    manifest = write(
        root,
        line(output="a.mp4"),
        line(output="b.mp4", options={"crf": 30, "preset": "slow"}),
    )
    a, b = load_manifest(manifest, {"preset": "ultrafast", "fps": 12})
    assert a.options == Options(preset="ultrafast", fps=12.0)
    assert b.options == Options(preset="slow", fps=12.0, crf=30.0)
    a, _ = load_manifest(manifest, Options(method="paper"))
    assert a.options == Options(method="paper")
    a, _ = load_manifest(manifest, None)
    assert a.options == Options()
    a, _ = load_manifest(manifest, {})
    assert a.options == Options()


def test_default_paths_are_relative_to_the_current_folder(root, tmp_path_factory, monkeypatch):
    here = tmp_path_factory.mktemp("here")
    (here / "sound.wav").write_bytes(b"RIFF")
    monkeypatch.chdir(here)
    manifest = write(
        root, line(output="a.mp4"), line(output="b.mp4", options={"audio": "sound.wav"})
    )
    a, b = load_manifest(manifest, {"audio": "sound.wav"})
    assert a.options.audio == here / "sound.wav"
    assert b.options.audio == root / "sound.wav"  # a line's: the manifest's folder


def test_bad_defaults_are_refused_before_the_lines(root):
    manifest = write(root, "not json")
    with pytest.raises(InputError) as info:
        load_manifest(manifest, {"fps": "x", "crf": 99, "presett": "fast"})
    assert type(info.value) is InputError
    assert str(info.value) == (
        "defaults: fps: fps must be a number of frames per second, got 'x'; crf: crf must be "
        "in 0-51, got 99; "
        f"presett: unknown 'presett' (did you mean 'preset'?); known: {KNOWN_OPTIONS}"
    )


def test_the_error_names_the_manifest(root):
    manifest = write(root, "nope")
    with pytest.raises(ManifestError) as info:
        load_manifest(str(manifest))
    assert info.value.path == manifest
    assert str(info.value) == (
        f"{manifest}: 1 problem, nothing was run:\n  line 1: not valid JSON: Expecting value "
        "(column 1)"
    )


# --------------------------------------------------------------------------- run.py


def _summary(**changes) -> batch_run.BatchSummary:
    values = dict(
        total=3, done=3, failed=0, skipped=0, seconds=1.0, startup_seconds=None,
        running_seconds=None, frames=0, engine="local", workers=0, threads=0,
        results=Path("r.jsonl"), failures=(),
    )  # fmt: skip
    values.update(changes)
    return batch_run.BatchSummary(**values)


def test_summary_ok_when_nothing_failed():
    assert _summary().ok is True
    assert _summary(done=2, failed=1).ok is False
    assert _summary(done=0, skipped=3).ok is True


def test_usable_cpus(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    # the affinity mask, where there is one: the CPUs this process may use, not the machine's
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 3, 5}, raising=False)
    assert batch_run.usable_cpus() == 3
    monkeypatch.delattr(os, "sched_getaffinity")
    assert batch_run.usable_cpus() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert batch_run.usable_cpus() == 1


def test_default_threads_share_the_cores(monkeypatch):
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    assert batch_run.default_threads(1, 8) == 8
    assert batch_run.default_threads(2, 8) == 4
    assert batch_run.default_threads(3, 8) == 2  # rounded down: never more threads than cores
    assert batch_run.default_threads(8, 8) == 1
    assert batch_run.default_threads(9, 8) == 1  # at least one
    assert batch_run.default_threads(0, 8) == 8  # no workers counts as one
    monkeypatch.setattr(batch_run, "usable_cpus", lambda: 6)
    assert batch_run.default_threads(2) == 3
    assert batch_run.default_threads(2, 0) == 3  # no cores given: this machine's


@pytest.mark.parametrize(("text", "threads"), [("5", 5), (" 3 ", 3), ("1", 1), ("12", 12)])
def test_lp_num_threads_wins(monkeypatch, text, threads):
    monkeypatch.setenv("LP_NUM_THREADS", text)
    assert batch_run.default_threads(4, 8) == threads


@pytest.mark.parametrize("text", ["", "0", "-2", "abc", "2.5", "²", "00"])
def test_a_useless_lp_num_threads_is_ignored(monkeypatch, text):
    monkeypatch.setenv("LP_NUM_THREADS", text)
    assert batch_run.default_threads(4, 8) == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"engine": "spark"}, "engine must be one of local, ray, got 'spark'"),
        ({"address": "10.0.0.1:6379"}, "address='10.0.0.1:6379' needs engine='ray'"),
        ({"jobs": 0}, "jobs=0: give a whole number >= 1"),
        ({"jobs": -1}, "jobs=-1: give a whole number >= 1"),
        ({"jobs": True}, "jobs=True: give a whole number >= 1"),
        ({"jobs": 2.0}, "jobs=2.0: give a whole number >= 1"),
        ({"jobs": "2"}, "jobs='2': give a whole number >= 1"),
        ({"threads": 0}, "threads=0: give a whole number >= 1"),
        ({"threads": False}, "threads=False: give a whole number >= 1"),
    ],
)
def test_run_refuses_bad_arguments_first(tmp_path, kwargs, message):
    # checked before the manifest is read (this one does not exist)
    with pytest.raises(InputError) as info:
        batch_run.run(tmp_path / "none.jsonl", tmp_path / "out", **kwargs)
    assert str(info.value) == message


@pytest.mark.parametrize(
    "kwargs", [{"jobs": 1}, {"threads": 1}, {"address": ""}, {"engine": "ray", "address": "x:1"}]
)
def test_run_accepts_good_arguments(tmp_path, kwargs):
    # they pass: the next fault is the missing manifest
    with pytest.raises(InputError, match=r"^cannot read the manifest "):
        batch_run.run(tmp_path / "none.jsonl", tmp_path / "out", **kwargs)


def test_run_refuses_an_outdir_that_is_a_file(root):
    manifest = write(root, line())
    (root / "out").write_text("")
    with pytest.raises(InputError) as info:
        batch_run.run(manifest, root / "out")
    assert str(info.value) == f"outdir {str(root / 'out')!r} exists and is not a folder"


def test_run_refuses_outputs_over_inputs(root):
    (root / "in").mkdir()
    (root / "in" / "clip.mp4").write_text("{}")  # a track (any name) where a video would go
    (root / "in" / "s.mkv").write_bytes(b"")
    (root / "o" / "folder.mp4").mkdir(parents=True)
    (root / "faces" / "fake" / "clip.mp4").write_text("{}")  # a track in a base set
    (root / "faces" / "fake" / "dir.mp4").mkdir()
    manifest = write(
        root,
        line(output="fine.mp4"),
        line(output="in/clip.mp4", track="in/clip.mp4"),
        line(output="in/s.mkv", options={"audio": "in/s.mkv"}),
        line(output="faces/a/new.mp4"),
        line(output="faces/fake/x/y.mp4", bases="faces/fake/baseset.json"),  # the file's folder
        line(output="faces/b/z.mp4", options={"transfer_from": "faces/b"}),  # a source's
        line(output="o/folder.mp4"),
        line(output="faces/fake/clip.mp4", track="faces/fake/clip.mp4"),  # named once
        line(output="faces/fake/dir.mp4"),  # a folder in a base set: named once
    )
    with pytest.raises(ManifestError) as info:
        batch_run.run(manifest, root, jobs=1)
    assert info.value.path == manifest
    faces = root / "faces"
    assert [(p.line, p.field, p.message) for p in info.value.problems] == [
        (2, "output", f"{q(root / 'in/clip.mp4')} is the input {q(root / 'in/clip.mp4')}"),
        (3, "output", f"{q(root / 'in/s.mkv')} is the input {q(root / 'in/s.mkv')}"),
        (4, "output", f"{q(root / 'faces/a/new.mp4')} is inside the base set {q(faces / 'a')}"),
        (
            5,
            "output",
            f"{q(root / 'faces/fake/x/y.mp4')} is inside the base set {q(root / 'faces/fake')}",
        ),
        (6, "output", f"{q(root / 'faces/b/z.mp4')} is inside the base set {q(root / 'faces/b')}"),
        (
            7,
            "output",
            f"cannot write output {str(root / 'o/folder.mp4')!r}: it is a folder, not a regular "
            "file; lipgl replaces only regular files: choose a file name",
        ),
        (8, "output", f"{q(faces / 'fake/clip.mp4')} is the input {q(faces / 'fake/clip.mp4')}"),
        (
            9,
            "output",
            f"cannot write output {q(faces / 'fake/dir.mp4')}: it is a folder, not a regular "
            "file; lipgl replaces only regular files: choose a file name",
        ),
    ]  # fmt: skip
    assert not (root / "results.jsonl").exists()


@pytest.mark.parametrize(
    ("results", "clash"),
    [
        ("m.jsonl", "is the input {m}"),
        ("t.track.json", "is the input {t}"),  # a job's track: appended lines corrupt it
        ("sound.wav", "is the input {s}"),
        ("faces/a/baseset.json", "is inside the base set {a}"),
        ("faces/a/notes.jsonl", "is inside the base set {a}"),
        ("out/o.mp4", "is the output of the manifest's line 1"),
    ],
)
def test_run_refuses_results_over_an_input_or_an_output(root, results, clash):
    manifest = write(root, line(options={"audio": "sound.wav"}))
    with pytest.raises(InputError) as info:
        batch_run.run(manifest, root / "out", results=root / results)
    names = {"m": manifest, "t": root / "t.track.json", "s": root / "sound.wav"}
    shown = clash.format(a=q(root / "faces/a"), **{k: q(v) for k, v in names.items()})
    assert str(info.value) == (
        f"results {q(root / results)} {shown}; appending to it would destroy it: choose "
        "another results file"
    )
    assert not (root / "out").exists()  # refused before anything was made


def test_run_refuses_outputs_that_leave_outdir_or_meet_through_links(root, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    out = root / "out"
    (out / "real").mkdir(parents=True)
    (out / "esc").symlink_to(elsewhere, target_is_directory=True)
    (out / "same").symlink_to(out / "real", target_is_directory=True)
    manifest = write(
        root,
        line(output="esc/x.mp4"),
        line(output="real/y.mp4"),
        line(output="same/y.mp4"),
        line(output="same/z.mp4"),  # through the link, but only one line names it
    )
    with pytest.raises(ManifestError) as info:
        batch_run.run(manifest, out, jobs=1)
    assert [(p.line, p.field, p.message) for p in info.value.problems] == [
        (
            1,
            "output",
            f"{q(out / 'esc/x.mp4')} leaves the output folder through a symbolic link (it is "
            f"{q(elsewhere / 'x.mp4')}); batch writes only inside the output folder",
        ),
        (
            3,
            "output",
            f"{q(out / 'same/y.mp4')} is the same file as line 2's output "
            f"{q(out / 'real/y.mp4')} (through a symbolic link)",
        ),
    ]
    assert not list(elsewhere.iterdir()) and not (out / "results.jsonl").exists()


def test_an_outdir_that_is_a_link_is_followed_as_a_whole(root, monkeypatch):
    # OUTDIR itself may be a link: its outputs are inside it once both are resolved
    (root / "real_out").mkdir()
    (root / "out").symlink_to(root / "real_out", target_is_directory=True)
    monkeypatch.setattr(batch_run, "run_local", _no_engine)
    (root / "real_out" / "o.mp4").write_bytes(b"done")
    summary = batch_run.run(write(root, line()), root / "out", jobs=1)
    assert (summary.total, summary.skipped) == (1, 1)


def q(path: Path) -> str:
    """A path as the messages quote it."""
    return repr(str(path))


def _no_engine(*args, **kwargs):
    raise AssertionError("no job should have run")


def test_run_skips_finished_outputs_without_an_engine(root, monkeypatch):
    monkeypatch.setattr(batch_run, "run_local", _no_engine)
    monkeypatch.setattr(batch_run, "run_ray", _no_engine)
    manifest = write(root, line(id="x", output="x.mp4"), "", line(id="y", output="d/y.mp4"))
    out = root / "out"
    (out / "d").mkdir(parents=True)
    (out / "x.mp4").write_bytes(b"done")
    (out / "d" / "y.mp4").write_bytes(b"done")
    seen, started = [], []
    for engine in ("local", "ray"):
        summary = batch_run.run(
            manifest,
            out,
            engine=engine,
            on_result=seen.append,
            on_start=lambda *a: started.append(a),
        )
        assert summary == batch_run.BatchSummary(
            total=2, done=0, failed=0, skipped=2, seconds=summary.seconds, startup_seconds=None,
            running_seconds=None, frames=0, engine=engine, workers=0, threads=0,
            results=out / "results.jsonl", failures=(),
        )  # fmt: skip
        assert summary.ok and 0 <= summary.seconds < 60
    skipped = [JobResult("x", 1, "skipped", "x.mp4"), JobResult("y", 3, "skipped", "d/y.mp4")]
    assert seen == skipped * 2 and started == []
    records = [json.loads(t) for t in (out / "results.jsonl").read_text().splitlines()]
    assert [{k: r[k] for k in r if k != "finished"} for r in records] == [
        {"id": "x", "line": 1, "status": "skipped", "output": "x.mp4", "frames": 0, "seconds": 0.0,
         "error": None},
        {"id": "y", "line": 3, "status": "skipped", "output": "d/y.mp4", "frames": 0,
         "seconds": 0.0, "error": None},
    ] * 2  # fmt: skip
    assert (out / "x.mp4").read_bytes() == b"done"


def test_run_hands_the_other_jobs_to_the_local_engine(root, monkeypatch):
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    monkeypatch.setattr(batch_run, "usable_cpus", lambda: 8)
    calls = []

    def fake_local(todo, outdir, workers, threads, record, backend=None, on_ready=None):
        calls.append(([j.id for j in todo], outdir, workers, threads, backend))
        on_ready(workers, threads)
        for job in todo:
            if job.id == "bad":
                record(JobResult.failed(job, "BaseSetError: broken", 0.5))
            else:
                record(JobResult(job.id, job.line, "done", job.output, frames=10, seconds=1.0))

    monkeypatch.setattr(batch_run, "run_local", fake_local)
    monkeypatch.setattr(batch_run, "run_ray", _no_engine)
    manifest = write(
        root,
        line(id="old", output="old.mp4"),
        line(id="a", output="a.mp4"),
        line(id="bad", output="bad.mp4"),
        line(id="c", output="c.mp4"),
    )
    out = root / "out"
    out.mkdir()
    (out / "old.mp4").write_bytes(b"done")
    starts, seen = [], []
    summary = batch_run.run(
        manifest, out, backend="egl", on_start=lambda *a: starts.append(a), on_result=seen.append
    )
    # 3 jobs to run on 8 CPUs: 3 workers, 8 // 3 threads each
    assert calls == [(["a", "bad", "c"], out, 3, 2, "egl")]
    assert starts == [(3, 2, 3)]
    assert [(r.id, r.status) for r in seen] == [
        ("old", "skipped"), ("a", "done"), ("bad", "failed"), ("c", "done"),
    ]  # fmt: skip
    assert (summary.total, summary.done, summary.failed, summary.skipped) == (4, 2, 1, 1)
    assert (summary.frames, summary.workers, summary.threads) == (20, 3, 2)
    assert summary.failures == (
        JobResult("bad", 3, "failed", "bad.mp4", 0, 0.5, "BaseSetError: broken"),
    )
    assert not summary.ok and summary.engine == "local"
    assert summary.startup_seconds is not None and summary.running_seconds is not None
    assert 0 <= summary.startup_seconds <= summary.seconds
    assert 0 <= summary.running_seconds <= summary.seconds - summary.startup_seconds
    statuses = [json.loads(t)["status"] for t in (out / "results.jsonl").read_text().splitlines()]
    assert statuses == ["skipped", "done", "failed", "done"]

    # overwrite: every job runs; jobs= and threads= are used as given
    calls.clear()
    batch_run.run(manifest, out, jobs=2, threads=5, overwrite=True, results=root / "r.jsonl")
    assert calls == [(["old", "a", "bad", "c"], out, 2, 5, None)]
    assert len((root / "r.jsonl").read_text().splitlines()) == 4
    calls.clear()
    batch_run.run(manifest, out, jobs=16, overwrite=True)  # never more workers than jobs
    assert calls == [(["old", "a", "bad", "c"], out, 4, 2, None)]


def test_run_hands_the_jobs_to_ray(root, monkeypatch):
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    monkeypatch.setattr(batch_run, "usable_cpus", lambda: 8)
    calls = []

    def fake_ray(todo, outdir, jobs, threads, record, address, backend, on_ready=None):
        calls.append((len(todo), jobs, threads, address, backend))

    monkeypatch.setattr(batch_run, "run_ray", fake_ray)
    monkeypatch.setattr(batch_run, "run_local", _no_engine)
    manifest = write(root, line(id="a", output="a.mp4"), line(id="b", output="b.mp4"))
    summary = batch_run.run(manifest, root / "out", engine="ray")
    assert calls[-1] == (2, None, 4, None, None)  # this machine's 8 CPUs over 2 jobs
    assert summary.startup_seconds is None and summary.running_seconds is None
    batch_run.run(manifest, root / "out", engine="ray", jobs=1, backend="egl")
    assert calls[-1] == (2, 1, 8, None, "egl")
    batch_run.run(manifest, root / "out", engine="ray", address="h:1", jobs=3)
    assert calls[-1] == (2, 3, None, "h:1", None)  # a cluster's CPUs are not this machine's
    batch_run.run(manifest, root / "out", engine="ray", address="h:1", threads=2)
    assert calls[-1] == (2, None, 2, "h:1", None)


def test_skipped_jobs_do_not_count_as_running(root, monkeypatch):
    # workers up, no job ended (yet): a skipped job's time is not the running time
    def fake_ray(todo, outdir, jobs, threads, record, address, backend, on_ready=None):
        on_ready(1, 1)

    monkeypatch.setattr(batch_run, "run_ray", fake_ray)
    manifest = write(root, line(id="a", output="a.mp4"), line(id="b", output="b.mp4"))
    (root / "out").mkdir()
    (root / "out" / "a.mp4").write_bytes(b"done")
    summary = batch_run.run(manifest, root / "out", engine="ray", threads=1)
    assert summary.skipped == 1 and (summary.workers, summary.threads) == (1, 1)
    assert summary.startup_seconds is not None and summary.running_seconds is None


# --------------------------------------------------------------------------- jobs.py


def _job(n: int, bases: str = "/a", source: str | None = None) -> Job:
    options = Options(transfer_from=Path(source)) if source else Options()
    return Job(f"j{n}", n, Path(bases), Path(f"/t{n}.json"), f"o{n}.mp4", options)


def test_job_result_defaults_and_failed():
    result = JobResult("a", 2, "done", "a.mp4")
    assert (result.frames, result.seconds, result.error, result.warnings) == (0, 0.0, None, ())
    job = _job(4)
    assert JobResult.failed(job, "worker process died", 2.5) == JobResult(
        "j4", 4, "failed", "o4.mp4", frames=0, seconds=2.5, error="worker process died"
    )
    assert JobResult.failed(job, "x").seconds == 0.0


def test_job_result_record():
    before = datetime.now(timezone.utc).replace(microsecond=0)
    record = JobResult("a", 2, "done", "d/a.mp4", frames=12, seconds=1.234567).record()
    after = datetime.now(timezone.utc)
    assert list(record) == [
        "id", "line", "status", "output", "frames", "seconds", "error", "finished",
    ]  # fmt: skip
    assert {k: v for k, v in record.items() if k != "finished"} == {
        "id": "a",
        "line": 2,
        "status": "done",
        "output": "d/a.mp4",
        "frames": 12,
        "seconds": 1.2346,
        "error": None,
    }
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", record["finished"])
    assert before <= datetime.fromisoformat(record["finished"]) <= after
    failed = JobResult(
        "b", 3, "failed", "b.mp4", seconds=0.00004, error="E: x", warnings=("k lowered", "w2")
    ).record()
    assert list(failed)[-2:] == ["warnings", "finished"]
    assert failed["warnings"] == ["k lowered", "w2"] and failed["error"] == "E: x"
    assert failed["seconds"] == 0.0
    json.dumps(failed)  # a JSON object as it is


def test_describe_error():
    assert describe_error(InputError("bad\n   value  here")) == "InputError: bad value here"
    assert describe_error(BaseSetError("no bases")) == "BaseSetError: no bases"
    assert describe_error(RenderError("gl\tgone")) == "RenderError: gl gone"
    assert describe_error(FileNotFoundError(2, "No such file", "x.wav")) == (
        "FileNotFoundError: [Errno 2] No such file: 'x.wav'"
    )
    assert describe_error(ValueError("a\nb")) == "ValueError: a b (an internal error)"
    assert describe_error(KeyError("k")) == "KeyError: 'k' (an internal error)"


def test_job_queue_hands_out_by_group():
    a1, a2, a3 = _job(1), _job(2), _job(3)
    b1, b2 = _job(4, "/b"), _job(5, "/b")
    c1 = _job(6, "/a", source="/b")  # bases /a with a transfer: another group
    queue = JobQueue([a1, b1, a2, c1, b2, a3])
    A, B, C = a1.group, b1.group, c1.group
    assert len(queue) == 6
    assert queue.take() is a1  # the first group in manifest order
    assert queue.take(busy=[A]) is b1  # the first group no other worker is on
    assert queue.take(B, busy=[A]) is b2  # a worker keeps to its group
    assert queue.take(B, busy=[A]) is c1  # B is done: the first free group, C
    assert len(queue) == 2
    # every group left is busy: the one with most jobs left
    assert queue.take(C, busy=[A, C]) is a2
    assert queue.take(None, busy=[A]) is a3
    assert len(queue) == 0 and queue.take() is None and queue.take(A) is None


def test_job_queue_helps_the_largest_group_first_in_order_on_ties():
    jobs = [_job(1), _job(2, "/b"), _job(3, "/b"), _job(4, "/c"), _job(5, "/c")]
    queue = JobQueue(jobs)
    busy = [j.group for j in jobs]
    assert queue.take(busy=busy) is jobs[1]  # /b and /c have 2 each: /b comes first
    assert queue.take(busy=busy) is jobs[3]  # now /c has the most
    assert queue.take(busy=busy) is jobs[0]  # a tie of ones: manifest order
    assert queue.take(busy=busy) is jobs[2]
    assert queue.take(busy=busy) is jobs[4]
    assert queue.take(busy=busy) is None


def test_job_queue_put_back_and_drain():
    a1, a2, b1 = _job(1), _job(2), _job(3, "/b")
    queue = JobQueue([a1, a2, b1])
    assert queue.take() is a1
    queue.put_back(a1)
    assert len(queue) == 3
    assert queue.take() is a1  # the next of its group again
    assert queue.take(a1.group) is a2
    queue.put_back(a2)  # its group was emptied: made again, after /b
    assert queue.take() is b1
    queue.put_back(b1)
    assert queue.drain() == [a2, b1]
    assert len(queue) == 0 and queue.take() is None and queue.drain() == []


def test_job_runner_starts_empty(tmp_path):
    runner = JobRunner(str(tmp_path), cache_size=0, backend="egl")
    assert runner.outdir == tmp_path and runner.cache_size == 1 and runner.backend == "egl"
    assert runner.contexts_made == 0
    assert JobRunner(tmp_path).cache_size == 4
    assert JobRunner(tmp_path, cache_size=2.7).cache_size == 2
    runner.close()  # nothing to close


def test_remove_partials_removes_only_that_outputs_temporaries(tmp_path):
    out = tmp_path / "d"
    out.mkdir()
    gone = [out / ".x.mp4.partial-0badf00d.mp4", out / ".x.mp4.partial-"]
    kept = [
        out / "x.mp4",
        out / ".y.mp4.partial-0badf00d.mp4",  # another output's
        out / ".x.mp4.partial",
        out / "x.mp4.partial-0badf00d.mp4",
        out / ".x.mp4.partialx",
        tmp_path / ".x.mp4.partial-0badf00d.mp4",  # another folder's
    ]
    for path in gone + kept:
        path.write_bytes(b"")
    busy = out / ".x.mp4.partial-folder"
    busy.mkdir()  # cannot be unlinked: left, and the others still go
    remove_partials(out / "x.mp4")
    assert [p for p in gone if p.exists()] == []
    assert all(p.exists() for p in kept) and busy.is_dir()
    remove_partials(tmp_path / "missing" / "x.mp4")  # no folder: nothing to do


def test_run_refuses_an_output_over_any_file_a_job_reads(root):
    # the output check sees every input of a job (Job.inputs), not only track and audio:
    # a footage job writing over its own footage would destroy it
    (root / "in").mkdir()
    (root / "in" / "f.mp4").write_bytes(b"")
    (root / "in" / "c.tsv").write_text("0\tA\n")
    manifest = write(
        root,
        line(track=..., cues="in/c.tsv", footage="in/f.mp4", output="in/f.mp4"),
        line(track=..., cues="in/c.tsv", output="ok.mp4"),
    )
    with pytest.raises(ManifestError) as info:
        batch_run.run(manifest, root, jobs=1)
    assert [(p.line, p.field, p.message) for p in info.value.problems] == [
        (1, "output", f"{q(root / 'in/f.mp4')} is the input {q(root / 'in/f.mp4')}"),
    ]
