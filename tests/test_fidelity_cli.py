"""Issue #11 from the command line: Table 1 in the paper's coordinates, and more."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from lipgl.demo import demo_dir
from lipgl.model.baseset import BaseSet
from lipgl.video import read_frames

DEMO = demo_dir()


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lipgl.cli", *args], capture_output=True, text=True, timeout=300
    )


def _proportions(stdout: str) -> list[float]:
    return [float(v) / 100 for v in re.findall(r"^\s+\d+\s+[\d.]+\s+([\d.]+)%", stdout, re.M)]


def test_pca_reproduces_table_1_shape_on_demo_face_a():
    # The paper's Table 1: 60.88 + 29.25 % for the first two components (x and y patterns).
    result = run_cli("pca", str(DEMO / "face_a"))
    assert result.returncode == 0, result.stderr
    assert "measured from" in result.stdout and "(centroid)" in result.stdout
    share = _proportions(result.stdout)
    assert share[0] + share[1] >= 0.90
    assert share[0] <= 0.75 and share[1] <= 0.75
    # one option away: the image corner, where the first component eats the face's offset
    corner = _proportions(run_cli("pca", str(DEMO / "face_a"), "--origin", "corner").stdout)
    assert corner[0] > 0.95
    explicit = run_cli("pca", str(DEMO / "face_a"), "--origin", "0,0")
    assert _proportions(explicit.stdout) == corner


def test_pca_refuses_a_bad_origin():
    result = run_cli("pca", str(DEMO / "face_a"), "--origin", "middle")
    assert result.returncode == 2 and "--origin must be centroid, corner or X,Y" in result.stderr


# --- experiment B and the refusals, on the shared clips --------------------------------

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA", REPO.parent / "shared" / "data"))


def one_line_error(result: subprocess.CompletedProcess, *needles: str) -> str:
    assert result.returncode == 1, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """s2's automatic bases and tracks of s2's other clip and of another speaker."""
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    clips = {name: DATA / "grid" / f"{name}.mpg" for name in ("id2_vcd_swwp2s", "pwij3p", "bbaf2n")}
    if not all(path.is_file() for path in clips.values()):
        pytest.skip(f"shared clips not found at {DATA} (set LIPGL_DATA)")
    root = tmp_path_factory.mktemp("grid")
    made = {"clips": clips, "s2": root / "s2"}
    assert (
        run_cli("bases", str(clips["id2_vcd_swwp2s"]), "-o", str(made["s2"]), "-q").returncode == 0
    )
    for name in ("pwij3p", "bbaf2n"):
        made[name] = root / f"{name}.track.json"
        assert run_cli("track", str(clips[name]), "-o", str(made[name]), "-q").returncode == 0
    return made


@pytest.mark.realdata
def test_render_of_another_persons_track_aligns_and_says_so(grid, tmp_path):
    # the silent garbage render: now retargeted (its clip is at hand: compared by
    # look, tests/test_identity.py), and the note names the flag
    out = tmp_path / "o.mp4"
    result = run_cli("render", str(grid["s2"]), str(grid["bbaf2n"]), "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert "shows another person than the bases" in result.stderr, result.stderr
    assert "(--transfer retarget)" in result.stderr
    # the same person's other clip: no such note
    result = run_cli("render", str(grid["s2"]), str(grid["pwij3p"]), "-o", str(out))
    assert result.returncode == 0 and "another person" not in result.stderr, result.stderr
    # a track whose clip is not at hand: the face-shape guess says it, and with the
    # paper's literal settings (no alignment) a note names --align
    doc = json.loads(grid["bbaf2n"].read_text())
    doc["clip"]["path"] = str(tmp_path / "gone" / "bbaf2n.mpg")
    moved = tmp_path / "moved.track.json"
    moved.write_text(json.dumps(doc))
    result = run_cli("render", str(grid["s2"]), str(moved), "-o", str(out), "--paper")
    assert result.returncode == 0 and "another person's face" in result.stderr, result.stderr
    assert "--transfer retarget" in result.stderr and "--align" in result.stderr


@pytest.mark.realdata
def test_render_transfer_modes_and_their_refusals(grid, tmp_path):
    out = str(tmp_path / "o.mp4")
    s2, other = str(grid["s2"]), str(grid["bbaf2n"])
    result = run_cli("render", s2, other, "-o", out, "--transfer", "retarget")
    assert result.returncode == 0 and "note:" not in result.stderr, result.stderr
    one_line_error(
        run_cli("render", s2, other, "-o", out, "--transfer", "match"), "--transfer-from"
    )
    one_line_error(
        run_cli("render", s2, other, "-o", out, "--transfer-from", s2, "--transfer", "labels"),
        "chosen automatically",
        "--transfer retarget",
    )


@pytest.mark.realdata
def test_a_track_of_another_scheme_is_refused(grid, tmp_path):
    doc = json.loads(grid["pwij3p"].read_text())
    doc["scheme"] = {"name": "dlib-68", "version": 1}
    track = tmp_path / "dlib.track.json"
    track.write_text(json.dumps(doc))
    one_line_error(
        run_cli("render", str(grid["s2"]), str(track), "-o", str(tmp_path / "o.mp4")),
        "dlib-68 v1",
        "lipgl-mediapipe-48 v1",
    )


@pytest.mark.realdata
def test_transfer_command_writes_side_by_side_and_scores_it(grid, tmp_path):
    out, doc = tmp_path / "side.mp4", tmp_path / "b.json"
    args = ["transfer", str(grid["s2"]), str(grid["clips"]["bbaf2n"]), "-o", str(out)]
    result = run_cli(*args, "--json", str(doc), "--max-frames", "40")
    assert result.returncode == 0, result.stderr
    score = json.loads(doc.read_text())
    assert score["transfer"] == "retarget" and len(score["driver_opening"]) == 40
    assert f"opening correlation with the driver: {score['correlation']:.3f}" in result.stdout
    assert score["correlation"] > 0.8  # 0.97 on the whole clip (docs/results.md)
    frames = list(read_frames(out))
    assert len(frames) == 40 and frames[0].shape[1] > 1.5 * frames[0].shape[0]  # two side by side


@pytest.mark.realdata
def test_eval_leaves_out_the_base_frames_and_draws_the_mouth(grid, tmp_path):
    clip = grid["clips"]["id2_vcd_swwp2s"]
    face, mouth, doc = tmp_path / "face.png", tmp_path / "mouth.png", tmp_path / "e.json"
    result = run_cli(
        "eval", str(grid["s2"]), str(clip), "--json", str(doc), "--sheet", str(mouth),
        "--sheet-region", "mouth", "--sheet-frames", "2", "--max-frames", "30", "-q",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    frames = [s.frame for s in BaseSet.load(grid["s2"]).sources]
    scored = json.loads(doc.read_text())
    # the first 30 frames are scored: the base frames among them are left out
    assert scored["skipped"]["base_frames"] == [f for f in frames if f < 30]
    assert scored["skipped"]["base_frames"] and not set(frames) & set(scored["frames"])
    assert run_cli(
        "eval", str(grid["s2"]), str(clip), "--sheet", str(face), "--sheet-frames", "2",
        "--max-frames", "10", "-q",
    ).returncode == 0  # fmt: skip
    # the mouth close-up is wider than tall; the face crop is not
    with Image.open(mouth) as m, Image.open(face) as f:
        assert m.width / m.height > f.width / f.height
