"""``lipgl batch --from DIR --bases B``: a folder of tracks rendered, no manifest by hand."""

from __future__ import annotations

import json

import pytest

from lipgl.batch.folder import folder_manifest
from lipgl.cli.main import main
from lipgl.demo import demo_dir
from lipgl.errors import InputError
from lipgl.video import probe


@pytest.fixture
def tracks(tmp_path):
    folder = tmp_path / "tracks"
    folder.mkdir()
    doc = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    doc["frames"] = doc["frames"][:6]
    for stem in ("s1", "s2"):
        (folder / f"{stem}.track.json").write_text(json.dumps(doc))
    (folder / "notes.json").write_text("{}")  # not a track: left out
    return folder


def test_a_folder_of_tracks_is_rendered_and_resumable(tracks, tmp_path, capsys):
    out = tmp_path / "clips"
    argv = ["batch", "--from", str(tracks), "--bases", str(demo_dir() / "face_a"), "-o", str(out)]
    assert main([*argv, "--preset", "ultrafast", "-q"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "manifest.jsonl",
        "results.jsonl",
        "s1.mp4",
        "s2.mp4",
    ]
    assert all(probe(out / f"{s}.mp4")["frames"] == 6 for s in ("s1", "s2"))
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert lines[0] == f"# written by lipgl batch --from {tracks.resolve()}"
    assert [json.loads(line)["output"] for line in lines[1:]] == ["s1.mp4", "s2.mp4"]
    capsys.readouterr()
    assert main(argv) == 0  # again: the manifest rewritten, every clip skipped
    assert "0 done, 0 failed, 2 skipped" in capsys.readouterr().out


def test_a_manifest_lipgl_did_not_write_is_never_replaced(tracks, tmp_path):
    out = tmp_path / "clips"
    out.mkdir()
    (out / "manifest.jsonl").write_text('{"bases": "mine"}\n')
    with pytest.raises(InputError, match="is a manifest lipgl did not write"):
        folder_manifest(tracks, demo_dir() / "face_a", out)
    assert (out / "manifest.jsonl").read_text() == '{"bases": "mine"}\n'
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match=r"holds no track \(STEM\.track\.json\)"):
        folder_manifest(empty, demo_dir() / "face_a", out)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["m.jsonl", "--from", "t"], "give a manifest, or --from DIR --bases BASESET (not both)"),
        ([], "give a manifest, or --from DIR --bases BASESET (not both)"),
        (["--from", "t"], "--from DIR needs --bases BASESET"),
        (["m.jsonl", "--bases", "b"], "--bases goes with --from"),
    ],
)
def test_manifest_or_from_one_clear_line(args, message, tmp_path, capsys):
    assert main(["batch", *args, "-o", str(tmp_path / "o")]) == 1
    assert capsys.readouterr().err.startswith(f"lipgl batch: error: {message}")
    assert not (tmp_path / "o").exists()
