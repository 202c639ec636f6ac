"""Structure-aware fuzzing of cue files, viseme maps, visemes.json and batch manifests.

Each example takes a valid file (written by lipgl's own writers where it has
them: every cue format of :func:`~lipgl.speech.cues.format_cues`,
:func:`~lipgl.speech.visemes.save_visemes`), mutates it and reads it. JSON files
get tree mutations as in ``test_fuzz.py`` (a value, an element, a key replaced by
a hostile value: huge or tiny numbers, integers of 400 digits, NaN, odd strings);
every file gets text mutations: a number replaced by ``inf``, ``nan``, ``1e12``,
``-0``, 400 or 5000 digits, ``1e-320``; tokens and lines dropped, doubled or
swapped; NUL, odd Unicode, a byte-order mark, CRLF, very long lines, bytes that
are no UTF-8; and for XML broken tags, entity bombs ("billion laughs"), external
entities and deep nesting. Anything but success or a :class:`lipgl.LipglError`
(MemoryError, RecursionError and OverflowError included) is a bug.

CI runs a few hundred examples per reader; ``LIPGL_FUZZ_EXAMPLES=5000`` runs more,
and ``experiments/fuzz_readers.py`` counts the outcomes of a nightly-sized run.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import re
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lipgl.batch.manifest import ManifestError, load_manifest
from lipgl.errors import InputError, LipglError
from lipgl.model.baseset import VISEMES_JSON, BaseSet
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.speech.cues import CUE_FORMATS, format_cues, read_cues
from lipgl.speech.phones import MAX_SECONDS, Phone, SpeechError
from lipgl.speech.visemes import DEFAULT_MAP, RHUBARB_MAP, load_map, load_visemes, save_visemes
from lipgl.testing import tiny_baseset

EXAMPLES = int(os.environ.get("LIPGL_FUZZ_EXAMPLES", "300"))

# --------------------------------------------------------------------------- hostile values

#: Numbers as a text file may spell them.
HOSTILE_NUMBERS = (
    "inf", "-inf", "Infinity", "-Infinity", "nan", "NaN", "-nan", "1e12", "-1e12", "-0",
    "-0.0", "0", "-1", "1e-320", "5e-324", "1e308", "1e400", "-1e400", "9" * 400,
    "-" + "9" * 400, "1" * 5000, "0." + "1" * 5000, "0x10", "1_000", "+1", "00", "1e", ".",
    "1.2.3", "86400", "86400.01", "86399.99", "2e9", "0.04", "٣", "²", "１",
)  # fmt: skip
#: Tokens and characters a text file may hold.
HOSTILE_TOKENS = (
    "", " ", "\t", "\x00", "\ufeff", "\u2028", "\x85", "\r", "\r\n", "\n\n", "#", "x" * 20000,
    "é", "ﬁ", "𝟘", "\u202e", "MohoSwitch1", "<", ">", "&", "&amp;", "&lol9;", "&undefined;",
    "&#0;", "&#x110000;", "]]>", "<!--", "-->", "<![CDATA[", "<mouthCue>", "</mouthCue>",
    "</mouthCues>", "<mouthCues>", '"', "'", "{", "}", "[", "]", ",", ":", "null", "true",
    '"\\ud800"', "\\u0000",
)  # fmt: skip

_NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from(
        [0, 1, -1, 2**31, 2**63, -(2**63), 2**64, 10**19, 10**400, -(10**400), 10**4000]
    ),
    st.sampled_from([1e12, 86400.0, 86400.5, 1e308, 1e-308, 5e-324, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True),
)
_STRINGS = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["", "\x00", "a\x00b", "\ud800", "\ufeff", "..", "../x", "/etc/passwd"]),
    st.sampled_from(["C:\\x", "x" * 300, "NaN", "Infinity", "1e999", "9" * 400, "24x20"]),
    st.sampled_from(["1" * 5000 + "x20", "24x" + "9" * 400, "٣x٣", "1" * 5000]),
    st.sampled_from(["A", "X", "N", "MBP", "joint", "paper", "veryfast", "labels", "a.mp4"]),
)
_SCALARS = st.one_of(st.none(), st.booleans(), _NUMBERS, _STRINGS)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(_STRINGS, inner, max_size=3)
    ),
    max_leaves=8,
)

# --------------------------------------------------------------------------- JSON trees


def _places(node, path=()):
    """Every (container path, key) of a JSON tree."""
    out = []
    if isinstance(node, dict):
        for key, value in node.items():
            out.append((path, key))
            out.extend(_places(value, (*path, key)))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out.append((path, i))
            out.extend(_places(value, (*path, i)))
    return out


def _at(doc, path):
    for step in path:
        doc = doc[step]
    return doc


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


_HOSTILE_JSON_NUMBERS = st.sampled_from(
    [10**400, -(10**400), 10**4000, 2**64, 1e400, -1e400, math.nan, 1e12, -1.0, -0.0, 5e-324]
    + [1e-320, 0, 86400, 86400.5, 1e308]
)


@st.composite
def mutated_tree(draw, doc):
    """``doc`` with one to three places made hostile, replaced, removed, renamed or wrapped."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        places = _places(doc)
        if not places:
            break
        path, key = draw(st.sampled_from(places))
        numbers = [(p, k) for p, k in places if _is_number(_at(doc, p)[k])]
        actions = ["number", "number", "replace", "replace", "delete", "rename", "wrap"]
        action = draw(st.sampled_from(actions if numbers else actions[2:]))
        if action == "number":  # a number of the file made hostile
            path, key = draw(st.sampled_from(numbers))
        parent = _at(doc, path)
        if action == "number":
            parent[key] = draw(_HOSTILE_JSON_NUMBERS)
        elif action == "replace":
            parent[key] = draw(_VALUES)
        elif action == "wrap":
            parent[key] = [parent[key]]
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(_STRINGS)] = parent.pop(key)
        else:
            parent[key] = draw(_VALUES)
    return doc


def _dump(doc) -> str:
    # allow_nan: JSON files in the wild carry NaN and Infinity, which Python's json reads
    return json.dumps(doc, allow_nan=True)


# --------------------------------------------------------------------------- text

_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
_TOKEN = re.compile(_NUMBER + r"|\w+|\s+|.", re.S)
_IS_NUMBER = re.compile(_NUMBER + r"\Z")

_NUMBER_TEXT = st.one_of(
    st.sampled_from(HOSTILE_NUMBERS),
    st.sampled_from(HOSTILE_NUMBERS),
    st.floats().map(repr),
    st.integers(-(10**6), 10**6).map(str),
)
_TOKEN_TEXT = st.one_of(st.sampled_from(HOSTILE_TOKENS), st.text(max_size=8), _NUMBER_TEXT)

#: An XML prologue that expands one reference to 10**9 characters, and one that
#: expands a 50,000-character entity 2,000 times: expat must refuse both.
_LAUGHS = (
    '<!DOCTYPE rhubarbResult [<!ENTITY lol0 "lol">'
    + "".join(f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, 10))
    + "]>"
)
_QUADRATIC = f'<!DOCTYPE rhubarbResult [<!ENTITY lol9 "{"x" * 50000}">]>'
_EXTERNAL = '<!DOCTYPE rhubarbResult [<!ENTITY lol9 SYSTEM "file:///etc/passwd">]>'


def _with_tokens(text: str, draw, change: Callable[[list[str], int], None]) -> str:
    tokens = _TOKEN.findall(text)
    if not tokens:
        return text
    change(tokens, draw(st.integers(0, len(tokens) - 1)))
    return "".join(tokens)


def _text_step(draw, text: str, kind: str) -> str:
    """One text mutation of a file of ``kind`` ("text", "xml" or "json")."""
    actions = ["number", "number", "number", "token", "token", "insert", "delete"]
    actions += ["drop_line", "dup_line", "swap_lines", "truncate", "bom", "newlines"]
    if kind == "xml":
        actions += ["entities", "entities", "deep", "tag"]
    if kind == "json":
        actions += ["deep"]
    action = draw(st.sampled_from(actions))
    if action == "number":
        tokens = _TOKEN.findall(text)
        numbers = [i for i, t in enumerate(tokens) if _IS_NUMBER.match(t)]
        if numbers:
            tokens[draw(st.sampled_from(numbers))] = draw(_NUMBER_TEXT)
            return "".join(tokens)
        action = "token"
    if action == "token":
        return _with_tokens(text, draw, lambda t, i: t.__setitem__(i, draw(_TOKEN_TEXT)))
    if action == "insert":
        return _with_tokens(text, draw, lambda t, i: t.insert(i, draw(_TOKEN_TEXT)))
    if action == "delete":
        return _with_tokens(text, draw, lambda t, i: t.pop(i))
    if action in ("drop_line", "dup_line", "swap_lines"):
        lines = text.split("\n")
        i = draw(st.integers(0, len(lines) - 1))
        if action == "drop_line":
            del lines[i]
        elif action == "dup_line":
            lines.insert(i, lines[i])
        else:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        return "\n".join(lines)
    if action == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if action == "bom":
        return "\ufeff" + text
    if action == "newlines":
        return text.replace("\n", draw(st.sampled_from(["\r\n", "\r", "\u2028", "\x85", "\n\n"])))
    if action == "entities":
        prologue = draw(st.sampled_from([_LAUGHS, _QUADRATIC, _EXTERNAL]))
        reference = "&lol9;" * draw(st.sampled_from([1, 2000]))
        text = re.sub(r">([^<]*)</mouthCue>", f">{reference}</mouthCue>", text, count=1)
        return re.sub(r"<rhubarbResult", prologue + "<rhubarbResult", text, count=1)
    if action == "deep":
        depth = draw(st.sampled_from([40, 1000, 100_000]))
        if kind == "xml":
            nested = "<a>" * depth + "</a>" * depth
            return text.replace("</mouthCues>", nested + "</mouthCues>", 1)
        nested = draw(
            st.sampled_from(["[" * depth + "]" * depth, '{"a":' * depth + "1" + "}" * depth])
        )
        return _with_tokens(text, draw, lambda t, i: t.__setitem__(i, nested))
    # a tag broken or out of place
    tag = draw(st.sampled_from(["<mouthCue", "<mouthCue start='0'>", "</rhubarbResult>", "<x/>"]))
    return _with_tokens(text, draw, lambda t, i: t.insert(i, tag))


@st.composite
def mutated_text(draw, text: str, kind: str = "text") -> bytes:
    """``text`` with one to three text mutations, then maybe a byte-level one, as bytes."""
    for _ in range(draw(st.integers(1, 3))):
        text = _text_step(draw, text, kind)
    data = text.encode("utf-8", "surrogatepass")
    action = draw(st.sampled_from(["none", "none", "none", "bytes", "utf-16", "latin-1"]))
    if action == "bytes":  # bytes that are no UTF-8 (or are, by chance)
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=4)) + data[at:]
    elif action == "utf-16":  # Windows' "Unicode"
        data = text.encode("utf-16", "surrogatepass")
    elif action == "latin-1":
        data = text.encode("latin-1", "replace")
    return data


@st.composite
def mutated_json(draw, doc, dump: Callable[[object], str] = _dump) -> bytes:
    """A JSON file from ``doc``: tree mutations, text mutations, or both."""
    how = draw(st.sampled_from(["tree", "tree", "text", "both"]))
    if how != "text":
        doc = draw(mutated_tree(doc))
    if how == "tree":
        return dump(doc).encode("utf-8", "surrogatepass")
    return draw(mutated_text(dump(doc), "json"))


# --------------------------------------------------------------------------- the readers


@dataclasses.dataclass(frozen=True)
class Reader:
    """A reader under fuzzing: its cases (file contents and arguments) and how to read one."""

    name: str
    cases: st.SearchStrategy
    read: Callable[[object], object]


CUES = [Phone("X", 0.0, 0.12), Phone("B", 0.12, 0.4), Phone("D", 0.4, 0.9), Phone("A", 1.0, 1.3)]
LIPGL_CUES = [Phone("N", 0.0, 0.2), Phone("A", 0.2, 0.5), Phone("O", 0.5, 0.75)]
DAT_RATES = (24.0, 25.0, 30.0, 1.0, 1000.0)


def _manifest_files(folder: Path) -> list[dict]:
    """A base set, a track and a sound in ``folder``, and manifest lines that use them."""
    bases = dataclasses.replace(tiny_baseset(m=3, n=24, size=(24, 20)), scheme="lipgl-fuzz")
    bases.save(folder / "face")
    Track(bases.points[:, :4], [0, 1, 2, 3], 25.0, bases.size).save(folder / "t.track.json")
    (folder / "s.wav").write_bytes(b"RIFF")
    (folder / "c.tsv").write_text("0\tA\n0.5\tX\n")
    (folder / "f.mp4").write_bytes(b"")
    (folder / "m.json").write_text("{}")
    options = {
        "fps": 25, "size": "24x20", "method": "joint", "k": 2, "power": 2.0, "smooth": 0.5,
        "align": True, "crf": 20, "preset": "veryfast", "audio": "s.wav",
        "transfer_from": "face", "transfer": "labels",
    }  # fmt: skip
    return [
        {"id": "j1", "bases": "face", "track": "t.track.json", "output": "a/1.mp4",
         "options": options},
        {"bases": "face/baseset.json", "track": "t.track.json", "output": "2.mkv",
         "options": {"size": [24, 20], "k": 0.9, "fps": None, "transfer": None}},
        {"id": 3, "bases": "face", "track": str(folder / "t.track.json"), "output": "b\\3.mov"},
        # the speech and footage jobs: each driver, with the options only they take
        {"bases": "face", "text": "hello", "lang": "en", "output": "t.mp4",
         "options": {"map": "m.json", "mute": True}},
        {"bases": "face", "audio": "s.wav", "transcript": "hello there", "output": "au.mp4"},
        {"bases": "face", "cues": "c.tsv", "audio": "s.wav", "output": "cu.mp4",
         "options": {"dat_fps": 24}},
        {"bases": "face", "cues": "c.tsv", "footage": "f.mp4", "output": "d.mp4",
         "options": {"loop": "repeat", "track_every": 2, "force": True}},
    ]  # fmt: skip


def _manifest_text(lines) -> str:
    if not isinstance(lines, list):  # the tree mutation replaced the whole list
        return _dump(lines) + "\n"
    return "# jobs\n" + "\n".join(_dump(line) for line in lines) + "\n\n"


def make_readers(folder: Path) -> dict[str, Reader]:
    """The four readers, each reading its cases from a file in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    cue_texts = {fmt: format_cues(CUES, fmt, sound_file="speech.wav") for fmt in CUE_FORMATS}
    cue_texts["dat-lipgl"] = format_cues(LIPGL_CUES, "dat", dat_fps=25)
    cue_texts["dat-preston-blair"] = "MohoSwitch1\n1 rest\n4 MBP\n9 AI\n12 etc\n20 rest\n"
    cue_texts["tsv-comments"] = "# made by hand\n0.00\tX\n\n0.12\tB\n0.40\tX\n"
    cue_texts["plain-lipgl"] = format_cues(LIPGL_CUES, "plain")

    def cue_case(name: str) -> st.SearchStrategy:
        text = cue_texts[name]
        if name == "json":
            content = mutated_json(json.loads(text), lambda doc: json.dumps(doc, indent=2))
        else:
            content = mutated_text(text, "xml" if name == "xml" else "text")
        return st.tuples(content, st.sampled_from(DAT_RATES))

    # each of the five formats as often as the hand-made variants all together
    cue_sources = st.one_of(st.sampled_from(CUE_FORMATS), st.sampled_from(sorted(cue_texts)))
    cue_file = folder / "cues.txt"

    def read_cue_case(case) -> object:
        content, fps = case
        cue_file.write_bytes(content)
        cues, fmt = read_cues(cue_file, dat_fps=fps)
        assert fmt in CUE_FORMATS and cues
        assert all(0 <= c.start < c.end <= MAX_SECONDS for c in cues)
        return cues

    maps = [DEFAULT_MAP, RHUBARB_MAP, {"map": RHUBARB_MAP}, {"AA": {"A": 0.25, "O": 0.75}}]
    map_file = folder / "map.json"

    def read_map_case(content: bytes) -> object:
        map_file.write_bytes(content)
        mapping = load_map(map_file)
        for value in mapping.values():  # what the keyframes do with the weights
            for weight in value.values() if isinstance(value, dict) else ():
                assert math.isfinite(float(weight))
        return mapping

    face = folder / "visemes-face"
    bases = dataclasses.replace(tiny_baseset(m=3, n=24, size=(24, 20)), scheme="lipgl-fuzz")
    bases.save(face)
    loaded = BaseSet.load(face)
    shapes = {
        "p-IY": bases.points[0] + 0.5,
        "c-alveolar": bases.points[1],
        "s-lead": bases.points[2],
    }
    save_visemes(face, shapes, scheme="lipgl-fuzz", source="clip.mp4")
    visemes_doc = json.loads((face / VISEMES_JSON).read_text())

    def read_visemes_case(content: bytes) -> object:
        (face / VISEMES_JSON).write_bytes(content)
        return load_visemes(loaded)

    manifest_lines = _manifest_files(folder)
    manifest_file = folder / "jobs.jsonl"
    manifest_file.write_text(_manifest_text(manifest_lines))
    assert len(load_manifest(manifest_file)) == 7  # the unmutated manifest is valid

    def read_manifest_case(content: bytes) -> object:
        manifest_file.write_bytes(content)
        return load_manifest(manifest_file)

    return {
        "cues": Reader("cues", cue_sources.flatmap(cue_case), read_cue_case),
        "map": Reader("map", st.sampled_from(maps).flatmap(mutated_json), read_map_case),
        "visemes": Reader("visemes", mutated_json(visemes_doc), read_visemes_case),
        "manifest": Reader(
            "manifest", mutated_json(manifest_lines, _manifest_text), read_manifest_case
        ),
    }


# --------------------------------------------------------------------------- the fuzz tests


@pytest.fixture(scope="module")
def readers(tmp_path_factory) -> dict[str, Reader]:
    return make_readers(tmp_path_factory.mktemp("fuzz-readers"))


def _fuzz(reader: Reader, data) -> None:
    case = data.draw(reader.cases)
    try:
        reader.read(case)
    except LipglError:
        pass


_FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
    ],
)


@_FUZZ
@given(data=st.data())
def test_fuzzed_cue_files_read_or_raise_a_lipgl_error(readers, data):
    _fuzz(readers["cues"], data)


@_FUZZ
@given(data=st.data())
def test_fuzzed_viseme_maps_load_or_raise_a_lipgl_error(readers, data):
    _fuzz(readers["map"], data)


@_FUZZ
@given(data=st.data())
def test_fuzzed_visemes_json_loads_or_raises_a_lipgl_error(readers, data):
    _fuzz(readers["visemes"], data)


@_FUZZ
@given(data=st.data())
def test_fuzzed_manifests_load_or_raise_a_lipgl_error(readers, data):
    _fuzz(readers["manifest"], data)


def test_the_unmutated_files_are_read(readers):
    """Each reader's sources are valid: the fuzz starts from files that load."""
    for fmt in CUE_FORMATS:
        text = format_cues(CUES, fmt)
        assert readers["cues"].read((text.encode(), 24.0))
    assert readers["map"].read(_dump(RHUBARB_MAP).encode()) == RHUBARB_MAP


# --------------------------------------------------------------------------- issue #27's cases

HUGE = "9" * 400  # a JSON integer no float holds
LONG = "1" * 5000  # more digits than int() reads


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0 0.5 A\n0.5 O\n", r", line 2: 2 columns, but line 1 has 3$"),
        ("0 A\n0.5 0.9 O\n", r", line 2: 3 columns, but line 1 has 2$"),
        ("0 inf A\n", r": item 0 \('A'\) spans 0\.\.inf s; times must be finite numbers"),
        ("0 1e12 A\n", r": item 0 \('A'\) ends at 1e\+12 s, after 86400 s \(24 h\)"),
        (
            '{"mouthCues": [{"start": 0, "end": ' + HUGE + ', "value": "A"}]}',
            r": item 0 \('A'\) spans 0\.\.inf s; times must be finite numbers",
        ),
        ('{"mouthCues": [{"start": 0, "end": 1, "value": "A"}, 7]}', r"\) in mouthCue 1$"),
        ("[" * 100_000 + "]" * 100_000, r", line 1: expected 2 or 3 columns$"),  # as TSV
        ('{"mouthCues": ' + "[" * 100_000 + "]" * 100_000 + "}", r": not Rhubarb JSON \("),
        ("MohoSwitch1\n1 A\n" + HUGE + " X\n", r", line 3: frame '999999999999'\.\.\. \(400 "),
        ("MohoSwitch1\n1 A\n" + LONG + " X\n", r", line 3: frame '111111111111'\.\.\. "),
    ],
)
def test_issue_27_cue_files_end_in_a_lipgl_error(tmp_path, text, message):
    """Each used to end in IndexError, ValueError, OverflowError, MemoryError or RecursionError."""
    path = tmp_path / "cues.txt"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpeechError) as caught:
        read_cues(path)
    assert str(caught.value).startswith(f"cue file {path}")
    assert re.search(message, str(caught.value)), str(caught.value)


@pytest.mark.parametrize("fmt", CUE_FORMATS)
def test_a_cue_file_with_a_byte_order_mark_is_read(tmp_path, fmt):
    path = tmp_path / "cues.txt"
    path.write_bytes(b"\xef\xbb\xbf" + format_cues(CUES, fmt).replace("\n", "\r\n").encode())
    assert read_cues(path) == read_cues(_written(tmp_path / "plain.txt", format_cues(CUES, fmt)))


def _written(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '{"AA": {"A": ' + HUGE + "}}",
            r": 'AA' gives 'A' a weight of 400 digits; weights must be ",
        ),
        ('{"AA": {"A": NaN}}', r": 'AA' gives 'A' a weight nan; weights must be finite numbers$"),
        ('{"AA": {"A": Infinity}}', r": 'AA' gives 'A' a weight inf; weights must be finite"),
        ('{"AA": {"A": ' + LONG + "}}", r": cannot read it as JSON \(Exceeds the limit"),
        ("[" * 100_000 + "]" * 100_000, r": cannot read it as JSON \("),
    ],
)
def test_issue_27_viseme_maps_end_in_a_lipgl_error(tmp_path, text, message):
    path = _written(tmp_path / "map.json", text)
    with pytest.raises(SpeechError, match=rf"^viseme map {re.escape(str(path))}{message}"):
        load_map(path)


def test_a_viseme_map_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "map.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps({"AA": {"A": 0.5, "O": 0.5}}).encode())
    assert load_map(path) == {"AA": {"A": 0.5, "O": 0.5}}


@pytest.fixture
def learned_face(tmp_path):
    """A base set of the scheme lipgl-fuzz, loaded from its folder, and its visemes.json."""
    bases = dataclasses.replace(tiny_baseset(m=3, n=24, size=(24, 20)), scheme="lipgl-fuzz")
    bases.save(tmp_path / "face")
    return BaseSet.load(tmp_path / "face"), tmp_path / "face" / VISEMES_JSON


POINTS = json.dumps([[1.0, 2.0]] * 24)


def _table(shape: str, scheme: str = '"lipgl-fuzz"') -> str:
    return f'{{"format": "lipgl-visemes", "scheme": {scheme}, "shapes": {{"p-IY": {shape}}}}}'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_table(f"[[{HUGE}, 1]]"), r"viseme 'p-IY' is no list of \[x, y\] points \(int too "),
        (_table("[[1, 2], [3]]"), r"viseme 'p-IY' is no list of \[x, y\] points \("),
        (_table(f"[[{LONG}, 1]]"), r"not a lipgl viseme table \(Exceeds the limit"),
        (_table("[" * 100_000 + "]" * 100_000), r"not a lipgl viseme table \("),
        (
            _table(POINTS, "5"),
            r'"scheme" must be \{"name": \.\.\., "version": \.\.\.\} or "custom"',
        ),
        (_table(POINTS, '"custom"'), r"learned on the scheme 'custom', not the base set's"),
    ],
)
def test_issue_27_visemes_json_ends_in_a_lipgl_error(learned_face, text, message):
    baseset, path = learned_face
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpeechError, match=rf"^{re.escape(str(path))}: {message}"):
        load_visemes(baseset)


def test_a_visemes_json_with_a_byte_order_mark_is_read(learned_face):
    baseset, path = learned_face
    save_visemes(path.parent, {"p-IY": baseset.points[0]}, scheme="lipgl-fuzz")
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert list(load_visemes(baseset)) == ["p-IY"]


@pytest.fixture
def manifest_folder(tmp_path):
    _manifest_files(tmp_path)
    return tmp_path


def _job_line(**options) -> str:
    line = {"bases": "face", "track": "t.track.json", "output": "a.mp4", "options": options}
    return json.dumps(line)


def test_a_manifest_with_a_byte_order_mark_is_read(manifest_folder):
    path = manifest_folder / "jobs.jsonl"
    path.write_bytes(b"\xef\xbb\xbf" + _job_line().encode() + b"\r\n")
    assert [job.output for job in load_manifest(path)] == ["a.mp4"]


def test_a_manifest_k_of_400_digits_ends_in_a_lipgl_error(manifest_folder):
    """Read as the whole number it is (float() would overflow); the fit refuses it."""
    path = _written(manifest_folder / "jobs.jsonl", _job_line(k=10**400) + "\n")
    (job,) = load_manifest(path)
    assert job.options.k == 10**400
    with pytest.raises(InputError, match=r"is out of range: the base shapes support 1\.\.2"):
        ShapeModel.from_baseset(BaseSet.load(job.bases), k=job.options.k, method="joint")


@pytest.mark.parametrize(
    ("options", "field", "message"),
    [
        ({"size": "1" * 5000 + "x20"}, "options.size", 'size must be "WxH" or [W, H] with'),
        ({"crf": float("nan")}, "options.crf", "crf must be a finite number >= 0, got nan"),
        (
            {"fps": -(10**400)},
            "options.fps",
            "fps must be between 0.1 and 1000 frames per second, got "
            + str(-(10**400))[:57]
            + "...",
        ),
    ],
)
def test_issue_27_manifest_values_end_in_a_problem(manifest_folder, options, field, message):
    path = _written(manifest_folder / "jobs.jsonl", _job_line(**options) + "\n")
    with pytest.raises(ManifestError) as caught:
        load_manifest(path)
    ((line, name, text),) = [(p.line, p.field, p.message) for p in caught.value.problems]
    assert (line, name) == (1, field) and text.startswith(message)


@pytest.mark.parametrize(
    ("prologue", "references", "message"),
    [
        (_LAUGHS, 1, "limit on input amplification factor"),
        (_QUADRATIC, 2000, "limit on input amplification factor"),
        (_EXTERNAL, 1, "undefined entity &lol9;"),
    ],
)
def test_xml_entity_bombs_are_refused_not_expanded(tmp_path, prologue, references, message):
    """Billion laughs would expand to 3 GB, the quadratic one to 100 MB: expat stops both."""
    cue = ">" + "&lol9;" * references + "</mouthCue>"
    text = format_cues(CUES, "xml").replace(">X</mouthCue>", cue, 1)
    text = text.replace("<rhubarbResult>", prologue + "<rhubarbResult>", 1)
    path = _written(tmp_path / "cues.xml", text)
    with pytest.raises(
        SpeechError, match=rf"^cue file {re.escape(str(path))}: not XML \({message}"
    ):
        read_cues(path)
