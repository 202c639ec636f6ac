"""lipgl batch beyond tracks: text, audio (+ transcript), cue and footage (dub) jobs, and sound.

The manifest's speech and footage fields are checked like a track (each bad line
a problem naming its line and field); the jobs run in this process through
:class:`~lipgl.batch.jobs.JobRunner`, as a worker runs them, and where it is
cheap their frames are compared with what ``lipgl speak`` / ``lipgl dub`` make of
the same inputs. A track that records its clip keeps the clip's sound by
default. The real-clip cases (GRID) skip with a message where ../shared/data is
absent; text jobs need espeak-ng, a transcript lipgl[speech]'s pocketsphinx, a
dub lipgl[track]'s mediapipe.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import pickle
import shutil
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest

import lipgl.batch
from lipgl.batch.jobs import JobRunner
from lipgl.batch.manifest import Job, ManifestError, Options, load_manifest, option_problem
from lipgl.cli.main import main
from lipgl.demo import demo_dir, grid_face_dir
from lipgl.model.provenance import Clip
from lipgl.model.track import Track
from lipgl.video import probe, read_frames, write_video

ROOT = Path(__file__).resolve().parents[1]
# The shared clips: LIPGL_DATA, as the other real-data tests read it, else ../shared/data.
DATA = Path(os.environ.get("LIPGL_DATA") or ROOT.parent / "shared" / "data")
GRID = DATA / "grid"
HAS_ESPEAK = shutil.which("espeak-ng") is not None
HAS_SPHINX = importlib.util.find_spec("pocketsphinx") is not None
HAS_MEDIAPIPE = importlib.util.find_spec("mediapipe") is not None
NEEDS_GRID = pytest.mark.skipif(
    not GRID.is_dir(), reason=f"needs the GRID clips at {GRID} (set LIPGL_DATA)"
)
NEEDS_ESPEAK = pytest.mark.skipif(not HAS_ESPEAK, reason="text jobs need espeak-ng")
NEEDS_SPHINX = pytest.mark.skipif(not HAS_SPHINX, reason="a transcript needs lipgl[speech]")
#: One second of Rhubarb shapes as plain "start end shape" lines (lipgl speak --cues).
CUES = "0.0\t0.2\tX\n0.2\t0.5\tB\n0.5\t0.8\tD\n0.8\t1.0\tX\n"


def tone(path: Path, seconds: float = 1.2, rate: int = 16000) -> Path:
    """A WAV of a 220 Hz tone: a sound to mux, no speech."""
    t = np.arange(int(seconds * rate)) / rate
    samples = (0.3 * 32767 * np.sin(2 * np.pi * 220 * t)).astype(np.int16)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(rate)
        w.writeframes(samples.tobytes())
    return path


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """A manifest folder: faces/a (the demo's face_a), talk.tsv (cues), sound.wav, words.txt,
    clip.mp4 (frames with sound), short.track.json (8 frames recording clip.mp4)."""
    (tmp_path / "faces").mkdir()
    (tmp_path / "faces" / "a").symlink_to(demo_dir() / "face_a", target_is_directory=True)
    (tmp_path / "talk.tsv").write_text(CUES)
    tone(tmp_path / "sound.wav")
    (tmp_path / "words.txt").write_text("hello world\n")
    frames = [np.full((32, 32, 3), 16 * i, np.uint8) for i in range(8)]
    clip = write_video(
        tmp_path / "clip.mp4", frames, fps=25, preset="ultrafast", audio=tmp_path / "sound.wav"
    )
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    short = Track(
        track.points[:8], track.indices, track.fps, track.image_size, track.scheme, Clip.of(clip)
    )
    short.save(tmp_path / "short.track.json")
    return tmp_path


def manifest(folder: Path, *lines: dict, name: str = "m.jsonl") -> Path:
    path = folder / name
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    return path


def job(folder: Path, **fields) -> Job:
    """The one job of a manifest line (bases faces/a, output o.mp4 unless given)."""
    (found,) = load_manifest(manifest(folder, {"bases": "faces/a", "output": "o.mp4", **fields}))
    return found


def problems(folder: Path, *lines: dict) -> list[tuple[int, str, str]]:
    with pytest.raises(ManifestError) as info:
        load_manifest(manifest(folder, *lines))
    return [(p.line, p.field, p.message) for p in info.value.problems]


def same_frames(a: Path, b: Path) -> int:
    """How many frames two videos have, asserting that they decode to the same pixels."""
    ours, theirs = list(read_frames(a)), list(read_frames(b))
    assert len(ours) == len(theirs)
    assert all(np.array_equal(x, y) for x, y in zip(ours, theirs, strict=True))
    return len(ours)


def run(folder: Path, job: Job):
    runner = JobRunner(folder / "out")
    try:
        return runner.run(job)
    finally:
        runner.close()


# --------------------------------------------------------------------------- the manifest


def test_each_driver_is_a_job_with_its_files_absolute(root):
    text = job(root, text="hello there", lang="en")
    assert (text.driver, text.text, text.lang, text.track, text.inputs) == (
        "text",
        "hello there",
        "en",
        None,
        (),
    )
    assert job(root, text="konnichiwa", lang="ja").lang == "ja"
    words = job(root, audio="sound.wav", transcript="hello world")
    assert (words.driver, words.audio, words.transcript) == (
        "audio",
        root / "sound.wav",
        "hello world",
    )
    # a transcript naming a file of the manifest's folder is that file (as --transcript)
    told = job(root, audio="sound.wav", transcript="words.txt")
    assert told.transcript == root / "words.txt"
    assert told.inputs == (root / "sound.wav", root / "words.txt")
    cues = job(root, cues="talk.tsv", audio="sound.wav", options={"dat_fps": 30})
    assert (cues.driver, cues.cues, cues.audio, cues.options.dat_fps) == (
        "cues",
        root / "talk.tsv",
        root / "sound.wav",
        30.0,
    )
    dub = job(root, footage="clip.mp4", cues="talk.tsv", options={"loop": "none", "force": True})
    assert (dub.driver, dub.footage, dub.options.loop, dub.options.force) == (
        "cues",
        root / "clip.mp4",
        "none",
        True,
    )
    assert dub.inputs == (root / "talk.tsv", root / "clip.mp4")
    tracked = job(root, footage="clip.mp4", track="short.track.json", options={"retarget": True})
    assert tracked.driver == "track" and tracked.options.retarget
    # every file a job reads, for the output check: options' too, each once
    mapped = job(
        root, cues="talk.tsv", audio="sound.wav", options={"audio": "sound.wav", "map": "words.txt"}
    )
    assert mapped.inputs == (root / "sound.wav", root / "talk.tsv", root / "words.txt")


def test_jobs_stay_plain_picklable_dataclasses(root):
    lines = [
        {"bases": "faces/a", "text": "hi", "output": "t.mp4"},
        {"bases": "faces/a", "audio": "sound.wav", "transcript": "words.txt", "output": "a.mp4"},
        {"bases": "faces/a", "footage": "clip.mp4", "cues": "talk.tsv", "output": "d.mp4"},
    ]
    for found in load_manifest(manifest(root, *lines)):
        assert pickle.loads(pickle.dumps(found)) == found


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        (
            {"text": "hi", "track": "short.track.json"},
            [("text", "a line has one driver (track, text, audio, cues): this one has track too")],
        ),
        (
            {"audio": "sound.wav", "track": "short.track.json"},
            [
                (
                    "audio",
                    "a line has one driver (track, text, audio, cues): this one has track too; "
                    "a sound for a track's video is options.audio",
                )
            ],
        ),
        (
            {"text": "hi", "cues": "talk.tsv"},
            [("cues", "give text or cues, not both")],
        ),
        (
            {"text": "hi", "audio": "sound.wav"},
            [("audio", "text makes its own audio: give text, or audio [transcript]")],
        ),
        (
            {"text": "hi", "transcript": "hi"},
            [("transcript", "text makes its own audio: give text, or audio [transcript]")],
        ),
        (
            {"cues": "talk.tsv", "audio": "sound.wav", "transcript": "hi"},
            [("transcript", "transcript goes with audio (and not with cues, which are timed)")],
        ),
        (
            {"cues": "talk.tsv", "lang": "en"},
            [("lang", "lang goes with text (the language of the speech made of it)")],
        ),
        (
            {"text": "hi", "lang": "fr"},
            [("lang", "lang must be one of en, ja, got 'fr'")],
        ),
        (
            {"text": "  "},
            [("text", "text must be the words to say (a non-empty string), got '  '")],
        ),
        (
            {"audio": "sound.wav", "transcript": 5},
            [
                (
                    "transcript",
                    "transcript must be the words of audio or a text file of them (a "
                    "non-empty string), got 5",
                )
            ],
        ),
        (
            {"cues": "gone.tsv"},
            [("cues", "cues 'gone.tsv': no such file or folder (ROOT/gone.tsv)")],
        ),
        ({"audio": "faces"}, [("audio", "audio 'faces' is a folder, expected a file")]),
        (
            {"footage": "gone.mp4", "text": "hi"},
            [("footage", "footage 'gone.mp4': no such file or folder (ROOT/gone.mp4)")],
        ),
        (
            {"footage": "clip.mp4"},
            [("track", "missing (the driver: track, text, audio [+ transcript] or cues)")],
        ),
    ],
)
def test_bad_speech_and_footage_lines_name_line_and_field(root, fields, expected):
    good = {"bases": "faces/a", "cues": "talk.tsv", "output": "g.mp4"}
    found = problems(root, good, {"bases": "faces/a", "output": "o.mp4", **fields})
    want = [(2, name, message.replace("ROOT", str(root))) for name, message in expected]
    assert found == want


@pytest.mark.parametrize(
    ("fields", "option", "value", "jobs"),
    [
        ({"text": "hi"}, "method", "paper", "track jobs without footage"),
        ({"cues": "talk.tsv"}, "transfer_from", "faces/a", "track jobs without footage"),
        ({"track": "short.track.json"}, "map", "words.txt", "speech jobs (text, audio or cues)"),
        ({"text": "hi"}, "dat_fps", 30, "cue jobs (the frame rate of a .dat file)"),
        ({"text": "hi"}, "loop", "none", "footage (dub) jobs"),
        (
            {"footage": "clip.mp4", "cues": "talk.tsv"},
            "fps",
            30,
            "jobs without footage (a dub has no fps or size of its own)",
        ),
        (
            {"footage": "clip.mp4", "cues": "talk.tsv"},
            "retarget",
            True,
            "footage (dub) jobs driven by a track",
        ),
    ],
)
def test_an_option_of_other_jobs_is_refused_on_the_line(root, fields, option, value, jobs):
    line = {"bases": "faces/a", "output": "o.mp4", **fields, "options": {option: value}}
    assert problems(root, line) == [(1, f"options.{option}", f"{option} is an option of {jobs}")]


def test_a_default_a_job_does_not_take_is_left_out_of_it(root, monkeypatch):
    lines = [
        {"bases": "faces/a", "track": "short.track.json", "output": "t.mp4"},
        {"bases": "faces/a", "footage": "clip.mp4", "cues": "talk.tsv", "output": "d.mp4"},
    ]
    defaults = {"fps": 12, "method": "paper", "transfer_from": "faces/a", "preset": "fast"}
    monkeypatch.chdir(root)  # the defaults' paths are relative to the current folder
    track, dub = load_manifest(manifest(root, *lines), defaults)
    assert track.options == Options(
        fps=12.0, method="paper", transfer_from=root / "faces" / "a", preset="fast"
    )
    assert dub.options == Options(preset="fast") and dub.group == (root / "faces" / "a", None)


def test_mute_is_a_silent_video_and_audio_the_sound(root):
    assert job(root, cues="talk.tsv", options={"mute": True}).options.mute
    given = job(root, cues="talk.tsv", options={"audio": "sound.wav"}).options
    assert (given.audio, given.mute) == (root / "sound.wav", False)
    # null is the default, as for every option: the job's own sound
    assert job(root, cues="talk.tsv", options={"audio": None}).options == Options()
    both = {"bases": "faces/a", "cues": "talk.tsv", "output": "o.mp4"}
    both["options"] = {"audio": "sound.wav", "mute": True}
    assert problems(root, both) == [
        (1, "options.mute", "mute and audio: give a sound to mux, or mute for none")
    ]
    assert option_problem("power", "text", False) is None  # every job takes power


def test_the_readme_example_lines_are_valid_jobs(tmp_path):
    """The Batch section's one line per job kind loads, given files of those names."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Many clips at once", 1)[1].split("\n## ", 1)[0]
    (block,) = [b.split("```", 1)[0] for b in section.split("```json\n")[1:]]
    lines = [json.loads(x) for x in block.splitlines() if x.strip()]
    for data in lines:
        for name in ("track", "audio", "cues", "footage"):
            if name in data:
                (tmp_path / data[name]).parent.mkdir(parents=True, exist_ok=True)
                (tmp_path / data[name]).write_bytes(b"")
        face = tmp_path / data["bases"]
        face.parent.mkdir(parents=True, exist_ok=True)
        if not face.exists():
            face.symlink_to(grid_face_dir(), target_is_directory=True)
    jobs = load_manifest(manifest(tmp_path, *lines))
    kinds = {(j.driver, j.footage is not None) for j in jobs}
    assert {("track", False), ("text", False), ("audio", False), ("cues", False)} <= kinds
    assert any(dub for _, dub in kinds)


# --------------------------------------------------------------------------- the jobs


def test_a_cue_job_renders_the_frames_lipgl_speak_does(root, capsys):
    found = job(root, cues="talk.tsv", output="c.mp4", options={"preset": "ultrafast"})
    result = run(root, found)
    assert (result.status, result.frames, result.error) == ("done", 25, None)
    cli = root / "cli.mp4"
    argv = ["speak", str(root / "faces" / "a"), "--cues", str(root / "talk.tsv")]
    assert main([*argv, "-o", str(cli), "--preset", "ultrafast"]) == 0
    assert same_frames(root / "out" / "c.mp4", cli) == 25
    assert not probe(root / "out" / "c.mp4")["has_audio"]  # cues alone have no sound
    # with audio beside them, the cues' sound; the video lasts as long as the sound
    sounded = job(root, cues="talk.tsv", audio="sound.wav", output="s.mp4")
    assert run(root, sounded).frames == 30
    info = probe(root / "out" / "s.mp4")
    assert info["has_audio"] and info["frames"] == 30


@NEEDS_ESPEAK
def test_a_text_job_says_it_with_its_sound_as_lipgl_speak(root):
    # Each in a fresh process (a batch worker, the command), as a user runs them:
    # espeak-ng's speech drifts by a few samples from one synthesis to the next in
    # one process, so only first syntheses compare.
    lines = [{"bases": "faces/a", "text": "hello there", "output": "t.mp4"}]
    summary = lipgl.batch.run(
        manifest(root, *lines), root / "out", jobs=1, options={"preset": "ultrafast"}
    )
    assert (summary.done, summary.failed) == (1, 0)
    cli = root / "cli.mp4"
    argv = ["speak", str(root / "faces" / "a"), "--text", "hello there", "-o", str(cli)]
    command = [sys.executable, "-m", "lipgl.cli", *argv, "--preset", "ultrafast"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    ours = probe(root / "out" / "t.mp4")
    assert ours["has_audio"] and abs(ours["audio_duration"] - ours["duration"]) < 0.05
    assert same_frames(root / "out" / "t.mp4", cli) == ours["frames"] > 5


@NEEDS_ESPEAK
@NEEDS_SPHINX
def test_an_audio_job_aligned_to_a_transcript_file(root):
    from lipgl.speech.tts import synthesize_timed

    synthesize_timed("hello world", root / "hello.wav")
    found = job(root, audio="hello.wav", transcript="words.txt", output="a.mp4")
    result = run(root, found)
    assert result.status == "done", result.error
    info = probe(root / "out" / "a.mp4")
    assert info["has_audio"] and info["frames"] == result.frames > 5


@NEEDS_GRID
@NEEDS_SPHINX
def test_an_audio_job_on_a_grid_clips_sound_and_words(tmp_path):
    words = [w.split()[2] for w in (GRID / "swwp2s.align").read_text().splitlines()]
    transcript = " ".join(w for w in words if w != "sil")
    assert transcript == "set white with p two soon"
    line = {
        "bases": str(grid_face_dir()),
        "audio": str(GRID / "id2_vcd_swwp2s.mpg"),
        "transcript": transcript,
        "output": "g.mp4",
        "options": {"preset": "ultrafast"},
    }
    (found,) = load_manifest(manifest(tmp_path, line))
    result = run(tmp_path, found)
    assert result.status == "done", result.error
    info = probe(tmp_path / "out" / "g.mp4")
    assert 73 <= info["frames"] == result.frames <= 75  # the clip's 3 s of sound at 25 fps
    assert info["has_audio"] and (info["width"], info["height"]) == (360, 288)


@NEEDS_GRID
@pytest.mark.skipif(not HAS_MEDIAPIPE, reason="a dub needs lipgl[track] (mediapipe)")
def test_a_footage_job_dubs_as_lipgl_dub(tmp_path):
    """One second of cues over the shipped face's own GRID clip: the frames lipgl dub makes."""
    (tmp_path / "talk.tsv").write_text(CUES)
    tone(tmp_path / "sound.wav", seconds=1.0)
    line = {
        "bases": str(grid_face_dir()),
        "footage": str(GRID / "swiz3n.mpg"),
        "cues": "talk.tsv",
        "audio": "sound.wav",
        "output": "d.mp4",
        "options": {"preset": "ultrafast", "loop": "none"},
    }
    (found,) = load_manifest(manifest(tmp_path, line))
    result = run(tmp_path, found)
    assert (result.status, result.frames) == ("done", 25), result.error
    cli = tmp_path / "cli.mp4"
    argv = ["dub", str(GRID / "swiz3n.mpg"), "--bases", str(grid_face_dir()), "--cues"]
    argv += [str(tmp_path / "talk.tsv"), "--audio", str(tmp_path / "sound.wav"), "-o", str(cli)]
    assert main([*argv, "--preset", "ultrafast", "--loop", "none", "-q"]) == 0
    assert same_frames(tmp_path / "out" / "d.mp4", cli) == 25
    info = probe(tmp_path / "out" / "d.mp4")
    assert info["has_audio"] and (info["width"], info["height"]) == (360, 288)


def test_a_track_job_keeps_the_sound_of_the_clip_it_records(root):
    found = job(root, track="short.track.json", output="t.mp4", options={"preset": "ultrafast"})
    result = run(root, found)
    assert (result.status, result.warnings) == ("done", ()), result.error
    info = probe(root / "out" / "t.mp4")
    assert info["has_audio"] and info["frames"] == 8
    # mute: silent
    muted = job(root, track="short.track.json", output="m.mp4", options={"mute": True})
    assert run(root, muted).status == "done"
    assert not probe(root / "out" / "m.mp4")["has_audio"]
    # at another frame rate the motion keeps its time (sampled at 50 fps): the sound fits
    fast = job(root, track="short.track.json", output="f.mp4", options={"fps": 50})
    result = run(root, fast)
    assert (result.status, result.warnings, result.frames) == ("done", (), 16)
    info = probe(root / "out" / "f.mp4")
    assert info["has_audio"] and info["frames"] == 16 and info["fps"] == 50


def test_a_track_whose_clip_is_gone_renders_silent_with_a_note(root):
    found = job(root, track="short.track.json", output="t.mp4")
    (root / "clip.mp4").rename(root / "moved.mp4")
    result = run(root, found)
    assert result.status == "done" and not probe(root / "out" / "t.mp4")["has_audio"]
    (note,) = result.warnings
    assert f"the clip the track records ({root / 'clip.mp4'}) is not there" in note
    # a file of that name but another size is not the clip either
    (root / "clip.mp4").write_bytes(b"other")
    result = run(root, job(root, track="short.track.json", output="u.mp4"))
    assert "is another file now (its size differs)" in result.warnings[0]


def test_a_track_job_never_writes_over_the_clip_it_takes_the_sound_from(root):
    (root / "out").mkdir()
    clip = root / "out" / "clip.mp4"
    (root / "clip.mp4").rename(clip)
    track = Track.load(root / "short.track.json")
    dataclasses.replace(track, clip=Clip.of(clip)).save(root / "short.track.json")
    before = clip.read_bytes()
    result = run(root, job(root, track="short.track.json", output="clip.mp4"))
    assert result.status == "failed" and "is the clip" in result.error
    assert clip.read_bytes() == before


def test_a_batch_run_of_speech_jobs_on_a_worker(root):
    lines = [
        {"bases": "faces/a", "cues": "talk.tsv", "output": "c.mp4"},
        {"bases": "faces/a", "cues": "talk.tsv", "audio": "sound.wav", "output": "s.mp4"},
        {"bases": "faces/a", "track": "short.track.json", "output": "t.mp4"},
    ]
    summary = lipgl.batch.run(
        manifest(root, *lines), root / "out", jobs=1, options={"preset": "ultrafast"}
    )
    assert (summary.done, summary.failed) == (3, 0)
    sound = {name: probe(root / "out" / name)["has_audio"] for name in ("c.mp4", "s.mp4", "t.mp4")}
    assert sound == {"c.mp4": False, "s.mp4": True, "t.mp4": True}


# --------------------------------------------------------------------------- the one choice


def test_speech_driver_refuses_in_library_words_and_the_cli_in_flags(root):
    from lipgl.errors import InputError
    from lipgl.speech.inputs import check_speech_inputs, speech_driver
    from lipgl.speech.phones import SpeechError

    with pytest.raises(InputError, match=r"^say what: give text, audio \[transcript\] or cues"):
        speech_driver()
    with pytest.raises(InputError, match=r"^text makes its own audio: give text, or audio"):
        speech_driver(text="hi", audio=root / "sound.wav")
    with pytest.raises(InputError, match=r"^transcript goes with audio \(and not with cues"):
        speech_driver(cues=root / "talk.tsv", transcript="hi")
    with pytest.raises(InputError, match="text needs work="):
        speech_driver(text="hi")
    with pytest.raises(SpeechError, match="gone.txt: no such file"):  # a Path is never words
        speech_driver(audio=root / "sound.wav", transcript=root / "gone.txt")
    flags = {name: f"--{name}" for name in ("text", "audio", "transcript", "cues")}
    with pytest.raises(InputError) as info:
        check_speech_inputs(text="hi", transcript="", terms=flags)
    assert str(info.value) == "--text makes its own audio: give --text, or --audio [--transcript]"


def test_speech_driver_takes_a_map_file_as_lipgl_speak_does(root):
    from lipgl.speech.inputs import speech_driver

    (root / "map.json").write_text(json.dumps({"X": "N", "B": "I", "D": "A"}))
    driver = speech_driver(cues=root / "talk.tsv", mapping=root / "map.json", fps=25.0)
    assert driver.mapping == {"X": "N", "B": "I", "D": "A"} and driver.frame_count == 25
    assert driver.audio is None
