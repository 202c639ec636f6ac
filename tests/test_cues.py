"""Cue files, row by row: every format lipgl writes reads back as the cues written.

lipgl writes and reads five cue formats (``CUE_FORMATS``): Rhubarb Lip Sync's
four — TSV (``time<TAB>shape``, each cue lasting until the next line, the last
line marking the end), XML and JSON (``mouthCues``), Moho's switch DAT (frame
numbers) — and a plain 3-column TSV (``start end label``). The expected texts
below are Rhubarb's documented layouts, written out by hand. A reader that drops
or shifts one row (the first, the last) still yields a non-empty, plausible
list, so every test here compares every cue: label, start and end, exactly.
Times are written with two decimals, so the cues are chosen on a 10 ms grid
(DAT's: Moho's 24 fps frames), where the text round trip is exact.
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
    cue_format_of,
    format_cues,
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
    return {
        "tsv": "cues.tsv",
        "xml": "cues.xml",
        "json": "cues.json",
        "dat": "cues.dat",
        "plain": "cues.tsv",
    }[fmt]


def test_every_cue_format_is_tested() -> None:
    """A format added to CUE_FORMATS must get a round trip here too."""
    assert set(CUE_FORMATS) == {"tsv", "xml", "json", "dat", "plain"}


#: Cues on Moho's 24 fps frame grid, the only times a .dat file can hold.
DAT_CUES = [
    Phone("X", 0 / 24, 3 / 24),
    Phone("B", 3 / 24, 5 / 24),
    Phone("D", 5 / 24, 11 / 24),
    Phone("A", 11 / 24, 12 / 24),
    Phone("X", 12 / 24, 31 / 24),
]


@pytest.mark.parametrize("fmt", CUE_FORMATS)
def test_written_cues_read_back_exactly(tmp_path: Path, fmt: str) -> None:
    """Written, then read: the same cues, the first and the last included, and the format."""
    for cues in (DAT_CUES,) if fmt == "dat" else (RHUBARB_CUES, LIPGL_CUES):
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
    assert found == "tsv"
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
    assert found == "plain"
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
    assert found == "json"
    assert cues == [Phone(c["value"], c["start"], c["end"]) for c in doc["mouthCues"]]


def test_each_format_is_written_as_its_tools_read_it(tmp_path: Path) -> None:
    """The exact text of each format, laid out as Rhubarb's exporters write it."""
    cues = [Phone("X", 0.0, 0.1234), Phone("D", 0.1234, 0.5), Phone("A", 0.5, 1.3149)]
    rounded = [Phone("X", 0.0, 0.12), Phone("D", 0.12, 0.5), Phone("A", 0.5, 1.31)]
    sound = tmp_path / "hi & bye.wav"  # absolute in the metadata, escaped for each format
    texts = {
        "tsv": "0.00\tX\n0.12\tD\n0.50\tA\n1.31\tX\n",
        "plain": "0.00\t0.12\tX\n0.12\t0.50\tD\n0.50\t1.31\tA\n",
        "json": (
            "{\n"
            '  "metadata": {\n'
            f'    "soundFile": "{tmp_path}/hi & bye.wav",\n'
            '    "duration": 1.31\n'
            "  },\n"
            '  "mouthCues": [\n'
            '    { "start": 0.00, "end": 0.12, "value": "X" },\n'
            '    { "start": 0.12, "end": 0.50, "value": "D" },\n'
            '    { "start": 0.50, "end": 1.31, "value": "A" }\n'
            "  ]\n"
            "}\n"
        ),
        "xml": (
            '<?xml version="1.0" encoding="utf-8"?>\n'
            "<rhubarbResult>\n"
            "  <metadata>\n"
            f"    <soundFile>{tmp_path}/hi &amp; bye.wav</soundFile>\n"
            "    <duration>1.31</duration>\n"
            "  </metadata>\n"
            "  <mouthCues>\n"
            '    <mouthCue start="0.00" end="0.12">X</mouthCue>\n'
            '    <mouthCue start="0.12" end="0.50">D</mouthCue>\n'
            '    <mouthCue start="0.50" end="1.31">A</mouthCue>\n'
            "  </mouthCues>\n"
            "</rhubarbResult>\n"
        ),
        # frames from 1 at 24 fps: 0.1234 s is frame 3, 0.5 s frame 13, the end 32
        "dat": "MohoSwitch1\n1 X\n3 D\n13 A\n32 X\n",
    }
    # the format follows the suffix, whatever its case, unless it is named
    named = {
        "a.txt": None, "b.tsv": None, "c.JSON": None, "d.Xml": None, "e.dat": None,
        "f.json": "tsv", "g": "plain", "h.txt": "xml",
    }  # fmt: skip
    found = {"a.txt": "tsv", "b.tsv": "tsv", "c.JSON": "json", "d.Xml": "xml", "e.dat": "dat"}
    for name, fmt in named.items():
        path = write_cues(tmp_path / name, cues, fmt, sound_file=sound)
        assert path == tmp_path / name
        assert path.read_text(encoding="utf-8") == texts[fmt or found[name]], name
        back, got = read_cues(path)
        assert got == (fmt or found[name])
        if got == "dat":
            assert back == [
                Phone("X", 0.0, 2 / 24),
                Phone("D", 2 / 24, 0.5),
                Phone("A", 0.5, 31 / 24),
            ]
        else:
            assert back == rounded, name
    assert json.loads(texts["json"])["metadata"]["soundFile"] == str(sound)
    # without a sound file the metadata names none, as an empty string
    path = write_cues(str(tmp_path / "i.json"), cues)
    assert json.loads(path.read_text())["metadata"] == {"soundFile": "", "duration": 1.31}
    assert read_cues(str(path)) == (rounded, "json")


def test_dat_as_rhubarb_writes_it(tmp_path: Path) -> None:
    """Moho's switch file: a cue on the frame of the one before is dropped (one shape a
    frame), the end comes at least a frame after the last cue, at the frame rate asked."""
    cues = [Phone("X", 0.0, 0.01), Phone("B", 0.01, 0.1), Phone("C", 0.1, 0.11)]
    assert format_cues(cues, "dat") == "MohoSwitch1\n1 X\n3 C\n4 X\n"
    assert format_cues(cues, "dat", dat_fps=100) == "MohoSwitch1\n1 X\n2 B\n11 C\n12 X\n"
    # 0.7 s at 30 fps is frame 22, though 0.7 * 30 is 20.999999999999996 in binary
    assert format_cues([Phone("A", 0.7, 1.0)], "dat", dat_fps=30) == "MohoSwitch1\n22 A\n31 X\n"
    assert format_cues([Phone("N", 0.0, 0.5)], "dat") == "MohoSwitch1\n1 N\n13 N\n"
    with pytest.raises(
        SpeechError, match=r"^dat_fps must be a frame rate from 1 to 1000 fps, got 0"
    ):
        format_cues(cues, "dat", dat_fps=0)


@pytest.mark.parametrize("fps", [1, 1.0, 24, 1000, 1000.0])
def test_dat_frame_rates_from_1_to_1000_are_taken(tmp_path: Path, fps: float) -> None:
    text = format_cues([Phone("A", 0.0, 2.0)], "dat", dat_fps=fps)
    assert text == f"MohoSwitch1\n1 A\n{1 + int(2 * fps)} X\n"
    path = write_cues(tmp_path / "a.dat", [Phone("A", 0.0, 2.0)], dat_fps=fps)
    assert path.read_text() == text  # write_cues passes the rate on
    assert read_cues(path, dat_fps=fps)[0] == [Phone("A", 0.0, 2.0)]


@pytest.mark.parametrize("fps", [0.999, 1000.001, 0, -24, float("nan"), float("inf"), "24", None])
def test_dat_frame_rates_outside_1_to_1000_are_refused(tmp_path: Path, fps) -> None:
    message = rf"^dat_fps must be a frame rate from 1 to 1000 fps, got {re.escape(repr(fps))}$"
    with pytest.raises(SpeechError, match=message):
        format_cues([Phone("A", 0.0, 2.0)], "dat", dat_fps=fps)
    (tmp_path / "a.dat").write_text("MohoSwitch1\n1 A\n5 X\n")
    with pytest.raises(SpeechError, match=message):
        read_cues(tmp_path / "a.dat", dat_fps=fps)


def test_the_shortest_dat_and_its_times_checked(tmp_path: Path) -> None:
    """One cue and the end line is a whole file; its times are checked like any cue's."""
    path = tmp_path / "short.dat"
    path.write_text("MohoSwitch1\n1 A\n5 X\n")
    assert read_cues(path) == ([Phone("A", 0.0, 4 / 24)], "dat")
    path.write_text("\ufeffMohoSwitch1\n1 A\n3000000 X\n")  # with a BOM, as Windows tools write
    with pytest.raises(SpeechError) as caught:
        read_cues(path)
    assert str(caught.value) == (
        f"cue file {path}: item 0 ('A') ends at 125000 s, after 86400 s (24 h), the longest "
        "speech lipgl animates"
    )


def test_dat_files_read_with_their_frame_rate_and_preston_blair_names(tmp_path: Path) -> None:
    """Frame numbers count from 1; Rhubarb's Preston Blair names are its letters."""
    path = tmp_path / "moho.dat"
    path.write_text("MohoSwitch1\n1 rest\n5 MBP\n9 etc\n12 AI\n20 E\n30 rest\n")
    assert read_cues(path, dat_fps=10) == (
        [
            Phone("X", 0.0, 0.4),
            Phone("A", 0.4, 0.8),
            Phone("B", 0.8, 1.1),
            Phone("D", 1.1, 1.9),
            Phone("C", 1.9, 2.9),
        ],
        "dat",
    )
    cues, fmt = read_cues(path)  # 24 fps, Rhubarb's default
    assert fmt == "dat" and cues[1] == Phone("A", 4 / 24, 8 / 24) and cues[-1].end == 29 / 24
    names = "MohoSwitch1\n" + "".join(
        f"{i + 1} {name}\n" for i, name in enumerate(["O", "U", "FV", "L", "X"])
    )
    path.write_text(names)
    assert [c.label for c in read_cues(path)[0]] == ["E", "F", "G", "H"]


def test_xml_as_rhubarb_documents_it(tmp_path: Path) -> None:
    """Rhubarb's README example in XML, with its metadata, read cue by cue."""
    path = tmp_path / "hi.xml"
    path.write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n<rhubarbResult>\n  <metadata>\n'
        "    <soundFile>C:\\Users\\Daniel\\Desktop\\av\\hi.wav</soundFile>\n"
        "    <duration>0.47</duration>\n  </metadata>\n  <mouthCues>\n"
        '    <mouthCue start="0.00" end="0.05">X</mouthCue>\n'
        '    <mouthCue start="0.05" end="0.27">D</mouthCue>\n'
        '    <mouthCue start="0.27" end="0.31">C</mouthCue>\n'
        '    <mouthCue start="0.31" end="0.43">B</mouthCue>\n'
        '    <mouthCue start="0.43" end="0.47">X</mouthCue>\n'
        "  </mouthCues>\n</rhubarbResult>\n"
    )
    assert read_cues(path) == (
        [
            Phone("X", 0.0, 0.05),
            Phone("D", 0.05, 0.27),
            Phone("C", 0.27, 0.31),
            Phone("B", 0.31, 0.43),
            Phone("X", 0.43, 0.47),
        ],
        "xml",
    )


#: Bad DAT and XML cue files: (name, text, the message after "cue file PATH").
_BAD_DAT_XML = [
    (
        "bad.dat",
        "MohoSwitch1\n1 X\n",
        r": a Moho switch file needs a cue and the end line, found 1 line\(s\) of cues$",
    ),
    (
        "bad.dat",
        "MohoSwitch1\n",
        r": a Moho switch file needs a cue and the end line, found 0 line\(s\)",
    ),
    (
        "bad.dat",
        "MohoSwitch1\n1 X\n0 A\n",
        r", line 3: '0 A' is not 'FRAME SHAPE' \(a frame number",
    ),
    ("bad.dat", "MohoSwitch1\n1 X\n1.5 A\n", r", line 3: '1\.5 A' is not 'FRAME SHAPE'"),
    ("bad.dat", "MohoSwitch1\n1 X\n\u00b2 A\n", r", line 3: '\u00b2 A' is not 'FRAME SHAPE'"),
    ("bad.dat", "MohoSwitch1\n1 X\n4\n", r", line 3: '4' is not 'FRAME SHAPE'"),
    ("bad.dat", "MohoSwitch1\n1 X Y\n", r", line 2: '1 X Y' is not 'FRAME SHAPE'"),
    ("bad.dat", "MohoSwitch1\n1 X\nMohoSwitch1\n", r", line 3: 'MohoSwitch1' is not"),
    (
        "bad.dat",
        "MohoSwitch1\n5 X\n3 A\n",
        r", line 3: frame 3 does not come after frame 5 \(line 2\)$",
    ),
    (
        "bad.dat",
        "MohoSwitch1\n5 X\n5 A\n",
        r", line 3: frame 5 does not come after frame 5 \(line 2\)$",
    ),
    ("bad.xml", "<rhubarbResult><mouthCues>", r": not XML \(.+\)$"),
    (
        "bad.xml",
        "<cues><mouthCues/></cues>",
        r": not Rhubarb XML \(a <rhubarbResult> with <mouthCues> expected, found <cues>\)$",
    ),
    ("bad.xml", "<rhubarbResult/>", r": not Rhubarb XML .*found <rhubarbResult>\)$"),
    (
        "bad.xml",
        '<rhubarbResult><mouthCues><mouthCue start="0" end="1">A</mouthCue>'
        '<mouthCue start="1">B</mouthCue></mouthCues></rhubarbResult>',
        r": mouthCue 1 needs start and end times in seconds, got start='1' end=None$",
    ),
    (
        "bad.xml",
        '<rhubarbResult><mouthCues><mouthCue start="zero" end="1">A</mouthCue>'
        "</mouthCues></rhubarbResult>",
        r": mouthCue 0 needs start and end times .* got start='zero' end='1'$",
    ),
    (
        "bad.xml",
        '<rhubarbResult><mouthCues><mouthCue start="0" end="1">A</mouthCue>'
        '<mouthCue start="1" end="2"> </mouthCue></mouthCues></rhubarbResult>',
        r": mouthCue 1 has no shape$",
    ),
    (
        "bad.xml",
        '<rhubarbResult><mouthCues><mouthCue start="0" end="1"/></mouthCues></rhubarbResult>',
        r": mouthCue 0 has no shape$",
    ),
    (
        "bad.xml",
        '<rhubarbResult><mouthCues><mouthCue start="0.5" end="1">A</mouthCue>'
        '<mouthCue start="0.2" end="2">B</mouthCue></mouthCues></rhubarbResult>',
        r": item 1 \('B'\) starts at 0\.2 s, before the previous one",
    ),
    ("bad.xml", "<rhubarbResult><mouthCues/></rhubarbResult>", r": nothing to say"),
]


def test_an_unknown_suffix_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    """Without a named format the suffix decides; one that names none is refused."""
    for name, shown in (("cues.srt", "its suffix '.srt'"), ("cues", "it has no suffix, which")):
        with pytest.raises(SpeechError) as caught:
            write_cues(tmp_path / name, RHUBARB_CUES)
        assert str(caught.value) == (
            f"cannot tell the cue format of {str(tmp_path / name)!r}: {shown} is not one of "
            ".tsv .txt .xml .json .dat; name the format with fmt= (one of tsv, xml, json, dat, "
            "plain)"
        )
    assert [cue_format_of(f"a{s}") for s in (".tsv", ".TXT", ".xml", ".json", ".Dat")] == [
        "tsv", "tsv", "xml", "json", "dat",
    ]  # fmt: skip
    assert not list(tmp_path.iterdir())


def test_write_cues_refuses_bad_formats_and_cues(tmp_path: Path) -> None:
    """An unknown format is named with the known ones; bad cues are named as ``cues``."""
    with pytest.raises(
        SpeechError,
        match=re.escape("fmt must be one of ['tsv', 'xml', 'json', 'dat', 'plain'], got 'srt'"),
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
    ]
    + [
        (name, text, rf"^cue file .*{re.escape(name)}{message}")
        for name, text, message in _BAD_DAT_XML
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
        for name, fmt in (
            ("a.tsv", "tsv"), ("b.json", "json"), ("c.tsv", "plain"), ("d.xml", "xml"),
        ):  # fmt: skip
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
    assert read_cues(path) == ([Phone("A", 0.1, 0.3), Phone("5", 0.3, 0.7)], "json")
    path = tmp_path / "cues.tsv"
    path.write_text("  # time shape\n\t# more\n0.00 X\n0.25 D\n")
    assert read_cues(path) == ([Phone("X", 0.0, 0.25)], "tsv")
    path.write_text("0.50\tB\n")
    assert read_cues(path) == ([Phone("B", 0.5, 0.54)], "tsv")
    path.write_text("# plain\n  # indented\n0.10 0.50 N\n")
    assert read_cues(path) == ([Phone("N", 0.1, 0.5)], "plain")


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
