"""Benchmark of ``lipgl dub`` and region rendering, ratios taken in one run.

At 512x512 and 1920x1080 footage (GRID s2 ``pwij3p`` upscaled: the face scaled
with the frame, the sides padded at 1080p so the face is a realistic share of a
wide frame), on the 2-core machine:

- ``region / whole``: the mouth region of :func:`lipgl.dub.dub` drawn by
  ``Renderer.render_region`` against the whole frame drawn by ``Renderer.render``
  (today's ``lipgl render``) at the same output size (target >= 5x at 1080p);
- ``dub / transcode``: ``lipgl.dub.dub`` end to end (decode, landmarks, region
  render, composite, x264 ``veryfast``) against merely decoding and re-encoding the
  same footage with the same preset (target >= 0.75), in three alternating rounds
  (the median of the rounds' ratios), also with ``track_every=2``;
- each stage of a dub alone (decode, encode, mediapipe, geometry, render, colour
  match, composite), wall and CPU milliseconds a frame: where the time goes;
- ``region="auto" / whole``: whole-frame synthesis frames per second with
  ``Synthesizer(region="auto")`` against the default (target >= 4x at 1080p),
  rendering only, the first two frames (set-up) untimed;
- peak memory (VmHWM, each run in its own process) of dubbing a 10-second footage
  and a longer one (60 s by default, 10 minutes with ``--long``), x264
  ``ultrafast`` (memory is the measure there, not speed): flat means the long
  run's peak within 10 % of the short one's.

Run it as ``flock /tmp/lipgl-bench.lock .venv/bin/python benchmarks/dub.py``;
results go to ``benchmarks/results/dub.json`` (``--json`` elsewhere). ``--part
speed`` or ``--part memory`` runs one part and keeps the other part of the JSON
(the 10-minute memory run takes about half an hour: run it alone, not beside a
timing run). Needs ``../shared/data/grid`` (GRID clips) and ``lipgl[track]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import RESULTS, loadavg, machine_info, now_iso, table, write_json_atomic  # noqa: E402

from lipgl.drive.base import Motion  # noqa: E402
from lipgl.dub.composite import colour_offset, composite  # noqa: E402
from lipgl.dub.footage import FaceTracker  # noqa: E402
from lipgl.dub.region import mouth_region  # noqa: E402
from lipgl.dub.run import dub, head_similarity, mouth_driver, region_renderer  # noqa: E402
from lipgl.gl.renderer import Renderer  # noqa: E402
from lipgl.realface import landmarks as lm  # noqa: E402
from lipgl.realface.bases import bases_from_video  # noqa: E402
from lipgl.realface.landmarks import track_video  # noqa: E402
from lipgl.synth import Synthesizer  # noqa: E402
from lipgl.video import VideoWriter, read_frames, write_video  # noqa: E402

GRID = HERE.parent.parent / "shared" / "data" / "grid"
BASES_CLIP = GRID / "id2_vcd_swwp2s.mpg"
FOOTAGE_CLIP = GRID / "pwij3p.mpg"
SIZES = {"512x512": (512, 512), "1920x1080": (1920, 1080)}
PRESET = "veryfast"
ROUNDS = 3  # transcode / dub rounds, alternating
# Memory is the measure of the long runs, not speed: the fastest preset, so that a
# 10-minute 1080p footage is dubbed in a quarter of an hour on 2 cores.
MEMORY_PRESET = "ultrafast"
TAG = "DUB-RESULT "


def _upscale(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    fh, fw = frame.shape[:2]
    if w == h:  # the central square, scaled
        x0 = (fw - fh) // 2
        return np.asarray(Image.fromarray(frame[:, x0 : x0 + fh]).resize(size, Image.BILINEAR))
    sw = round(fw * h / fh)
    scaled = np.asarray(Image.fromarray(frame).resize((sw, h), Image.BILINEAR))
    left = (w - sw) // 2
    return np.pad(scaled, ((0, 0), (left, w - sw - left), (0, 0)), mode="edge")


def make_footage(path: Path, size: tuple[int, int], frames: int) -> Path:
    """The GRID clip upscaled to ``size``, played back and forth to ``frames`` frames."""
    clip = [_upscale(f, size) for f in read_frames(FOOTAGE_CLIP)]
    period = 2 * len(clip) - 2

    def gen():
        for t in range(frames):
            p = t % period
            yield clip[p if p < len(clip) else period - p]

    return write_video(path, gen(), fps=25, crf=20, preset="ultrafast")


def _median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def _cpu() -> float:
    return time.process_time()  # every thread of this process


def repeat(motion: Motion, frames: int) -> Motion:
    """``motion`` looped to ``frames`` frames at 25 fps (its head kept: see Motion.head)."""
    coeffs = np.resize(motion.coeffs, (frames, motion.coeffs.shape[1]))
    return Motion(motion.model, coeffs, 25, motion.head)


def measure_stages(footage: Path, bases, motion, size) -> dict:
    """Each stage of a dub alone, one after the other in this thread: ms a frame.

    ``wall`` is the stage's time, ``cpu`` the process's CPU time meanwhile (the
    stage's helper threads included: x264's, mediapipe's, llvmpipe's).
    """
    frames = []
    out = {}

    def stage(key, run):
        c0, t0 = _cpu(), time.perf_counter()
        count = run()
        out[key] = {"wall": (time.perf_counter() - t0) / count * 1e3,
                    "cpu": (_cpu() - c0) / count * 1e3}  # fmt: skip

    def decode():
        frames.extend(read_frames(footage))
        return len(frames)

    def encode():
        with VideoWriter(footage.with_suffix(".enc.mp4"), 25, crf=18, preset=PRESET) as w:
            for f in frames:
                w.write(f)
        return len(frames)

    faces = []

    def track():
        tracker = FaceTracker(cache=False)
        faces.extend(tracker.find(i, f) for i, f in enumerate(frames))
        tracker.close()
        return len(frames)

    region = mouth_region(np.asarray(bases.points).mean(axis=0))
    anchor = np.asarray(bases.points).mean(axis=0)[list(lm.STABLE)]
    to_base = np.array(bases.size) / np.array(size)
    jobs, boxes = [], []

    def geometry():
        for t, face in enumerate(faces):
            shape = head_similarity(anchor, face)(motion.model.reconstruct(motion.coeffs[t]))
            verts = region.vertices(shape, ring_from=face) * to_base
            jobs.append((verts, motion.model.texture_weights(motion.coeffs[t], power=3.0)))
        return len(faces)

    renderer, rr = region_renderer(bases, region, size)
    with renderer:
        stage("decode", decode)
        stage("encode", encode)
        stage("mediapipe", track)
        stage("geometry", geometry)
        renderer.render_region(jobs[0][0], jobs[0][1], rr)  # llvmpipe's first-draw compile

        def render():
            boxes.extend(renderer.render_region(v, w, rr) for v, w in jobs)
            return len(jobs)

        stage("render", render)

    def colour():
        for (rgba, (x0, y0, x1, y1)), f in zip(boxes, frames, strict=True):
            colour_offset(rgba, f[y0:y1, x0:x1])
        return len(boxes)

    def paste():
        for (rgba, box), f in zip(boxes, frames, strict=True):
            composite(f, rgba, box, (2.0, -1.0, 3.0))
        return len(boxes)

    stage("colour match", colour)
    stage("composite", paste)
    return out


def measure_size(name: str, size, bases, track, folder: Path, frames: int) -> dict:
    footage = make_footage(folder / f"footage_{name}.mp4", size, frames)
    driver = mouth_driver(track, bases)
    motion = driver.motion(bases)
    stages = measure_stages(
        footage,
        bases,
        repeat(motion, frames),
        size,
    )
    # Region against whole frame, the same frame: the dub's region at the footage's face.
    face = lm.detect_landmarks(next(iter(read_frames(footage))))
    mean = np.asarray(bases.points).mean(axis=0)
    shape = head_similarity(mean[list(lm.STABLE)], face)(
        motion.model.reconstruct(motion.coeffs[10])
    )
    weights = motion.model.texture_weights(motion.coeffs[10], power=3.0)
    region = mouth_region(mean)
    to_base = np.array(bases.size) / np.array(size)
    verts = region.vertices(shape, ring_from=face) * to_base
    renderer, rr = region_renderer(bases, region, size)
    with renderer, Renderer(bases, size=size) as whole:
        renderer.render_region(verts, weights, rr)
        whole.render(shape, weights)
        region_ms = _median_ms(lambda: renderer.render_region(verts, weights, rr), 40)
        whole_ms = _median_ms(lambda: whole.render(shape, weights), 20)
        _, box = renderer.render_region(verts, weights, rr)
    # Whole-frame synthesis, default against region="auto" (rendering only).
    # Set-up excluded, as in pipeline.py: the first two frames (the whole first frame,
    # and the first region draw, where llvmpipe compiles the scissored variant) untimed.
    rates = {}
    synth_motion = repeat(motion, frames)
    for region_mode in (None, "auto"):
        with Synthesizer(bases, size=size, region=region_mode) as synth:
            steps = synth.frames(synth_motion)
            next(steps), next(steps)
            t0 = time.perf_counter()
            count = sum(1 for _ in steps)
            rates[str(region_mode)] = count / (time.perf_counter() - t0)
    # dub end to end against a transcode with the same preset, in alternating rounds
    # (the machine is shared: a burst of other work then hits both alike); the ratio is
    # the median of the rounds' ratios. Also dub with `track_every=2` (mediapipe on
    # every other frame, interpolated between: an option, off by default).
    out = folder / f"out_{name}.mp4"
    long_motion = repeat(motion, frames)
    # The set-up a dub pays once (mediapipe's graph, the GL context, the first draw):
    # a one-frame dub.
    t0 = time.perf_counter()
    dub(footage, bases, repeat(motion, 1), out, preset=PRESET, loop="none")
    setup_s = time.perf_counter() - t0
    # The ceiling: a dub whose faces are known beforehand (landmarks cost nothing), to
    # tell the landmarks' share of the dub's cost from the render's and the paste's.
    tracker = FaceTracker(cache=False)
    known = [tracker.find(i, f) for i, f in enumerate(read_frames(footage))]
    tracker.close()
    variants = (
        ("dub_fps", {}),
        ("dub_every2_fps", {"track_every": 2}),
        ("dub_known_faces_fps", {"faces": lambda i, _frame: known[i]}),
    )
    rounds = []
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        write_video(out, read_frames(footage), fps=25, crf=18, preset=PRESET)
        row = {"transcode_fps": frames / (time.perf_counter() - t0)}
        for key, options in variants:
            t0 = time.perf_counter()
            result = dub(footage, bases, long_motion, out, preset=PRESET, loop="none", **options)
            row[key] = result.frames / (time.perf_counter() - t0)
        rounds.append(row)

    def median(key):
        return float(np.median([r[key] for r in rounds]))

    def ratio(key):
        return float(np.median([r[key] / r["transcode_fps"] for r in rounds]))

    return {
        "size": list(size),
        "frames": frames,
        "region_box": list(box),
        "region_ms": region_ms,
        "whole_ms": whole_ms,
        "region_speedup": whole_ms / region_ms,
        "synth_fps": rates["None"],
        "synth_region_auto_fps": rates["auto"],
        "region_auto_speedup": rates["auto"] / rates["None"],
        "transcode_fps": median("transcode_fps"),
        "dub_fps": median("dub_fps"),
        "dub_over_transcode": ratio("dub_fps"),
        "dub_every2_fps": median("dub_every2_fps"),
        "dub_every2_over_transcode": ratio("dub_every2_fps"),
        "dub_known_faces_fps": median("dub_known_faces_fps"),
        "dub_known_faces_over_transcode": ratio("dub_known_faces_fps"),
        "rounds": rounds,
        "setup_s": setup_s,
        "stages_ms": stages,
        "passed_through": result.passed_through,
    }


def memory_child(footage: str, frames: int, bases_dir: str, track_path: str, preset: str) -> None:
    """One dub in this process; prints its peak RSS (VmHWM)."""
    from lipgl.model.baseset import BaseSet
    from lipgl.model.track import Track

    bases = BaseSet.load(bases_dir)
    motion = mouth_driver(Track.load(track_path), bases).motion(bases)
    long_motion = repeat(motion, frames)
    out = Path(footage).with_suffix(".out.mp4")
    t0 = time.perf_counter()
    result = dub(footage, bases, long_motion, out, preset=preset, loop="none")
    Path(out).unlink()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(TAG + json.dumps({"frames": result.frames, "peak_rss_mb": peak,
                            "fps": result.frames / (time.perf_counter() - t0)}))  # fmt: skip


def measure_memory(folder: Path, bases_dir: Path, track_path: Path, long_frames: int) -> dict:
    rows = {}
    for label, frames in (("10 s", 250), (f"{long_frames / 25:g} s", long_frames)):
        footage = make_footage(folder / f"mem_{frames}.mp4", (1920, 1080), frames)
        cmd = [sys.executable, __file__, "--memory-child", str(footage), str(frames),
               str(bases_dir), str(track_path), MEMORY_PRESET]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode:
            raise SystemExit(f"memory run failed: {proc.stderr.strip()[-2000:]}")
        line = next(x for x in proc.stdout.splitlines() if x.startswith(TAG))
        rows[label] = json.loads(line[len(TAG) :])
        footage.unlink()
    short, long = rows.values()
    return {
        "preset": MEMORY_PRESET,
        "runs": rows,
        "long_over_short": long["peak_rss_mb"] / short["peak_rss_mb"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, default=RESULTS / "dub.json")
    parser.add_argument("--long", action="store_true", help="memory: a 10-minute footage")
    parser.add_argument("--quick", action="store_true", help="tiny smoke run (no JSON)")
    parser.add_argument(
        "--part",
        choices=("all", "speed", "memory"),
        default="all",
        help="run only the timings or only the memory runs; the other part of an existing "
        "JSON is kept",
    )
    parser.add_argument("--memory-child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        footage, frames, bases_dir, track_path, preset = args.memory_child
        memory_child(footage, int(frames), bases_dir, track_path, preset)
        return
    if not GRID.is_dir():
        raise SystemExit(f"needs the GRID clips in {GRID}")
    start_load = loadavg()
    bases = bases_from_video(BASES_CLIP, m=6)
    track = track_video(FOOTAGE_CLIP).track
    results = memory = None
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.part in ("all", "speed"):
            frames = 30 if args.quick else 150
            results = {}
            for name, size in SIZES.items():
                results[name] = measure_size(name, size, bases, track, folder, frames)
                print(f"{name}: {json.dumps(results[name])}", flush=True)
            speed_end_load = loadavg()
        if args.part in ("all", "memory") and not args.quick:
            bases.save(folder / "bases")
            track.save(folder / "track.json")
            memory_load = loadavg()
            memory = measure_memory(folder, folder / "bases", folder / "track.json",
                                    15000 if args.long else 1500)  # fmt: skip
            memory.update(date=now_iso(), command=" ".join(sys.argv),
                          loadavg_at_start=memory_load, loadavg_at_end=loadavg())  # fmt: skip
    if results is not None:
        rows = [
            [name, r["whole_ms"], r["region_ms"], r["region_speedup"], r["synth_fps"],
             r["synth_region_auto_fps"], r["region_auto_speedup"], r["transcode_fps"],
             r["dub_fps"], r["dub_over_transcode"], r["dub_every2_over_transcode"],
             r["dub_known_faces_over_transcode"]]
            for name, r in results.items()
        ]  # fmt: skip
        print(table(["footage", "whole ms", "region ms", "region x", "synth fps", "auto fps",
                     "auto x", "transcode fps", "dub fps", "dub/transcode",
                     "every-2 dub/transcode", "known-faces dub/transcode"], rows))  # fmt: skip
        names = list(next(iter(results.values()))["stages_ms"])
        rows = [[name] + [f"{r['stages_ms'][k]['wall']:.2f} / {r['stages_ms'][k]['cpu']:.2f}"
                          for k in names] for name, r in results.items()]  # fmt: skip
        print("each stage alone, ms a frame, wall / CPU:")
        print(table(["footage", *names], rows))
    if memory is not None:
        for label, r in memory["runs"].items():
            print(f"memory, {label} of 1080p footage: peak RSS {r['peak_rss_mb']:.0f} MiB "
                  f"({r['frames']} frames, {r['fps']:.1f} fps)")  # fmt: skip
        print(f"long / short peak: {memory['long_over_short']:.3f}")
    if args.quick:
        return
    # One part alone keeps the other part of the last run's JSON.
    data = json.loads(args.json.read_text()) if args.json.is_file() else {}
    if results is not None:
        with Renderer(bases) as r:
            gl = dict(r.limits)
        machine = machine_info(gl, start_load)
        machine["loadavg_at_end"] = speed_end_load
        data.update(date=now_iso(), command=" ".join(sys.argv), preset=PRESET, sizes=results,
                    machine=machine)  # fmt: skip
    if memory is not None:
        data["memory"] = memory
    write_json_atomic(args.json, data)
    print(f"wrote {args.json} (load average at start {start_load}, at end {loadavg()})")


if __name__ == "__main__":
    main()
