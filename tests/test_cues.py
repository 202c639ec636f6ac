"""Cue files, row by row: every format lipgl writes reads back as the cues written.

lipgl writes and reads three cue formats (``CUE_FORMATS``): Rhubarb Lip Sync's
TSV (``time<TAB>shape``, each cue lasting until the next line, the last line
marking the end), Rhubarb's JSON (``mouthCues``) and a plain 3-column TSV
(``start end label``). A reader that drops or shifts one row (the first, the
last) still yields a non-empty, plausible list, so every test here compares
every cue: label, start and end, exactly. Times are written with two decimals,
so the cues are chosen on a 10 ms grid, where the text round trip is exact.
"""

from __future__ import annotations

import json
import locale
import re
from pathlib import Path

import pytest

from lipgl.speech import Phone, SpeechError
from lipgl.speech.cues import (
    CUE_FORMATS,
    check_cue_labels,
    phones_to_cues,
    read_cues,
    write_cues,
)
from lipgl.speech.visemes import RHUBARB_MAP, RHUBARB_SHAPES

#: Rhubarb shapes, back to back, each with its own length (a shifted row shows).
RHUBARB_CUES = [
    Phone("X", 0.0, 0.12),
    Phone("B", 0.12, 0.2),
    Phone("D", 0.2, 0.47),
    Phone("F", 0.47, 0.53),
    Phone("A", 0.53, 0.9),
    Phone("X", 0.9, 1.31),
]

#: lipgl's labels, not starting at 0 s (a reader that assumes 0 for the first row fails).
LIPGL_CUES = [
    Phone("N", 0.05, 0.25),
    Phone("A", 0.25, 0.6),
    Phone("O", 0.6, 0.72),
    Phone("I", 0.72, 1.1),
]


def _names(fmt: str) -> str:
    return {"rhubarb-tsv": "cues.tsv", "rhubarb-json": "cues.json", "tsv": "cues.tsv"}[fmt]


def test_every_cue_format_is_tested() -> None:
    """A format added to CUE_FORMATS must get a round trip here too."""
    assert set(CUE_FORMATS) == {"rhubarb-tsv", "rhubarb-json", "tsv"}


@pytest.mark.parametrize("fmt", CUE_FORMATS)
def test_written_cues_read_back_exactly(tmp_path: Path, fmt: str) -> None:
    """Written, then read: the same cues, the first and the last included, and the format."""
    for cues in (RHUBARB_CUES, LIPGL_CUES):
        path = write_cues(tmp_path / _names(fmt), cues, fmt)
        back, found = read_cues(path)
        assert found == fmt
        assert back == cues, path.read_text()


def test_rhubarb_tsv_ends_with_the_rest_shape(tmp_path: Path) -> None:
    """The end marker is X for Rhubarb shapes and N (lipgl's rest) otherwise; not a cue."""
    for cues, rest in ((RHUBARB_CUES, "X"), (LIPGL_CUES, "N")):
        path = write_cues(tmp_path / "cues.txt", cues)
        lines = path.read_text().splitlines()
        assert len(lines) == len(cues) + 1 and lines[-1] == f"{cues[-1].end:.2f}\t{rest}"


def test_rhubarb_tsv_as_rhubarb_documents_it(tmp_path: Path) -> None:
    """Rhubarb's README example for "Hi.": each time starts a shape; the last line ends it."""
    path = tmp_path / "hi.tsv"
    path.write_text("0.00\tX\n0.05\tD\n0.27\tC\n0.31\tB\n0.43\tX\n0.47\tX\n")
    cues, found = read_cues(path)
    assert found == "rhubarb-tsv"
    assert cues == [
        Phone("X", 0.0, 0.05),
        Phone("D", 0.05, 0.27),
        Phone("C", 0.27, 0.31),
        Phone("B", 0.31, 0.43),
        Phone("X", 0.43, 0.47),
    ]


def test_three_column_tsv_every_row(tmp_path: Path) -> None:
    """The plain ``start end label`` form, hand-written with spaces, a comment and a blank line."""
    path = tmp_path / "cues.tsv"
    path.write_text("# start end label\n0.10 0.30 N\n\n0.30\t0.55\tA\n0.55 0.80 O\n0.9 1.2 U\n")
    cues, found = read_cues(path)
    assert found == "tsv"
    assert cues == [
        Phone("N", 0.1, 0.3),
        Phone("A", 0.3, 0.55),
        Phone("O", 0.55, 0.8),
        Phone("U", 0.9, 1.2),
    ]


def test_rhubarb_json_as_rhubarb_documents_it(tmp_path: Path) -> None:
    """Rhubarb's JSON layout (metadata, then mouthCues of start/end/value): every cue."""
    doc = {
        "metadata": {"soundFile": "hi.wav", "duration": 0.47},
        "mouthCues": [
            {"start": 0.00, "end": 0.05, "value": "X"},
            {"start": 0.05, "end": 0.27, "value": "D"},
            {"start": 0.27, "end": 0.31, "value": "C"},
            {"start": 0.31, "end": 0.43, "value": "B"},
            {"start": 0.43, "end": 0.47, "value": "X"},
        ],
    }
    path = tmp_path / "hi.json"
    path.write_text(json.dumps(doc, indent=2))
    cues, found = read_cues(path)
    assert found == "rhubarb-json"
    assert cues == [Phone(c["value"], c["start"], c["end"]) for c in doc["mouthCues"]]


def test_each_format_is_written_as_its_tools_read_it(tmp_path: Path) -> None:
    """The exact text of each format: two decimals, Rhubarb's indented JSON with metadata."""
    cues = [Phone("X", 0.0, 0.1234), Phone("D", 0.1234, 0.5), Phone("A", 0.5, 1.3149)]
    rounded = [Phone("X", 0.0, 0.12), Phone("D", 0.12, 0.5), Phone("A", 0.5, 1.31)]
    doc = {
        "metadata": {"soundFile": "", "duration": 1.31},
        "mouthCues": [
            {"start": 0.0, "end": 0.12, "value": "X"},
            {"start": 0.12, "end": 0.5, "value": "D"},
            {"start": 0.5, "end": 1.31, "value": "A"},
        ],
    }
    # the format follows the suffix, whatever its case, unless it is named
    json_path = write_cues(tmp_path / "cues.JSON", cues)
    assert json_path == tmp_path / "cues.JSON"
    assert json.loads(json_path.read_text(encoding="utf-8")) == doc
    assert json_path.read_text(encoding="utf-8") == json.dumps(doc, indent=2) + "\n"
    texts = {
        "rhubarb-tsv": "0.00\tX\n0.12\tD\n0.50\tA\n1.31\tX\n",
        "tsv": "0.00\t0.12\tX\n0.12\t0.50\tD\n0.50\t1.31\tA\n",
    }
    for name, fmt in (("a.txt", None), ("b.tsv", None), ("c.json", "rhubarb-tsv"), ("d", "tsv")):
        path = write_cues(tmp_path / name, cues, fmt)
        assert path.read_text(encoding="utf-8") == texts[fmt or "rhubarb-tsv"], name
    for path in tmp_path.iterdir():
        assert read_cues(path)[0] == rounded, path.name
    # paths as str too
    path = write_cues(str(tmp_path / "e.json"), cues)
    assert path == tmp_path / "e.json" and read_cues(str(path)) == (rounded, "rhubarb-json")


def test_write_cues_refuses_bad_formats_and_cues(tmp_path: Path) -> None:
    """An unknown format is named with the known ones; bad cues are named as ``cues``."""
    with pytest.raises(
        SpeechError,
        match=re.escape("fmt must be one of ['rhubarb-tsv', 'rhubarb-json', 'tsv'], got 'srt'"),
    ):
        write_cues(tmp_path / "cues.srt", RHUBARB_CUES, "srt")
    with pytest.raises(SpeechError, match=r"^cues: nothing to say"):
        write_cues(tmp_path / "cues.tsv", [])
    with pytest.raises(SpeechError, match=r"^cues: item 1 \('B'\) starts at 0\.1 s"):
        write_cues(tmp_path / "cues.json", [Phone("A", 0.0, 0.5), Phone("B", 0.1, 0.6)])
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("bad.json", "{not json", r"cue file .*bad\.json: not Rhubarb JSON \(.+\)$"),
        ("bad.json", '{"mouthCues": [{"start": 0, "end": 1}]}', r": not Rhubarb JSON \('value'\)"),
        ("bad.json", '{"cues": []}', r"cue file .*bad\.json: not Rhubarb JSON \('mouthCues'\)"),
        (
            "order.json",
            '{"mouthCues": [{"start": 0, "end": 0.5, "value": "A"},'
            ' {"start": 0.3, "end": 0.6, "value": "B"}]}',
            r"^cue file .*order\.json: item 1 \('B'\) starts at 0\.3 s, before the previous one"
            r" ends \(0\.5 s\)",
        ),
        (
            "word.tsv",
            "# time shape\n\n0.00 X\n zero  B \n",
            r"^cue file .*word\.tsv, line 4: 'zero  B' is not 'time label' or 'start end label'$",
        ),
        ("four.tsv", "0.0 0.1 0.2 A\n", r"^cue file .*four\.tsv, line 1: expected 2 or 3 columns$"),
        ("one.tsv", "# x\n0.0 X\nA\n", r"^cue file .*one\.tsv, line 3: expected 2 or 3 columns$"),
        (
            "mixed.tsv",
            "0.1 0.3 A\n0.5 B\n",
            r"^cue file .*mixed\.tsv, line 2: 2 columns, but line 1",
        ),
        ("mixed.tsv", "\n0.1 A\n0.3 0.5 B\n", r"line 3: 3 columns, but line 2 has 2$"),
        ("empty.tsv", "# only a comment\n\n   \n", r"^cue file .*empty\.tsv holds no cues$"),
        (
            "same.tsv",
            "0.00 X\n0.10 A\n0.10 B\n0.50 X\n",
            r"^cue file .*same\.tsv, line 2: times out of order \(0\.1 s, then 0\.1 s\)$",
        ),
        (
            "back.tsv",
            "0.00 X\n0.50 A\n0.30 B\n0.60 X\n",
            r"^cue file .*back\.tsv, line 2: times out of order \(0\.5 s, then 0\.3 s\)$",
        ),
        (
            "neg.tsv",
            "-0.5 A\n0.2 X\n",
            r"^cue file .*neg\.tsv: item 0 \('A'\) spans -0\.5\.\.0\.2 s; it must start at >= 0",
        ),
        ("neg1.tsv", "-0.5 A\n", r"^cue file .*neg1\.tsv: item 0 \('A'\) spans -0\.5\.\.-0\.46 s"),
        (
            "plain.tsv",
            "0.1 0.3 A\n0.2 0.5 B\n",
            r"^cue file .*plain\.tsv: item 1 \('B'\) starts at 0\.2 s, before the previous one",
        ),
        ("zero.tsv", "0.1 0.1 A\n", r"^cue file .*zero\.tsv: item 0 \('A'\) spans 0\.1\.\.0\.1 s"),
    ],
)
def test_bad_cue_files_are_named_with_the_line(
    tmp_path: Path, name: str, text: str, message: str
) -> None:
    """Every refusal is a SpeechError naming the file, and the line where there is one."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpeechError, match=message):
        read_cues(path)


def test_an_unreadable_cue_file_is_named(tmp_path: Path) -> None:
    """A missing file, and one that is not UTF-8, are refused naming the file."""
    with pytest.raises(SpeechError, match=r"^cue file .*missing\.tsv: cannot read it \(.+\)$"):
        read_cues(tmp_path / "missing.tsv")
    path = tmp_path / "latin1.tsv"
    path.write_bytes("0.00\tX\n0.50\t\xe9\n".encode("latin-1"))
    with pytest.raises(SpeechError, match=r"latin1\.tsv: cannot read it \(.*utf-8"):
        read_cues(path)


def test_cue_files_are_utf8_whatever_the_locale(tmp_path: Path) -> None:
    """Labels beyond ASCII (a map's own labels) read and write back under an ASCII locale."""
    cues = [Phone("あ", 0.0, 0.2), Phone("ん", 0.2, 0.5)]
    old = locale.setlocale(locale.LC_CTYPE)
    try:
        locale.setlocale(locale.LC_CTYPE, "C")
        for name, fmt in (("a.tsv", "rhubarb-tsv"), ("b.json", "rhubarb-json"), ("c.tsv", "tsv")):
            path = write_cues(tmp_path / name, cues, fmt)
            assert read_cues(path) == (cues, fmt)
    finally:
        locale.setlocale(locale.LC_CTYPE, old)
    assert "あ" in (tmp_path / "a.tsv").read_text(encoding="utf-8")


def test_cue_file_layouts_read(tmp_path: Path) -> None:
    """JSON after blank lines, indented comments, and a Rhubarb file of one line (40 ms)."""
    path = tmp_path / "cues.json"
    doc = {
        "mouthCues": [
            {"start": 0.1, "end": 0.3, "value": "A"},
            {"start": 0.3, "end": 0.7, "value": 5},
        ]
    }
    path.write_text("\n  \n" + json.dumps(doc), encoding="utf-8")
    assert read_cues(path) == ([Phone("A", 0.1, 0.3), Phone("5", 0.3, 0.7)], "rhubarb-json")
    path = tmp_path / "cues.tsv"
    path.write_text("  # time shape\n\t# more\n0.00 X\n0.25 D\n")
    assert read_cues(path) == ([Phone("X", 0.0, 0.25)], "rhubarb-tsv")
    path.write_text("0.50\tB\n")
    assert read_cues(path) == ([Phone("B", 0.5, 0.54)], "rhubarb-tsv")
    path.write_text("# plain\n  # indented\n0.10 0.50 N\n")
    assert read_cues(path) == ([Phone("N", 0.1, 0.5)], "tsv")


def test_check_cue_labels_names_the_unknown_ones() -> None:
    """Known labels pass; unknown ones are named once, sorted, with the map's labels."""
    known = [Phone(label, i * 0.1, i * 0.1 + 0.1) for i, label in enumerate(RHUBARB_SHAPES)]
    assert check_cue_labels(known, RHUBARB_MAP) is None
    bad = [*known, Phone("Z", 1.0, 1.1), Phone("Q", 1.1, 1.2), Phone("Z", 1.2, 1.3)]
    shapes = sorted(RHUBARB_MAP)
    with pytest.raises(
        SpeechError, match=r"^clip\.tsv: unknown cue label\(s\) \['Q', 'Z'\]; the map knows \['A'"
    ):
        check_cue_labels(bad, RHUBARB_MAP, "clip.tsv")
    with pytest.raises(SpeechError) as info:
        check_cue_labels(bad, RHUBARB_MAP)
    assert str(info.value) == (f"cues: unknown cue label(s) ['Q', 'Z']; the map knows {shapes}")
    with pytest.raises(SpeechError, match=r"^clip\.tsv: unknown cue label\(s\) \['A'\]"):
        check_cue_labels(known, {"N": "N", "X": "N", **dict.fromkeys("BCDEFGH", "N")}, "clip.tsv")


def _seq(*spans: tuple[str, float, float]) -> list[Phone]:
    return [Phone(label, start, end) for label, start, end in spans]


def test_phones_to_rhubarb_cues_merge_neighbours() -> None:
    """Rhubarb shapes by default; neighbours of one shape merge, first and last included."""
    phones = _seq(
        ("M", 0.0, 0.1), ("B", 0.1, 0.2), ("AA", 0.2, 0.4), ("SIL", 0.4, 0.5),
        ("AY", 0.5, 0.6), ("AA", 0.6, 0.9), ("F", 0.9, 1.0), ("L", 1.0, 1.1),
    )  # fmt: skip
    expected = _seq(
        ("A", 0.0, 0.2), ("D", 0.2, 0.4), ("X", 0.4, 0.5), ("D", 0.5, 0.9),
        ("G", 0.9, 1.0), ("H", 1.0, 1.1),
    )  # fmt: skip
    assert phones_to_cues(phones) == expected
    assert phones_to_cues(phones, "rhubarb") == expected
    assert phones_to_cues(_seq(("AA", 0.0, 0.2), ("AA", 0.2, 0.3), ("AW", 0.3, 0.5))) == _seq(
        ("D", 0.0, 0.5)
    )


def test_phones_to_lipgl_cues_take_the_nearest_vowel() -> None:
    """A consonant takes the label of the nearest phone with a target (silence is none)."""
    phones = _seq(
        ("SIL", 0.0, 0.1), ("T", 0.1, 0.14), ("AA", 0.14, 0.3), ("IY", 0.3, 0.5),
        ("K", 0.5, 0.55), ("UW", 0.55, 0.8), ("SIL", 0.8, 0.9), ("OW", 0.9, 1.2),
    )  # fmt: skip
    assert phones_to_cues(phones, "lipgl") == _seq(
        ("N", 0.0, 0.1), ("A", 0.1, 0.3), ("I", 0.3, 0.55), ("U", 0.55, 0.8),
        ("N", 0.8, 0.9), ("O", 0.9, 1.2),
    )  # fmt: skip
    assert phones_to_cues(iter(phones), "lipgl") == phones_to_cues(phones, "lipgl")
    # without any vowel: the closed mouth, one cue
    no_vowel = _seq(("SIL", 0.0, 0.2), ("T", 0.2, 0.3), ("K", 0.3, 0.4), ("SIL", 0.4, 0.6))
    assert phones_to_cues(no_vowel, "lipgl") == _seq(("N", 0.0, 0.6))
    assert phones_to_cues(_seq(("S", 0.1, 0.2), ("T", 0.2, 0.3)), "lipgl") == _seq(("N", 0.1, 0.3))


def test_phones_to_cues_refuses_unknown_labels() -> None:
    """An unknown label set, and a phone lipgl's map does not know, are named."""
    phones = _seq(("AA", 0.0, 0.2))
    with pytest.raises(
        SpeechError, match=re.escape("labels must be 'rhubarb' or 'lipgl', got 'arpabet'")
    ):
        phones_to_cues(phones, "arpabet")
    with pytest.raises(SpeechError, match="no entry for 'QQ'"):
        phones_to_cues(_seq(("AA", 0.0, 0.2), ("QQ", 0.2, 0.3)), "lipgl")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0 inf A\n", r"item 0 \('A'\) spans 0\.\.inf s; times must be finite numbers of seconds$"),
        ("0 nan A\n", r"item 0 \('A'\) spans 0\.\.nan s; times must be finite numbers of seconds$"),
        ("0 A\ninf X\n", r"item 0 \('A'\) spans 0\.\.inf s; times must be finite"),
        ("0 1e12 A\n", r"item 0 \('A'\) ends at 1e\+12 s, after 86400 s \(24 h\), the longest"),
        (
            '{"mouthCues": [{"start": 0, "end": 1e400, "value": "A"}]}',
            r"item 0 \('A'\) spans 0\.\.inf s",
        ),
    ],
)
def test_times_past_any_speech_are_refused(tmp_path: Path, text: str, message: str) -> None:
    """Infinite or absurd times (a day and more) would ask for billions of frames."""
    path = tmp_path / "cues.txt"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpeechError, match=rf"^cue file {re.escape(str(path))}: {message}"):
        read_cues(path)
    (tmp_path / "ok.txt").write_text("0 86400 A\n", encoding="utf-8")
    assert read_cues(tmp_path / "ok.txt")[0] == [Phone("A", 0.0, 86400.0)]
