"""The README's two speech journeys, run as written on real frames and clips (GRID s2).

Photos + text: six frames of one GRID clip saved as JPEG photos (one turned by its
EXIF orientation, one shifted and rotated like a hand-held shot). Video + new
audio: bases and visemes from one clip, driven by the other clip's sound.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl.cli.main import main
from lipgl.model.baseset import BaseSet
from lipgl.realface.landmarks import SCHEME_ID, mouth_opening
from lipgl.speech.visemes import DEFAULT_MAP
from lipgl.video import probe, read_frames

ROOT = Path(__file__).resolve().parents[1]
GRID = ROOT.parent / "shared" / "data" / "grid"

pytestmark = [
    pytest.mark.skipif(not GRID.is_dir(), reason="../shared/data is absent: no GRID clips"),
    pytest.mark.skipif(
        importlib.util.find_spec("mediapipe") is None, reason="needs lipgl[track] (mediapipe)"
    ),
    pytest.mark.skipif(
        importlib.util.find_spec("pocketsphinx") is None, reason="needs lipgl[speech]"
    ),
]


def _speech_block(words: str) -> str:
    """The console block of the README's Speech section that holds ``words``."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Speech drives the face") :]
    section = section[: section.index("\n## ", 3)]
    (block,) = [b for b in re.findall(r"```console\n(.*?)```", section, flags=re.S) if words in b]
    return block


def _run(block: str, folder: Path) -> subprocess.CompletedProcess:
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin"}
    return subprocess.run(
        ["bash", "-e", "-c", block], cwd=folder, env=env, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng missing")
def test_photos_and_text_journey(tmp_path):
    frames = list(read_frames(GRID / "id2_vcd_swwp2s.mpg"))
    picks = {"a": 22, "i": 33, "u": 54, "e": 16, "o": 47, "n": 5}
    for name, index in picks.items():
        image = Image.fromarray(frames[index])
        exif = None
        if name == "i":  # stored on its side, upright by its EXIF orientation (6: turn 90 CW)
            image = image.transpose(Image.Transpose.ROTATE_90)
            exif = Image.Exif()
            exif[0x0112] = 6
        if name == "u":  # a hand-held shot: a little shift and rotation
            image = image.rotate(4, translate=(5, -3), resample=Image.Resampling.BILINEAR)
        image.save(tmp_path / f"{name}.jpg", quality=95, exif=exif or Image.Exif())
    photos = _speech_block("--images A=a.jpg")
    result = _run(photos, tmp_path)
    assert result.returncode == 0, result.stderr
    baseset = BaseSet.load(tmp_path / "me")
    assert baseset.scheme == SCHEME_ID and baseset.labels == ("A", "I", "U", "E", "O", "N")
    assert baseset.images.shape[1:3] == frames[0].shape[:2]  # upright, the first photo's frame
    # aligned on the stable points: the eyes sit where the first photo's do
    from lipgl.realface.landmarks import STABLE

    spread = np.ptp(baseset.points[:, list(STABLE)], axis=0).max()
    assert spread < 3.0
    for name in ("hello.mp4", "konnichiwa.mp4"):
        info = probe(tmp_path / name)
        assert info["codec"] == "h264" and info["audio_codec"] == "aac"
        assert abs(info["audio_duration"] - info["duration"]) <= 1 / info["fps"] + 1e-6


def test_video_and_new_audio_journey(tmp_path, capsys):
    from lipgl.speech.audio import RATE, read_audio

    (tmp_path / "clip.mpg").symlink_to(GRID / "id2_vcd_swwp2s.mpg")
    samples = read_audio(GRID / "pwij3p.mpg")
    with wave.open(str(tmp_path / "new.wav"), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(RATE)
        out.writeframes(samples.tobytes())
    journey = _speech_block("lipgl visemes clip")
    result = _run(journey, tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "bases" / "visemes.json").is_file()
    for name in ("new.mp4", "new_audio_only.mp4"):
        info = probe(tmp_path / name)
        assert abs(info["duration"] - len(samples) / RATE) <= 1 / info["fps"] + 1e-6
    # a base set of automatic labels and no visemes.json is refused, saying what to do
    (tmp_path / "bases" / "visemes.json").unlink()
    code = main(["speak", str(tmp_path / "bases"), "--audio", str(tmp_path / "new.wav"),
                 "-o", str(tmp_path / "x.mp4"), "-q"])  # fmt: skip
    assert code == 1 and not (tmp_path / "x.mp4").exists()
    err = capsys.readouterr().err
    assert "lipgl visemes" in err and "--map" in err and "mapping=" not in err
    # dub learns them from the footage itself (the bases' person: s2's other clip), saying
    # so; and takes --map as speak does
    footage, dubbed = GRID / "pwij3p.mpg", tmp_path / "dub.mp4"
    dub = ["dub", str(footage), "--bases", str(tmp_path / "bases"), "--audio",
           str(tmp_path / "new.wav"), "-o", str(dubbed), "-q"]  # fmt: skip
    assert main(dub) == 0 and probe(dubbed)["has_audio"]
    err = capsys.readouterr().err
    assert f"no viseme shapes for speech: learnt from the sound of {footage}" in err
    dubbed.unlink()
    bases = BaseSet.load(tmp_path / "bases")
    closed = bases.labels[int(np.argmin(mouth_opening(bases.points)))]
    # a map onto the automatic labels: closures to the most closed base, the rest to B0
    onto = {ph: closed if v == "N" else bases.labels[0] for ph, v in DEFAULT_MAP.items()}
    (tmp_path / "map.json").write_text(json.dumps({"map": onto}))
    assert main([*dub, "--map", str(tmp_path / "map.json")]) == 0
    assert probe(dubbed)["has_audio"]


def test_cues_export(tmp_path):
    from lipgl.speech.cues import read_cues

    clip = GRID / "id2_vcd_swwp2s.mpg"
    for name, labels in (("c.tsv", "rhubarb"), ("c.json", "lipgl"), ("c.xml", "rhubarb")):
        out = tmp_path / name
        args = ["cues", str(clip), "--transcript", "set white with p two soon", "-o", str(out)]
        assert main([*args, "--labels", labels, "-q"]) == 0
        cues, fmt = read_cues(out)
        assert fmt == name[2:]
        if fmt != "tsv":  # the sound the cues time, by its absolute path, as Rhubarb writes it
            assert os.path.abspath(clip) in out.read_text()
        shapes = {c.label for c in cues}
        assert shapes <= (set("ABCDEFGHX") if labels == "rhubarb" else set("AIUEON"))
        closed = "A" if labels == "rhubarb" else "N"
        p_word = [c for c in cues if 1.25 <= c.start < 1.45]  # "p" at 1.25-1.45 s
        assert any(c.label == closed for c in p_word)
    # the output may not replace the input
    assert main(["cues", str(clip), "-o", str(clip), "-q"]) == 1


def test_cues_to_stdout_by_format_and_suffix(tmp_path, capsys, monkeypatch):
    """-o - writes the cues to stdout (Rhubarb TSV unless -f says), and no file named -;
    -f names the format whatever the suffix; a suffix of no format is refused at once."""
    clip = GRID / "id2_vcd_swwp2s.mpg"
    monkeypatch.chdir(tmp_path)
    said = ["cues", str(clip), "--transcript", "set white with p two soon"]
    assert main([*said, "-o", "-"]) == 0
    tsv = capsys.readouterr().out
    assert main([*said, "-o", "-", "-f", "dat", "--dat-fps", "25"]) == 0
    dat = capsys.readouterr().out
    assert main([*said, "-o", "moho.txt", "-f", "dat", "--dat-fps", "25"]) == 0
    assert capsys.readouterr().out == "wrote moho.txt (rhubarb cues, dat)\n"
    assert list(tmp_path.iterdir()) == [tmp_path / "moho.txt"]
    assert (tmp_path / "moho.txt").read_text() == dat
    tsv_cues = read_cues_text(tmp_path, tsv, "a.tsv")
    dat_cues = read_cues_text(tmp_path, dat, "b.dat", dat_fps=25)
    assert tsv_cues[1] == "tsv" and dat_cues[1] == "dat"
    # the same cues on 25 fps frames: each DAT cue is a TSV cue, from the frame it starts in
    # (a cue that starts on the frame of the one before is dropped, as Rhubarb does)
    assert len(dat_cues[0]) > 10
    for cue in dat_cues[0]:
        assert any(c.label == cue.label and 0 <= c.start - cue.start < 0.04 for c in tsv_cues[0]), (
            cue
        )
    assert abs(dat_cues[0][-1].end - tsv_cues[0][-1].end) < 0.04
    assert main([*said, "-o", "cues.srt"]) == 1
    err = capsys.readouterr().err
    assert err == (
        "lipgl cues: error: cannot tell the cue format of 'cues.srt': its suffix '.srt' is not "
        "one of .tsv .txt .xml .json .dat; name the format with --format (one of tsv, xml, "
        "json, dat, plain)\n"
    )


def read_cues_text(folder, text, name, **kwargs):
    from lipgl.speech.cues import read_cues

    path = folder / name
    path.write_text(text)
    return read_cues(path, **kwargs)


@pytest.mark.parametrize("which", ["clip", "transcript"])
def test_visemes_never_writes_over_its_own_inputs(tmp_path, capsys, which):
    """The clip or the transcript file at BASES/visemes.json: refused before the clip is
    tracked, the file untouched (it used to be replaced by the learnt shapes, exit 0)."""
    import shutil

    from lipgl.demo import grid_face_dir

    bases = tmp_path / "bases"
    shutil.copytree(grid_face_dir(), bases)
    target = bases / "visemes.json"
    clip = GRID / "swiz3n.mpg"
    if which == "clip":
        shutil.copy(clip, target)
        argv = ["visemes", str(target), "--bases", str(bases)]
    else:
        target.write_text("set white in z three now")
        argv = ["visemes", str(clip), "--bases", str(bases), "--transcript", str(target)]
    before = target.read_bytes()
    assert main(argv) == 1
    assert capsys.readouterr().err == (
        f"lipgl visemes: error: visemes {str(target)!r} is the input {str(target)!r}; writing it "
        "would destroy the input: choose another output name\n"
    )
    assert target.read_bytes() == before
