"""lipgl batch: a manifest of clips on local worker processes or Ray.

The acceptance run: a 20-job manifest on the demo faces (face_a, and face_b with
the motion carried over from face_a), one job on a broken base set. It runs with
``--engine local --jobs 2`` and ``--engine ray --jobs 2`` (a local Ray with 2
CPUs); the broken job is reported, the 19 others finish, every decoded frame of
the two runs is identical (and identical to a render in this process, with
llvmpipe's default thread count), and a rerun skips the 19 finished clips.
The CLI runs as a user runs it, in a fresh process (``python -m lipgl.cli``).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lipgl.batch import ManifestError, load_manifest
from lipgl.batch.jobs import JobQueue, JobRunner
from lipgl.batch.manifest import OPTIONS, Options
from lipgl.demo import demo_dir
from lipgl.drive.choose import track_driver
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.settings import Settings
from lipgl.synth import Synthesizer
from lipgl.video import read_frames, write_video

ROOT = Path(__file__).resolve().parent.parent
BROKEN_LINE = 7  # the job on the broken base set
HAVE_RAY = importlib.util.find_spec("ray") is not None


def lipgl(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """``lipgl ARGS`` in a fresh process, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "lipgl.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


def records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def partials(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if ".partial-" in p.name]


def frames_of(path: Path) -> list[np.ndarray]:
    return list(read_frames(path))


def slice_track(track: Track, start: int, count: int) -> Track:
    return Track(
        points=track.points[start : start + count],
        indices=track.indices,
        fps=track.fps,
        image_size=track.image_size,
    )


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A folder with faces/, tracks/ and a 20-line manifest using relative paths."""
    root = tmp_path_factory.mktemp("batch")
    faces = root / "faces"
    faces.mkdir()
    (faces / "a").symlink_to(demo_dir() / "face_a", target_is_directory=True)
    (faces / "b").symlink_to(demo_dir() / "face_b", target_is_directory=True)
    (faces / "broken").mkdir()
    (faces / "broken" / "baseset.json").write_text('{"format": "lipgl-baseset", "bases": [')
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    (root / "tracks").mkdir()
    lines = []
    for i in range(20):
        # 10-20 frames each, from different parts of the sentence.
        clip = slice_track(track, (i * 7) % 30, 10 + i % 11)
        clip.save(root / "tracks" / f"s{i:02d}.track.json")
        line = {"id": f"job-{i:02d}", "track": f"tracks/s{i:02d}.track.json"}
        if i + 1 == BROKEN_LINE:
            line.update(bases="faces/broken", output=f"broken/{i:02d}.mp4")
        elif i % 2:
            line.update(
                bases="faces/b",
                output=f"b/{i:02d}.mp4",
                options={"method": "joint", "transfer_from": "faces/a"},
            )
        else:
            line.update(bases="faces/a", output=f"a/{i:02d}.mp4", options={"method": "joint"})
        lines.append(json.dumps(line))
    (root / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    return root


def _check_run(proc: subprocess.CompletedProcess, out: Path, work: Path) -> list[dict]:
    assert proc.returncode == 1, proc.stderr
    assert "19 done, 1 failed, 0 skipped" in proc.stdout, proc.stdout + proc.stderr
    assert f"failed: job-{BROKEN_LINE - 1:02d} (line {BROKEN_LINE})" in proc.stderr
    assert "broken" in proc.stderr and "1 of 20 jobs failed" in proc.stderr
    got = records(out / "results.jsonl")
    assert len(got) == 20
    assert {r["status"] for r in got if r["line"] != BROKEN_LINE} == {"done"}
    (bad,) = [r for r in got if r["status"] == "failed"]
    assert bad["line"] == BROKEN_LINE and "faces/broken/baseset.json" in bad["error"]
    assert bad["error"].startswith("BaseSetError")
    for r in got:
        assert set(r) >= {"id", "status", "output", "frames", "seconds", "error"}
        if r["status"] == "done":
            assert r["frames"] == Track.load(work / "tracks" / f"s{r['id'][4:]}.track.json").T
            assert (out / r["output"]).is_file() and r["seconds"] > 0
    assert not (out / "broken").exists() or not any((out / "broken").iterdir())
    assert not partials(out)
    return got


@pytest.fixture(scope="module")
def local_run(work) -> Path:
    out = work / "out-local"
    proc = lipgl(
        "batch", "jobs.jsonl", "-o", str(out), "--engine", "local", "--jobs", "2",
        "--preset", "ultrafast", cwd=work,
    )  # fmt: skip
    _check_run(proc, out, work)
    assert "on 2 local workers (1 llvmpipe thread each)" in proc.stdout
    return out


def test_local_run_reports_the_broken_job_and_finishes_the_others(local_run):
    # The run itself is checked by _check_run; here every clip decodes whole.
    for r in records(local_run / "results.jsonl"):
        if r["status"] == "done":
            assert len(frames_of(local_run / r["output"])) == r["frames"]


def test_rerun_skips_the_finished_clips(local_run, work):
    before = {p: p.stat().st_mtime_ns for p in local_run.rglob("*.mp4")}
    assert len(before) == 19
    proc = lipgl(
        "batch", "jobs.jsonl", "-o", str(local_run), "--jobs", "2", "--preset", "ultrafast",
        cwd=work,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert "0 done, 1 failed, 19 skipped" in proc.stdout
    again = records(local_run / "results.jsonl")[20:]
    assert sorted(r["status"] for r in again) == ["failed"] + ["skipped"] * 19
    assert {p: p.stat().st_mtime_ns for p in local_run.rglob("*.mp4")} == before


def test_frames_equal_a_render_in_this_process(local_run, work):
    # Another worker count and llvmpipe thread count (this process: the default,
    # one thread per core; the workers: 1 each), the same frames.
    job = [j for j in load_manifest(work / "jobs.jsonl") if j.id == "job-03"][0]
    mine = work / "mine.mp4"
    source = BaseSet.load(job.options.transfer_from)
    track = Track.load(job.track)
    settings = Settings(method="joint")
    bases, drive, _ = track_driver(track, BaseSet.load(job.bases), source, settings=settings)
    with Synthesizer(bases, settings=settings) as synth:
        write_video(mine, synth.frames(drive), fps=track.fps, preset="ultrafast")
    theirs = frames_of(local_run / job.output)
    assert len(theirs) == Track.load(job.track).T
    assert all(np.array_equal(a, b) for a, b in zip(frames_of(mine), theirs, strict=True))


def _ray_pids() -> set[int]:
    pids = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if b"ray" in cmd and (
                b"raylet" in cmd or b"gcs_server" in cmd or b"default_worker" in cmd
            ):
                pids.add(int(entry.name))
    return pids


@pytest.mark.skipif(not HAVE_RAY, reason="ray is not installed: pip install '.[ray]'")
def test_ray_engine_gives_identical_frames(local_run, work):
    out = work / "out-ray"
    before = _ray_pids()
    proc = lipgl(
        "batch", "jobs.jsonl", "-o", str(out), "--engine", "ray", "--jobs", "2",
        "--preset", "ultrafast", cwd=work,
    )  # fmt: skip
    got = _check_run(proc, out, work)
    assert "on 2 ray workers (1 llvmpipe thread each)" in proc.stdout
    compared = 0
    for r in got:
        if r["status"] != "done":
            continue
        a, b = frames_of(local_run / r["output"]), frames_of(out / r["output"])
        assert len(a) == len(b) == r["frames"], r["output"]
        for t, (x, y) in enumerate(zip(a, b, strict=True)):
            assert np.array_equal(x, y), f"{r['output']} frame {t} differs between engines"
        compared += len(a)
    assert compared == sum(r["frames"] for r in got)
    # The local Ray started for the run is gone with it.
    deadline = time.monotonic() + 15
    while _ray_pids() - before and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not _ray_pids() - before, "Ray processes were left running"


def test_ctrl_c_stops_cleanly_and_the_rerun_carries_on(work, tmp_path):
    # Long clips, so that Ctrl-C lands while videos are being written.
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    long = Track(
        points=np.concatenate([track.points, track.points[::-1]] * 2),
        indices=track.indices,
        fps=track.fps,
        image_size=track.image_size,
    )
    long.save(tmp_path / "long.track.json")
    face = str(demo_dir() / "face_a")
    lines = [{"bases": face, "track": "long.track.json", "output": f"c{i}.mp4"} for i in range(6)]
    (tmp_path / "m.jsonl").write_text("\n".join(json.dumps(x) for x in lines))
    out = tmp_path / "out"
    args = [sys.executable, "-m", "lipgl.cli", "batch", "m.jsonl", "-o", str(out)]
    args += ["--jobs", "2", "--method", "joint", "--preset", "fast"]
    # A session of its own: the signal goes to the whole group, as a terminal's Ctrl-C.
    proc = subprocess.Popen(
        args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    results = out / "results.jsonl"
    deadline = time.monotonic() + 120
    while not (results.is_file() and results.read_text()) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)  # into the next clips
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
    assert not partials(out)
    done = [r for r in records(results) if r["status"] == "done"]
    videos = sorted(out.glob("*.mp4"))
    assert 1 <= len(done) == len(videos) < 6
    for video in videos:
        assert len(frames_of(video)) == long.T, video
    rerun = lipgl(*args[3:], cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{6 - len(done)} done, 0 failed, {len(done)} skipped" in rerun.stdout


# --------------------------------------------------------------------------- manifest


def test_manifest_problems_name_line_and_field(work, tmp_path):
    bad = [
        '{"bases": "faces/a", "track": "tracks/s00.track.json", "output": "x.mp4"}',
        '{"bases": "faces/a", "track": "tracks/nope.json", "output": "y.mp4"}',
        "",
        "# a comment",
        "not json",
        '{"bases": "faces/a", "text": " ", "lang": "fr", "output": "t.mp4"}',
        '{"bases": "faces/a", "track": "tracks/s00.track.json", "output": "/abs.mp4"}',
        '{"bases": "faces/a", "track": "tracks/s00.track.json", "output": "../up.mp4"}',
        '{"bases": "faces/a", "track": "tracks/s00.track.json", "output": "v.avi"}',
        '{"bases": "faces/a", "track": "tracks/s00.track.json", "output": "X.mp4"}',
        '{"bases": "faces/a", "track": "tracks/s00.track.json", "output": "o.mp4", '
        '"options": {"k": 0, "presett": "fast", "size": "12x", "crf": 60, "align": 1}}',
        '{"bases": "tracks", "track": "tracks/s00.track.json", "output": "p.mp4", "trak": 1}',
        '{"track": "tracks/s00.track.json", "output": "q.mp4", "footage": "f.mp4"}',
        "[1, 2]",
    ]
    manifest = work / "bad.jsonl"
    manifest.write_text("\n".join(bad) + "\n")
    with pytest.raises(ManifestError) as info:
        load_manifest(manifest)
    found = {(p.line, p.field) for p in info.value.problems}
    assert found == {
        (2, "track"),
        (5, ""),
        (6, "text"),
        (6, "lang"),
        (7, "output"),
        (8, "output"),
        (9, "output"),
        (10, "output"),  # the same output as line 1 on a case-insensitive file system
        (11, "options.k"),
        (11, "options.presett"),
        (11, "options.size"),
        (11, "options.crf"),
        (11, "options.align"),
        (12, "bases"),
        (12, "trak"),
        (13, "bases"),
        (13, "footage"),
        (14, ""),
    }
    text = str(info.value)
    assert "line 6, field 'text': text must be the words to say" in text
    assert "did you mean 'preset'?" in text and "did you mean 'track'?" in text
    assert "'X.mp4' is already line 1's output" in text
    # The CLI lists every problem, one per line, and runs nothing.
    out = tmp_path / "out"
    proc = lipgl("batch", str(manifest), "-o", str(out))
    assert proc.returncode == 1
    assert "line 2, field 'track': track 'tracks/nope.json': no such file" in proc.stderr
    assert "18 problems (listed above); nothing was run" in proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("field", ["text", "audio", "cues", "footage"])
def test_speech_and_footage_fields_are_read_not_refused(work, field):
    # tests/test_batch_speech.py runs these jobs; here: the fields are checked like a track
    manifest = work / f"{field}.jsonl"
    manifest.write_text(json.dumps({"bases": "faces/a", field: "x", "output": "o.mp4"}) + "\n")
    if field == "text":
        (job,) = load_manifest(manifest)
        assert (job.driver, job.text, job.track) == ("text", "x", None)
        return
    with pytest.raises(ManifestError, match=rf"line 1, field '{field}': {field} 'x': no such"):
        load_manifest(manifest)


def test_paths_are_relative_to_the_manifest_and_defaults_merge(work, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sub = work / "sub"
    sub.mkdir(exist_ok=True)
    (sub / "m.jsonl").write_text(
        json.dumps(
            {
                "bases": "../faces/b",
                "track": "../tracks/s01.track.json",
                "output": "deep/x.mkv",
                "options": {"transfer_from": "../faces/a", "preset": "fast", "size": "128x96"},
            }
        )
    )
    (job,) = load_manifest(sub / "m.jsonl", defaults={"preset": "ultrafast", "method": "joint"})
    assert job.bases == work / "faces" / "b" and job.track == work / "tracks" / "s01.track.json"
    assert job.options.transfer_from == work / "faces" / "a"
    assert job.id == job.output == "deep/x.mkv"
    assert (job.options.preset, job.options.method, job.options.size) == (
        "fast",
        "joint",
        (128, 96),
    )
    assert tuple(Options.__dataclass_fields__) == OPTIONS


def test_an_output_that_would_replace_an_input_is_refused(work, tmp_path):
    import lipgl.batch

    face = tmp_path / "face"
    shutil.copytree(demo_dir() / "face_a", face)
    manifest = tmp_path / "m.jsonl"
    manifest.write_text(
        json.dumps(
            {"bases": "face", "track": str(work / "tracks/s00.track.json"), "output": "x.mp4"}
        )
    )
    with pytest.raises(ManifestError, match="line 1, field 'output'.*inside the base set"):
        lipgl.batch.run(manifest, face / "renders")
    assert not (face / "renders").exists()


# --------------------------------------------------------------------------- workers


def test_job_queue_keeps_each_worker_on_its_base_set(work):
    jobs = load_manifest(work / "jobs.jsonl")
    groups = [j.group for j in jobs]
    queue = JobQueue(jobs)
    first = queue.take()
    second = queue.take(busy=[first.group])
    assert first.group != second.group  # two workers start on two base sets
    third = queue.take(first.group, busy=[second.group])
    assert third.group == first.group  # a worker stays on its base set
    taken = [first, second, third]
    while (job := queue.take(taken[-1].group)) is not None:
        taken.append(job)
    assert sorted(j.line for j in taken) == [j.line for j in jobs] and not len(queue)
    # One worker alone walks through each base set once.
    changes = sum(a.group != b.group for a, b in zip(taken[2:], taken[3:], strict=False))
    assert changes <= len(set(groups))


def test_a_runner_builds_one_synthesizer_per_base_set(work, tmp_path):
    jobs = [j for j in load_manifest(work / "jobs.jsonl", {"preset": "ultrafast"})][:6]
    jobs = [j for j in jobs if j.line != BROKEN_LINE]
    runner = JobRunner(tmp_path)
    try:
        results = [runner.run(j) for j in jobs]
    finally:
        runner.close()
    assert [r.status for r in results] == ["done"] * len(jobs)
    assert runner.contexts_made == len({j.group for j in jobs}) == 2


def test_a_script_without_a_main_guard_is_told_why(work, tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(
        "import lipgl.batch\n"
        f"lipgl.batch.run({str(work / 'jobs.jsonl')!r}, {str(tmp_path / 'o')!r}, jobs=1)\n"
    )
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode != 0
    assert "if __name__ ==" in proc.stderr.splitlines()[-1]
    assert not (tmp_path / "o" / "results.jsonl").exists()


def test_the_readme_batch_block_runs_as_written(tmp_path):
    text = (ROOT / "README.md").read_text()
    section = text.split("## Many clips at once", 1)[1].split("\n## ", 1)[0]
    (block,) = [b for b in section.split("```sh\n")[1:]]
    block = block.split("```", 1)[0]
    # The block's files: two faces and two tracks, from the demo.
    (tmp_path / "faces").mkdir()
    (tmp_path / "faces" / "anna").symlink_to(demo_dir() / "face_a", target_is_directory=True)
    (tmp_path / "faces" / "ben").symlink_to(demo_dir() / "face_b", target_is_directory=True)
    (tmp_path / "tracks").mkdir()
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    slice_track(track, 0, 12).save(tmp_path / "tracks" / "hello.track.json")
    slice_track(track, 20, 12).save(tmp_path / "tracks" / "thanks.track.json")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run(
        ["bash", "-e", "-o", "pipefail", "-c", block],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 done, 0 failed" in proc.stdout
    for name in ("anna/hello.mp4", "anna/thanks.mp4", "ben/hello.mp4"):
        assert len(frames_of(tmp_path / "clips" / name)) == 12, name


# --------------------------------------------------------------------------- resuming


def _small_manifest(folder: Path, count: int, frames: int = 8) -> Path:
    """``count`` short face_a jobs (``c0.mp4`` ...) in ``folder``; the manifest's path."""
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    slice_track(track, 0, frames).save(folder / "short.track.json")
    face = str(demo_dir() / "face_a")
    lines = [
        {"bases": face, "track": "short.track.json", "output": f"c{i}.mp4"} for i in range(count)
    ]
    manifest = folder / "m.jsonl"
    manifest.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    return manifest


def test_overwrite_renders_finished_clips_again(tmp_path: Path) -> None:
    """``--overwrite`` re-renders outputs a resume would skip: a stale one is replaced.

    The stale output is junk bytes where a finished clip was: only a real render
    (not a skip, not a touch of the old file) turns it back into a decodable video.
    """
    _small_manifest(tmp_path, 2)
    out = tmp_path / "out"
    args = ("batch", "m.jsonl", "-o", str(out), "--jobs", "1", "--preset", "ultrafast")
    first = lipgl(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    stale = b"not a video: left by an older, wrong render"
    (out / "c0.mp4").write_bytes(stale)
    kept = (out / "c1.mp4").stat().st_ino
    resumed = lipgl(*args, cwd=tmp_path)  # without --overwrite: both skipped, junk kept
    assert "0 done, 0 failed, 2 skipped" in resumed.stdout, resumed.stdout + resumed.stderr
    assert (out / "c0.mp4").read_bytes() == stale
    again = lipgl(*args, "--overwrite", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "2 done, 0 failed, 0 skipped" in again.stdout, again.stdout + again.stderr
    assert [r["status"] for r in records(out / "results.jsonl")[4:]] == ["done", "done"]
    assert len(frames_of(out / "c0.mp4")) == 8
    assert (out / "c1.mp4").stat().st_ino != kept  # replaced by a new file, atomically
    assert not partials(out)


def _workers_of(pid: int) -> list[int]:
    """The multiprocessing-spawned worker processes whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        if parent == pid and b"spawn_main" in cmd:
            found.append(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finding the worker needs /proc")
def test_a_killed_worker_leaves_no_partial_and_the_rerun_renders_its_job(tmp_path: Path) -> None:
    """A worker killed outright (SIGKILL: no clean-up of its own) mid-clip.

    The parent must remove the worker's temporary ``.NAME.partial-XXXXXXXX.SUFFIX``
    file (``remove_partials``), fail that job only, and the next run must render
    it (done, not skipped).
    """
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    long = Track(
        points=np.concatenate([track.points, track.points[::-1]]),
        indices=track.indices,
        fps=track.fps,
        image_size=track.image_size,
    )
    long.save(tmp_path / "long.track.json")
    _small_manifest(tmp_path, 2)
    lines = (tmp_path / "m.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    first["track"] = "long.track.json"  # c0: long enough to be killed while it is written
    (tmp_path / "m.jsonl").write_text("\n".join([json.dumps(first), lines[1]]) + "\n")
    out = tmp_path / "out"
    args = ["batch", "m.jsonl", "-o", str(out), "--jobs", "1", "--preset", "ultrafast"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "lipgl.cli", *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not partials(out) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        (temp,) = partials(out)
        assert temp.name.startswith(".c0.mp4.partial-") and temp.suffix == ".mp4"
        (worker,) = _workers_of(proc.pid)
        os.kill(worker, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, stderr
    assert "1 done, 1 failed, 0 skipped" in stdout, stdout + stderr
    (killed,) = [r for r in records(out / "results.jsonl") if r["status"] == "failed"]
    assert killed["output"] == "c0.mp4" and "worker process died" in killed["error"]
    assert not partials(out), "the killed worker's temporary file was left behind"
    assert not (out / "c0.mp4").exists()
    rerun = lipgl(*args, cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert "1 done, 0 failed, 1 skipped" in rerun.stdout, rerun.stdout + rerun.stderr
    assert [r["status"] for r in records(out / "results.jsonl")[2:]] == ["skipped", "done"]
    assert len(frames_of(out / "c0.mp4")) == long.T
    assert not partials(out)


def test_a_stale_partial_is_not_a_finished_output(tmp_path: Path) -> None:
    """A ``.partial`` left by a run killed outright (parent and all) is not the clip.

    The resume must render the job (done, not skipped) and write the real output,
    never take or rename the half-written temporary file.
    """
    _small_manifest(tmp_path, 2)
    out = tmp_path / "out"
    out.mkdir()
    stale = out / ".c0.mp4.partial-0badf00d.mp4"  # lipgl._io's temporary name
    stale.write_bytes(b"\x00\x00\x00\x18ftypisom half-written")
    args = ("batch", "m.jsonl", "-o", str(out), "--jobs", "1", "--preset", "ultrafast")
    proc = lipgl(*args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "2 done, 0 failed, 0 skipped" in proc.stdout, proc.stdout + proc.stderr
    assert [r["status"] for r in records(out / "results.jsonl")] == ["done", "done"]
    assert len(frames_of(out / "c0.mp4")) == len(frames_of(out / "c1.mp4")) == 8
