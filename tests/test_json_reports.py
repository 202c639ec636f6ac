"""``--json FILE`` on every command that reports figures (issue #26: only eval and transfer had it).

Each report holds the figures the command prints, checked here against what the
command made; the file is checked before any work, like every other output.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from lipgl.cli.main import main
from lipgl.demo import demo_dir
from lipgl.model.baseset import BaseSet
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.video import probe

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA") or REPO.parent / "shared" / "data")
FACE = demo_dir() / "face_a"


def _report(path: Path) -> dict:
    return json.loads(path.read_text())


def test_pca_reports_its_table(tmp_path):
    out = tmp_path / "pca.json"
    assert main(["pca", str(FACE), "--method", "joint", "--json", str(out), "-q"]) == 0
    doc = _report(out)
    rows = ShapeModel.from_baseset(BaseSet.load(FACE), method="joint").variance_table()
    assert doc["method"] == "joint" and doc["origin"] is None
    assert [tuple(r.values()) for r in doc["rows"]] == [tuple(r) for r in rows]


def test_speak_and_batch_report_what_they_wrote(tmp_path):
    cues = tmp_path / "c.tsv"
    cues.write_text("0\tA\n0.4\tX\n")
    out, doc = tmp_path / "s.mp4", tmp_path / "s.json"
    argv = ["speak", str(FACE), "--cues", str(cues), "-o", str(out), "--preset", "ultrafast"]
    assert main([*argv, "--json", str(doc), "-q"]) == 0
    said = _report(doc)
    assert said["frames"] == probe(out)["frames"] and said["fps"] == 25.0
    tracks = tmp_path / "tracks"
    tracks.mkdir()
    track = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    track["frames"] = track["frames"][:4]
    (tracks / "a.track.json").write_text(json.dumps(track))
    summary = tmp_path / "b.json"
    argv = ["batch", "--from", str(tracks), "--bases", str(FACE), "-o", str(tmp_path / "o")]
    assert main([*argv, "--json", str(summary), "--preset", "ultrafast", "-q"]) == 0
    got = _report(summary)
    assert (got["total"], got["done"], got["failed"], got["frames"]) == (1, 1, 0, 4)
    assert got["failures"] == []


@pytest.mark.parametrize(
    "argv",
    [
        ["pca", str(FACE), "--json", str(FACE / "pca.json")],  # inside the input base set
        ["speak", str(FACE), "--cues", "{cues}", "-o", "{o}/s.mp4", "--json", "{cues}"],
        ["speak", str(FACE), "--cues", "{cues}", "-o", "{o}/s.mp4", "--json", "{o}/s.mp4"],
    ],
)
def test_a_report_over_an_input_or_the_other_output_is_refused_first(argv, tmp_path, capsys):
    cues = tmp_path / "c.tsv"
    cues.write_text("0\tA\n")
    argv = [a.format(cues=cues, o=tmp_path) for a in argv]
    assert main(argv) == 1
    assert "--json" in capsys.readouterr().err
    assert cues.read_text() == "0\tA\n" and not (tmp_path / "s.mp4").exists()
    assert not (FACE / "pca.json").exists()


@pytest.mark.realdata
@pytest.mark.skipif(not (DATA / "grid").is_dir(), reason=f"no shared clips under {DATA}")
def test_track_bases_and_dub_report_what_they_made(tmp_path):
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    clip = str(DATA / "grid" / "id2_vcd_swwp2s.mpg")
    track, doc = tmp_path / "t.track.json", tmp_path / "t.json"
    assert main(["track", clip, "-o", str(track), "--json", str(doc), "-q"]) == 0
    (tracked,) = _report(doc)["clips"]
    assert tracked["frames"] == Track.load(track).T == 75 and tracked["error"] is None
    bases, doc = tmp_path / "bases", tmp_path / "b.json"
    assert main(["bases", clip, "-o", str(bases), "--json", str(doc), "-q"]) == 0
    made = BaseSet.load(bases)
    assert [b["frame"] for b in _report(doc)["bases"]] == [s.frame for s in made.sources]
    cues, out, doc = tmp_path / "c.tsv", tmp_path / "d.mp4", tmp_path / "d.json"
    cues.write_text("0\tA\n0.5\tX\n")
    argv = ["dub", clip, "--bases", str(bases), "--cues", str(cues), "-o", str(out)]
    assert main([*argv, "--loop", "none", "--json", str(doc), "-q"]) == 0
    dubbed = _report(doc)
    assert dubbed["frames"] == probe(out)["frames"] and dubbed["fps"] == 25.0


def test_speak_and_show_have_a_default_output_that_never_replaces_a_file(
    tmp_path, monkeypatch, capsys
):
    # -o was required by speak and show; now a default name in the current folder,
    # which a second run does not overwrite
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.tsv").write_text("0\tA\n0.3\tX\n")
    speak = ["speak", str(FACE), "--cues", "c.tsv", "--preset", "ultrafast", "-q"]
    assert main(speak) == 0 and probe(tmp_path / "speech.mp4")["frames"] > 0
    before = (tmp_path / "speech.mp4").read_bytes()
    assert main(speak) == 1
    assert capsys.readouterr().err == (
        "lipgl speak: error: speech.mp4 (the default output) exists already: name the output "
        "with -o, or remove it first\n"
    )
    assert (tmp_path / "speech.mp4").read_bytes() == before
    assert main(["show", str(FACE), "-q"]) == 0 and (tmp_path / "face_a.png").is_file()
    assert main(["show", str(FACE), "-q"]) == 1
    assert "face_a.png (the default output) exists already" in capsys.readouterr().err
