"""The lipgl command: success paths, and every bad input exits non-zero with one line."""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
import wave
from pathlib import Path

import av
import numpy as np
import pytest

from lipgl.cli import main
from lipgl.cli.main import _PARAMETER_FLAGS, _one_line, build_parser
from lipgl.demo import demo_dir
from lipgl.errors import BaseSetError, InputError
from lipgl.video import read_frames

DEMO = demo_dir()


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lipgl.cli", *args], capture_output=True, text=True, timeout=300
    )


def assert_one_line_error(result: subprocess.CompletedProcess, *needles: str) -> None:
    assert result.returncode == 1, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def short_track(tmp_path: Path, frames: int = 6) -> Path:
    data = json.loads((DEMO / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"][:frames]
    path = tmp_path / "short.track.json"
    path.write_text(json.dumps(data))
    return path


def test_version_and_help(capsys):
    import lipgl

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert lipgl.__version__ in capsys.readouterr().out
    for command in ("demo", "render", "pca", "track", "bases", "eval"):
        with pytest.raises(SystemExit) as exc:
            main([command, "--help"])
        assert exc.value.code == 0
        assert "example:" in capsys.readouterr().out


def test_usage_error_exits_2():
    result = run_cli("render")
    assert result.returncode == 2
    result = run_cli("render", str(DEMO / "face_a"), "t.json", "-o", "x.mp4", "--k", "zero")
    assert result.returncode == 2


@pytest.mark.parametrize("command", ["render", "speak", "batch"])
def test_a_size_the_encoder_cannot_open_is_a_usage_error(command, capsys):
    # caught while parsing: before, 16384x16384 rendered a 1 GB frame and the
    # encoder refused it after ~27 s
    with pytest.raises(SystemExit) as exc:
        main([command, "x", "y", "-o", "z.mp4", "--size", "16384x16384"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"lipgl {command}: error: argument --size: --size 16384x16384 is larger than H.264 in "
        "FFmpeg encodes: each side at most 16384, and (width + 128) x (height + 128) under "
        "268,435,455 (about 16000x16000)"
    )


@pytest.mark.parametrize("command", ["render", "batch"])
def test_a_frame_rate_out_of_range_is_a_usage_error(command, capsys):
    # batch took any positive float and failed every job after the workers started
    with pytest.raises(SystemExit) as exc:
        main([command, "x", "y", "-o", "z", "--fps", "1e308"])
    assert exc.value.code == 2
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith(f"lipgl {command}: error: argument --fps: --fps must be between 0.1")


def test_pca_prints_table_one(capsys):
    assert main(["pca", str(DEMO / "face_a"), "--method", "joint"]) == 0
    out = capsys.readouterr().out
    assert "EIGEN VALUE" in out and "CUMULATE" in out
    assert "100.00%" in out


def test_render_writes_mp4(tmp_path):
    from lipgl.video import probe

    out = tmp_path / "out.mp4"
    track = short_track(tmp_path)
    result = run_cli(
        "render", str(DEMO / "face_a"), str(track), "-o", str(out), "--size", "256x256", "-q"
    )
    assert result.returncode == 0, result.stderr
    info = probe(out)
    assert (info["width"], info["height"], info["frames"]) == (256, 256, 6)


def test_render_transfer_and_audio(tmp_path):
    from lipgl.video import probe

    sound = tmp_path / "tone.wav"
    with wave.open(str(sound), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        t = np.arange(16000) / 16000
        w.writeframes((8000 * np.sin(2 * math.pi * 440 * t)).astype("<i2").tobytes())
    out = tmp_path / "b.mp4"
    track = short_track(tmp_path)
    args = ["render", str(DEMO / "face_b"), str(track), "-o", str(out)]
    result = run_cli(*args, "--transfer-from", str(DEMO / "face_a"), "--audio", str(sound))
    assert result.returncode == 0, result.stderr
    assert probe(out)["has_audio"]


# --- bad input: a test per case, no output left behind -------------------------


def test_render_missing_baseset(tmp_path):
    out = tmp_path / "out.mp4"
    result = run_cli("render", str(tmp_path / "nope"), str(short_track(tmp_path)), "-o", str(out))
    assert_one_line_error(result, "nope")
    assert not out.exists()


def test_render_missing_track(tmp_path):
    out = tmp_path / "out.mp4"
    result = run_cli("render", str(DEMO / "face_a"), str(tmp_path / "gone.json"), "-o", str(out))
    assert_one_line_error(result, "gone.json")
    assert not out.exists()


def test_render_track_wrong_format(tmp_path):
    bad = tmp_path / "bad.track.json"
    bad.write_text("this is not json")
    out = tmp_path / "out.mp4"
    result = run_cli("render", str(DEMO / "face_a"), str(bad), "-o", str(out))
    assert_one_line_error(result, "bad.track.json")
    assert not out.exists()


def test_render_track_indices_beyond_baseset(tmp_path):
    data = json.loads(short_track(tmp_path).read_text())
    data["indices"][0] = 40  # face A has 32 points
    bad = tmp_path / "far.track.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "out.mp4"
    result = run_cli("render", str(DEMO / "face_a"), str(bad), "-o", str(out))
    assert_one_line_error(result, "40")
    assert not out.exists()


def test_render_audio_not_audio(tmp_path):
    fake = tmp_path / "fake.wav"
    fake.write_text("definitely not a sound file")
    out = tmp_path / "out.mp4"
    track = short_track(tmp_path)
    result = run_cli(
        "render", str(DEMO / "face_a"), str(track), "-o", str(out), "--audio", str(fake)
    )
    assert_one_line_error(result, "fake.wav")
    assert not out.exists()
    assert list(tmp_path.glob("*.mp4")) == []


def test_render_unwritable_output(tmp_path):
    out = tmp_path / "no" / "such" / "folder" / "out.mp4"
    result = run_cli("render", str(DEMO / "face_a"), str(short_track(tmp_path)), "-o", str(out))
    assert_one_line_error(result, "folder")
    assert not out.exists()


def test_render_existing_output_kept_on_failure(tmp_path):
    out = tmp_path / "out.mp4"
    out.write_bytes(b"precious")
    data = json.loads(short_track(tmp_path).read_text())
    data["frames"][3][0] = [float("nan"), 1.0]
    bad = tmp_path / "nan.track.json"
    bad.write_text(json.dumps(data).replace("NaN", "NaN"))
    result = run_cli("render", str(DEMO / "face_a"), str(bad), "-o", str(out))
    assert result.returncode == 1
    assert out.read_bytes() == b"precious"


def test_pca_missing_baseset(tmp_path):
    result = run_cli("pca", str(tmp_path / "missing"))
    assert_one_line_error(result, "missing")


def test_pca_wrong_format(tmp_path):
    folder = tmp_path / "bs"
    folder.mkdir()
    (folder / "baseset.json").write_text('{"format": "something-else"}')
    result = run_cli("pca", str(folder))
    assert_one_line_error(result, "baseset.json")


def test_demo_unwritable_output(tmp_path):
    out = tmp_path / "missing" / "demo.mp4"
    result = run_cli("demo", "-o", str(out))
    assert_one_line_error(result, "missing")
    assert not out.exists()


def test_demo_broken_assets(tmp_path, monkeypatch):
    """A damaged demo folder is reported by file, not as a traceback."""
    broken = tmp_path / "demo"
    shutil.copytree(DEMO, broken)
    (broken / "face_a" / "A.png").write_bytes(b"not a png")
    monkeypatch.setattr("lipgl.demo.demo_dir", lambda: broken)
    out = tmp_path / "demo.mp4"
    import lipgl.demo

    with pytest.raises(lipgl.LipglError, match="A.png"):
        lipgl.demo.run_demo(out)
    assert not out.exists()


# --- the real-face commands (extra lipgl[track]) -----------------------------


def not_a_video(tmp_path: Path) -> Path:
    path = tmp_path / "clip.mp4"
    path.write_text("this is no video")
    return path


def test_track_missing_video(tmp_path):
    out = tmp_path / "t.json"
    result = run_cli("track", str(tmp_path / "absent.mpg"), "-o", str(out))
    assert_one_line_error(result, "absent.mpg")
    assert not out.exists()


def test_track_not_a_video(tmp_path):
    out = tmp_path / "t.json"
    result = run_cli("track", str(not_a_video(tmp_path)), "-o", str(out))
    assert_one_line_error(result, "clip.mp4")
    assert not out.exists()


def test_track_unwritable_output(tmp_path):
    out = tmp_path / "gone" / "t.json"
    result = run_cli("track", str(not_a_video(tmp_path)), "-o", str(out))
    assert_one_line_error(result, "gone")


def test_bases_not_a_video(tmp_path):
    out = tmp_path / "bases"
    result = run_cli("bases", str(not_a_video(tmp_path)), "-o", str(out))
    assert_one_line_error(result, "clip.mp4")
    assert not out.exists()


def test_bases_bad_at(tmp_path):
    out = tmp_path / "bases"
    result = run_cli("bases", str(not_a_video(tmp_path)), "-o", str(out), "--at", "A=soon")
    assert_one_line_error(result, "A=soon")
    assert not out.exists()


def test_eval_missing_baseset(tmp_path):
    sheet = tmp_path / "s.png"
    args = ["eval", str(tmp_path / "nobases"), str(not_a_video(tmp_path)), "--sheet", str(sheet)]
    result = run_cli(*args)
    assert_one_line_error(result, "nobases")
    assert not sheet.exists()


def test_eval_not_a_video(tmp_path):
    out = tmp_path / "e.json"
    result = run_cli("eval", str(DEMO / "face_a"), str(not_a_video(tmp_path)), "--json", str(out))
    assert result.returncode == 1
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_render_odd_size_is_padded_and_said(tmp_path):
    from lipgl.video import probe

    out = tmp_path / "odd.mp4"
    track = short_track(tmp_path)
    result = run_cli(
        "render",
        str(DEMO / "face_a"),
        str(track),
        "-o",
        str(out),
        "--size",
        "97x63",
        "--fps",
        "30",
    )
    assert result.returncode == 0, result.stderr
    assert "padded to 98x64" in result.stdout
    info = probe(out)
    assert (info["width"], info["height"], info["fps"]) == (98, 64, 30.0)


def test_render_notes_a_poorly_determined_paper_model(tmp_path):
    """10 points cannot carry the paper's model: the user is told once, and how to do better."""
    out = tmp_path / "paper.mp4"
    track = short_track(tmp_path)
    result = run_cli("render", str(DEMO / "face_a"), str(track), "-o", str(out), "--paper")
    assert result.returncode == 0, result.stderr
    notes = [line for line in result.stderr.splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and "--method joint" in notes[0]  # the CLI's flag, not Python's
    # lipgl's default is the centred model
    result = run_cli("render", str(DEMO / "face_a"), str(track), "-o", str(out))
    assert result.returncode == 0 and "note:" not in result.stderr


# --- options before the command, video suffixes, the library's terms in CLI words ------


def test_quiet_and_debug_before_or_after_the_command(tmp_path, capsys):
    track = short_track(tmp_path, frames=3)
    for argv in (
        ["--quiet", "render", str(DEMO / "face_a"), str(track), "-o", str(tmp_path / "a.mp4")],
        ["render", str(DEMO / "face_a"), str(track), "-o", str(tmp_path / "b.mp4"), "-q"],
        ["-q", "render", str(DEMO / "face_a"), str(track), "-o", str(tmp_path / "c.mp4"), "-q"],
    ):
        assert main([*argv, "--size", "64x64", "--method", "joint"]) == 0, argv
        assert "wrote" not in capsys.readouterr().out  # quiet wherever it was given
    assert (
        main(
            [
                "render",
                str(DEMO / "face_a"),
                str(track),
                "-o",
                str(tmp_path / "d.mp4"),
                "--size",
                "64x64",
                "--method",
                "joint",
            ]
        )
        == 0
    )
    assert "wrote" in capsys.readouterr().out  # and not quiet without it
    for argv in (
        ["--debug", "pca", str(tmp_path / "nope")],
        ["pca", str(tmp_path / "nope"), "--debug"],
    ):
        with pytest.raises(BaseSetError):  # --debug: the exception itself, traceback and all
            main(argv)
    assert main(["pca", str(tmp_path / "nope")]) == 1


def test_quiet_before_demo_is_not_a_usage_error(tmp_path):
    result = run_cli("--quiet", "demo", "-o", str(tmp_path / "x.avi"))
    # Not 2 (usage): the option is accepted, and the .avi output is refused as a video error.
    assert_one_line_error(result, "x.avi", ".mp4, .m4v, .mov, .mkv")


def test_render_refuses_an_unsupported_video_suffix(tmp_path):
    out = tmp_path / "out.avi"
    result = run_cli("render", str(DEMO / "face_a"), str(short_track(tmp_path)), "-o", str(out))
    assert_one_line_error(result, "out.avi", "suffix '.avi'", ".mp4, .m4v, .mov, .mkv")
    assert list(tmp_path.iterdir()) == [tmp_path / "short.track.json"]


def test_render_mkv_is_matroska(tmp_path):
    out = tmp_path / "out.mkv"
    track = short_track(tmp_path, frames=3)
    args = ["render", str(DEMO / "face_a"), str(track), "-o", str(out), "--size", "64x64", "-q"]
    assert main(args) == 0
    with av.open(str(out)) as container:
        assert "matroska" in container.format.name


@pytest.mark.parametrize(
    ("command", "message", "expected"),
    [
        (
            "bases",
            "choose another folder or pass overwrite=True",
            "choose another folder or pass --overwrite",
        ),
        ("render", "fit with align=True (--align) to map", "fit with --align to map"),
        ("render", "fit with align=True to map", "fit with --align to map"),
        ("render", "align=False keeps the frame", "without --align keeps the frame"),
        ("eval", "are 3x4: use align='similarity'", "are 3x4: use --align similarity"),
        ("render", "use method='joint', or ridge > 0", "use --method joint, or ridge > 0"),
        ("pca", "the model's k=12 components", "the model's --k 12 components"),
        ("render", "; pass k= (or ridge > 0) to", "; pass --k (or ridge > 0) to"),
        ("render", "give transfer_from=face_a/", "give --transfer-from face_a/"),
        (
            "bases",
            "give either at= (which names the labels) or labels=, not both",
            "give either --at (which names the labels) or --labels, not both",
        ),
        ("eval", "pass max_frames=10 or fit_indices=", "pass --max-frames 10 or --fit-points"),
        # Only the command's own flags: pca has no --at, and mask=/format= are other words.
        ("pca", "give at= or labels=", "give at= or labels="),
        ("bases", "a mask=3 and format='png'", "a mask=3 and format='png'"),
    ],
)
def test_library_parameters_are_named_as_the_commands_flags(command, message, expected):
    assert _one_line(InputError(message), command) == expected


def test_every_flag_in_the_translation_table_exists():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for _name, flag, boolean, commands in _PARAMETER_FLAGS:
        for command in commands:
            actions = sub.choices[command]._option_string_actions
            assert flag in actions, (command, flag)
            switch = (argparse._StoreTrueAction, argparse.BooleanOptionalAction)
            assert isinstance(actions[flag], switch) == boolean, (command, flag)


def test_render_error_names_the_cli_flag(tmp_path):
    data = json.loads(short_track(tmp_path).read_text())
    data["image_size"] = [360, 288]  # not the bases' 512x512
    track = tmp_path / "other.track.json"
    track.write_text(json.dumps(data))
    result = run_cli("render", str(DEMO / "face_a"), str(track), "-o", str(tmp_path / "o.mp4"))
    assert_one_line_error(result, "--align")
    assert "align=True" not in result.stderr


# --- plausible bad paths: one clear line, never "an internal error" ----------------


def refused_in_process(capsys, argv: list[str], *needles: str) -> str:
    assert main(argv) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert "internal error" not in lines[0] and "Errno" not in lines[0], lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["render", "a\0b", "t.json", "-o", "x.mp4"], "baseset"),
        (["render", "B", "a\0b", "-o", "x.mp4"], "track"),
        (["render", "B", "t.json", "-o", "x\0.mp4"], "--output"),
        (["render", "B", "t.json", "-o", "x.mp4", "--audio", "a\0"], "--audio"),
        (["render", "B", "t.json", "-o", "x.mp4", "--transfer-from", "a\0"], "--transfer-from"),
        (["pca", "a\0b"], "baseset"),
        (["track", "a\0b", "-o", "x.json"], "video"),
        (["track", "t.json", "-o", "x\0.json"], "--output"),
        (["bases", "t.json", "-o", "a\0b"], "--output"),
        (["eval", "B", "a\0b"], "video"),
        (["eval", "B", "t.json", "--json", "a\0b"], "--json"),
        (["eval", "B", "t.json", "--sheet", "a\0b.png"], "--sheet"),
        (["demo", "-o", "a\0b.mp4"], "--output"),
    ],
    ids=lambda v: " ".join(v).replace("\0", "NUL") if isinstance(v, list) else "",
)
def test_a_nul_byte_in_a_path_is_one_clear_line(tmp_path, monkeypatch, capsys, argv, name):
    # argv cannot carry a NUL from a shell; main() called from Python can
    monkeypatch.chdir(tmp_path)
    shutil.copytree(DEMO / "face_a", tmp_path / "B")
    short_track(tmp_path).rename(tmp_path / "t.json")
    line = refused_in_process(capsys, argv, name, "NUL character")
    assert line.startswith(f"lipgl {argv[0]}: error: {name} ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["B", "t.json"]


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["render", "B", "D", "-o", "x.mp4"], "track 'D' is a folder"),
        (["render", "B", "t.json", "-o", "x.mp4", "--audio", "D"], "--audio 'D' is a folder"),
        (["track", "D", "-o", "x.json"], "'D' holds no clips"),  # a folder of clips is fine
        (["bases", "D", "-o", "out"], "video 'D' is a folder"),
        (["eval", "B", "D"], "video 'D' is a folder"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else "",
)
def test_a_folder_where_a_file_is_expected(tmp_path, monkeypatch, capsys, argv, name):
    monkeypatch.chdir(tmp_path)
    shutil.copytree(DEMO / "face_a", tmp_path / "B")
    short_track(tmp_path).rename(tmp_path / "t.json")
    (tmp_path / "D").mkdir()
    refused_in_process(capsys, argv, name)


@pytest.fixture
def as_another_user():
    """A folder others can enter, and how to run the CLI there so that mode 000 counts.

    Root reads any file whatever its mode; run as root, the command runs as
    ``nobody`` through setpriv (in a folder under /tmp: the test's own tmp_path
    is private).
    """
    folder = Path(tempfile.mkdtemp(prefix="lipgl-unreadable-", dir="/tmp"))
    folder.chmod(0o755)
    writable = folder / "w"
    writable.mkdir(mode=0o777)
    writable.chmod(0o777)
    prefix: list[str] = []
    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        if setpriv is None:
            pytest.skip("run as root without setpriv: no way to run the command unprivileged")
        prefix = [setpriv, "--reuid=65534", "--regid=65534", "--clear-groups"]

    def run(*args: str) -> subprocess.CompletedProcess:
        env = {"PATH": "/usr/bin:/bin", "HOME": str(writable), "MPLCONFIGDIR": str(writable)}
        return subprocess.run(
            [*prefix, sys.executable, "-m", "lipgl.cli", *args],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=folder,
            env=env,
        )

    try:
        yield folder, run
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def test_an_unreadable_input_is_one_clear_line(as_another_user):
    folder, run = as_another_user
    shutil.copytree(DEMO / "face_a", folder / "B")
    short_track(folder).rename(folder / "t.json")
    shutil.copy(folder / "t.json", folder / "ok.json")
    (folder / "v.mpg").write_bytes(b"a video nobody may read")
    (folder / "sound.wav").write_bytes(b"a sound nobody may read")
    shutil.copytree(DEMO / "face_a", folder / "locked")
    for path in (folder / "t.json", folder / "v.mpg", folder / "sound.wav"):
        path.chmod(0o000)
    (folder / "locked").chmod(0o000)
    for args, needle in [
        (["render", "B", "t.json", "-o", "w/x.mp4"], "track 't.json' cannot be read"),
        (
            ["render", "B", "ok.json", "-o", "w/x.mp4", "--audio", "sound.wav"],
            "--audio 'sound.wav' cannot be read",
        ),
        (["track", "v.mpg", "-o", "w/x.json"], "video 'v.mpg' cannot be read"),
        (["eval", "B", "v.mpg"], "video 'v.mpg' cannot be read"),
        (["bases", "v.mpg", "-o", "w/bases"], "video 'v.mpg' cannot be read"),
        (["pca", "locked"], "locked/baseset.json: Permission denied"),
    ]:
        result = run(*args)
        assert_one_line_error(result, needle)
        assert "Errno" not in result.stderr and "internal error" not in result.stderr
    assert list((folder / "w").iterdir()) == []


def test_fps_beyond_the_librarys_range_is_a_usage_error(tmp_path):
    track = short_track(tmp_path)
    for fps in ("1e20", "0.01", "1001", "nan", "inf", "fast"):
        args = ["render", str(DEMO / "face_a"), str(track), "-o", str(tmp_path / "x.mp4")]
        result = run_cli(*args, "--fps", fps)
        assert result.returncode == 2, (fps, result.stderr)
        assert "--fps must be" in result.stderr and "Traceback" not in result.stderr
        if fps != "fast":
            assert "between 0.1 and 1000 frames per second" in result.stderr
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.realdata
def test_track_of_a_truncated_clip_notes_the_frames_it_got(tmp_path):
    pytest.importorskip("mediapipe", reason="lipgl track needs mediapipe: lipgl[track]")
    clip = Path(__file__).resolve().parents[1].parent / "shared/data/grid/id2_vcd_swwp2s.mpg"
    if not clip.is_file():
        pytest.skip(f"real clip {clip} is absent (the shared data folder is not on this machine)")
    data = clip.read_bytes()
    cut = tmp_path / "cut.mpg"
    cut.write_bytes(data[: len(data) // 4 + 517])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frames = sum(1 for _ in read_frames(cut))
    out = tmp_path / "cut.track.json"
    result = run_cli("track", str(cut), "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert f"note: '{cut}': read {frames} frames; the file ends early" in result.stderr
    assert f"({frames} frames," in result.stdout


def test_one_x264_preset_default_everywhere():
    """batch wrote medium and speak veryfast: one default now, settings.X264_PRESET."""
    import inspect

    from lipgl.batch.manifest import Options
    from lipgl.dub.run import dub
    from lipgl.settings import X264_PRESET
    from lipgl.video import VideoWriter, write_video

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    with_preset = {
        name: next(a for a in sub._actions if "--preset" in a.option_strings)
        for name, sub in commands.items()
        if any("--preset" in a.option_strings for a in sub._actions)
    }
    assert {"render", "demo", "speak", "dub", "batch"} <= set(with_preset)
    for name, action in with_preset.items():
        # batch's options default to the manifest's (None: not given on the command line)
        assert action.default in (X264_PRESET, None), name
        assert f"(default {X264_PRESET})" in action.help, name
    for function in (write_video, VideoWriter.__init__, dub):
        assert inspect.signature(function).parameters["preset"].default == X264_PRESET
    assert Options().preset == X264_PRESET


@pytest.mark.parametrize("output", [".", "./", "..", "/", "here"])
def test_bases_refuses_a_folder_without_a_name_of_its_own(output, tmp_path, monkeypatch, capsys):
    # '-o .' failed with "ValueError: PosixPath('.') has an empty name" after the whole
    # clip was tracked; the current folder by its name would be swapped from under the
    # shell. Refused before any tracking.
    from lipgl.cli import bases

    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    monkeypatch.setattr(bases, "bases_from_video", _no_tracking)
    (here / "clip.mpg").write_bytes(b"")
    shown = str(here) if output == "here" else output
    assert main(["bases", "clip.mpg", "-o", shown]) == 1
    assert capsys.readouterr().err == (
        f"lipgl bases: error: {shown!r} names no folder of its own (the current folder, its "
        "parent or the root); give the base set's folder by name, e.g. bases/\n"
    )


def test_bases_names_a_video_that_is_a_link_loop(tmp_path, monkeypatch, capsys):
    from lipgl.cli import bases

    monkeypatch.setattr(bases, "bases_from_video", _no_tracking)
    loop = tmp_path / "loop.mpg"
    loop.symlink_to(loop)
    assert main(["bases", str(loop), "-o", str(tmp_path / "set")]) == 1
    assert capsys.readouterr().err == (
        f"lipgl bases: error: video {str(loop)!r} cannot be resolved: Symlink loop from "
        f"{str(loop)!r}\n"
    )


def _no_tracking(*args, **kwargs):
    raise AssertionError("the output is checked before the clip is tracked")
