"""The README's examples run as written, and its quick start stays two commands.

Every shell block of README.md (```sh, or a block with no language) is run here
as written, in a temporary folder, except the quick-start blocks that run
tools/bootstrap.sh: those install into ``.venv`` and are run by .ci/run, which
holds them verbatim (checked below).
"""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lipgl.video import probe

try:  # Python 3.11+; the packaging check below is skipped on 3.10
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    tomllib = None

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
CI = REPO / ".ci" / "run"

# The real-face block's clip.mpg and other_clip.mpg: two GRID clips of one speaker (s2).
REAL_CLIPS = {"clip.mpg": "grid/id2_vcd_swwp2s.mpg", "other_clip.mpg": "grid/pwij3p.mpg"}


def _data_dir() -> Path:
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def _fenced() -> list[tuple[str, str]]:
    """Every fenced block of the README as (language, text); language "" when untagged."""
    blocks, language, lines = [], None, []
    for line in README.read_text().splitlines(keepends=True):
        if language is None:
            match = re.match(r"^```(\w*)\s*$", line)
            if match:
                language, lines = match.group(1), []
        elif line.rstrip() == "```":
            blocks.append((language, "".join(lines)))
            language = None
        else:
            lines.append(line)
    return blocks


def _blocks(language: str) -> list[str]:
    return [text for lang, text in _fenced() if lang == language]


def _shell_blocks() -> list[str]:
    return [text for lang, text in _fenced() if lang in ("sh", "")]


def _run_here() -> list[str]:
    """The shell blocks this file runs: all but the quick start's bootstrap ones."""
    return [block for block in _shell_blocks() if "tools/bootstrap.sh" not in block]


def _run_block(block: str, folder: Path) -> subprocess.CompletedProcess:
    # As written: bash runs the block's text, with this interpreter's lipgl first on PATH.
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run(
        ["bash", "-e", "-o", "pipefail", "-c", block],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_readme_python_example_runs(tmp_path, monkeypatch):
    (code,) = _blocks("python")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    out = tmp_path / "konnichiwa.mp4"
    assert out.is_file() and out.stat().st_size > 0
    info = probe(out)
    assert info["frames"] == namespace["track"].T
    first = namespace["first"]
    assert first.shape == (512, 512, 3) and first.dtype == np.uint8


def test_quick_start_is_two_commands():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```sh\n(.*?)```", quick, flags=re.S)
    assert len(commands) == 2
    assert all(len(c.strip().splitlines()) == 1 for c in commands)
    assert "lipgl demo" in commands[0] and "pytest" in commands[1]
    # CI runs exactly the README's commands: the test command, and the demo one in a
    # fresh copy of the tree.
    ci = CI.read_text()
    for command in commands:
        assert command.strip() in ci


def test_every_shell_block_is_accounted_for():
    """Each shell block is either a quick-start bootstrap command (.ci/run) or run here."""
    ci = CI.read_text()
    blocks = _shell_blocks()
    bootstrap = [b for b in blocks if "tools/bootstrap.sh" in b]
    assert bootstrap and all(b.strip() in ci for b in bootstrap)
    here = _run_here()
    assert len(bootstrap) + len(here) == len(blocks)
    # The real-face and transfer blocks are run below, the batch block by
    # tests/test_batch.py; a new block needs a test of its own.
    assert len(here) == 3, here
    assert "lipgl track" in here[0] and "lipgl transfer" in here[1] and "lipgl batch" in here[2]


@pytest.mark.realdata
def test_readme_real_face_block_runs(tmp_path):
    """The "On real faces" commands, as written, on two GRID clips of one speaker."""
    if importlib.util.find_spec("mediapipe") is None:
        pytest.skip("the real-face block needs mediapipe: pip install 'lipgl[track]'")
    data = _data_dir()
    missing = [str(data / rel) for rel in REAL_CLIPS.values() if not (data / rel).is_file()]
    if missing:
        pytest.skip(f"shared clips not found: {', '.join(missing)} (set LIPGL_DATA)")
    for name, rel in REAL_CLIPS.items():
        (tmp_path / name).symlink_to(data / rel)
    (block,) = [b for b in _run_here() if "lipgl track" in b]
    result = _run_block(block, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    track = tmp_path / "other.track.json"
    assert track.is_file() and (tmp_path / "bases" / "baseset.json").is_file()
    frames = len(json.loads(track.read_text())["frames"])
    assert probe(tmp_path / "out.mp4")["frames"] == frames
    assert (tmp_path / "eval.png").stat().st_size > 0
    assert "PSNR" in result.stdout or "psnr" in result.stdout.lower()


def test_packages_list_every_shipped_folder():
    """pyproject's packages name every folder that ships files (no setuptools warning)."""
    if tomllib is None:
        pytest.skip("tomllib needs Python 3.11")
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = set(config["packages"])
    code = {
        ".".join(p.relative_to(REPO).parent.parts)
        for p in (REPO / "lipgl").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert code <= packages, sorted(code - packages)
    roots = {name: REPO / folder for name, folder in config["package-dir"].items()}
    for name, root in roots.items():
        data = {
            ".".join((name, *p.relative_to(root).parts))
            for p in root.rglob("*")
            if p.is_dir() and "__pycache__" not in p.parts
        }
        assert data <= packages, sorted(data - packages)
        for package in data | {name}:
            assert package in config["package-data"], package


@pytest.mark.realdata
def test_readme_transfer_block_runs(tmp_path):
    """The experiment-B commands, as written, with another GRID speaker as "her"."""
    if importlib.util.find_spec("mediapipe") is None:
        pytest.skip("the transfer block needs mediapipe: pip install 'lipgl[track]'")
    clips = {"her_clip.mpg": "grid/bbaf2n.mpg", "his_clip.mpg": "grid/id2_vcd_swwp2s.mpg"}
    data = _data_dir()
    if not all((data / rel).is_file() for rel in clips.values()):
        pytest.skip(f"shared clips not found at {data} (set LIPGL_DATA)")
    for name, rel in clips.items():
        (tmp_path / name).symlink_to(data / rel)
    (block,) = [b for b in _run_here() if "lipgl transfer" in b]
    result = _run_block(block, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "opening correlation with the driver" in result.stdout
    assert probe(tmp_path / "side_by_side.mp4")["frames"] == 75


@pytest.mark.realdata
def test_readme_dub_block_runs(tmp_path):
    """The Dub section's commands as written, first try: bases made from the footage
    (automatic labels, no visemes.json) dub speech, learning the visemes from the
    footage's own sound; "other" is another GRID speaker, "new.wav" s2's other sentence."""
    if importlib.util.find_spec("mediapipe") is None:
        pytest.skip("the dub block needs mediapipe: pip install 'lipgl[track]'")
    data = _data_dir()
    clips = {"footage.mpg": "grid/id2_vcd_swwp2s.mpg", "other.mpg": "grid/bbaf2n.mpg"}
    if not all((data / rel).is_file() for rel in [*clips.values(), "grid/pwij3p.mpg"]):
        pytest.skip(f"shared clips not found at {data} (set LIPGL_DATA)")
    for name, rel in clips.items():
        (tmp_path / name).symlink_to(data / rel)
    _clip_sound(data / "grid" / "pwij3p.mpg", tmp_path / "new.wav")
    (block,) = [t for lang, t in _fenced() if lang == "console" and "lipgl dub footage" in t]
    result = _run_block(block, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "learnt from the sound of footage.mpg" in result.stderr
    assert probe(tmp_path / "dubbed.mp4")["frames"] == 75
    info = probe(tmp_path / "new.mp4")
    assert info["has_audio"] and abs(info["duration"] - 3.0) < 0.1


def _clip_sound(clip: Path, wav: Path) -> None:
    """A clip's sound as the mono 16-bit WAV a README block reads."""
    import wave

    from lipgl.speech.audio import RATE, read_audio

    with wave.open(str(wav), "wb") as out:
        out.setnchannels(1), out.setsampwidth(2), out.setframerate(RATE)
        out.writeframes(read_audio(clip).astype("<i2").tobytes())


@pytest.mark.realdata
def test_readme_cues_block_runs(tmp_path):
    """The Speech section's cue block as written: Rhubarb XML cues of s2's sentence,
    then the shipped face driven by them, with the sound (its photo and video blocks
    run in tests/test_speech_cli.py)."""
    data = _data_dir()
    if not (data / "grid" / "id2_vcd_swwp2s.mpg").is_file():
        pytest.skip(f"shared clips not found at {data} (set LIPGL_DATA)")
    _clip_sound(data / "grid" / "id2_vcd_swwp2s.mpg", tmp_path / "talk.wav")
    (block,) = [t for lang, t in _fenced() if lang == "console" and "lipgl cues talk.wav" in t]
    result = _run_block(block, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "talk.xml").read_text().startswith("<?xml")
    info = probe(tmp_path / "cues.mp4")
    assert info["has_audio"] and abs(info["duration"] - 3.0) < 0.1, info
