"""Render-to-MP4 throughput: fit + render + encode, streamed, and its parts.

Run from the repository root (after ``pip install '.[bench]'``)::

    python benchmarks/pipeline.py              # full run: benchmarks/results/pipeline.json
    python benchmarks/pipeline.py --quick --json /tmp/p.json   # a smoke test, seconds

At 512x512 with m = 6 bases, a track of 250 frames (10 tracked lip points per
frame) is turned into an H.264 MP4 with x264 preset ``veryfast``. Every
configuration runs in its own subprocess, so that its peak memory (VmHWM) is its
own; the configurations are run in turn, ``--repeat`` times, and the medians are
reported:

``render``
    ``Synthesizer.frames(track)`` consumed and dropped: the fit of the whole track
    plus, per frame, reconstruct + texture weights + one GL pass + read-back.
``encode``
    The same frames, rendered beforehand into memory (untimed), fed to
    ``VideoWriter.write`` one after the other in one thread, ``close()`` included.
``stream``
    ``write_video(path, Synthesizer.frames(track), preset="veryfast")``: rendering in
    the calling thread, encoding in lipgl's encoder thread, a bounded queue between.
    This is the end-to-end number.
``stream_long``
    The same with a 10x longer track (2500 frames), once, to show that the peak
    memory does not grow with the track.

The serial rate ``1 / (1 / render + 1 / encode)`` is what doing the two one after
the other would give; ``stream / serial`` above 1 means the two overlap.
Set-up (GL context, texture upload, shape model, one untimed frame that makes
llvmpipe compile its shaders) is timed separately and is not in the rates.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    RESULTS,
    command_line,
    loadavg,
    machine_info,
    now_iso,
    table,
    write_json_atomic,
)
from synthetic import LIP_INDICES, synthetic_baseset, synthetic_track_points  # noqa: E402

HERE = Path(__file__).resolve().parent
TARGET_FPS = 60.0  # end-to-end at 512x512, preset veryfast
TARGET_OVERLAP = 0.9  # stream rate / serial rate at least
RESULT_TAG = "PIPELINE-RESULT "


# --------------------------------------------------------------------------- inputs


def demo_face():
    """The demo base set ``face_a`` and its track, or None when the demo data is absent."""
    try:
        from lipgl.demo import demo_dir

        folder = demo_dir()
    except Exception:  # no demo data in this installation / checkout
        return None
    from lipgl.model.baseset import BaseSet
    from lipgl.model.track import Track

    return BaseSet.load(folder / "face_a"), Track.load(folder / "konnichiwa.track.json")


def make_inputs(bases: str, size: tuple[int, int], frames: int):
    """(base set, track of ``frames`` frames, description) for a configuration.

    ``bases="demo"`` uses lipgl's demo face A and its track, played forwards and
    backwards until ``frames`` frames (no jump at the joins); ``"synthetic"`` the
    face-like base set of ``benchmarks/synthetic.py`` at ``size`` and a track of its
    10 lip points moving through the vowels.
    """
    from lipgl.model.track import Track

    if bases == "demo":
        loaded = demo_face()
        if loaded is None:
            raise SystemExit("--bases demo: lipgl's demo data is not installed")
        baseset, track = loaded
        points = np.asarray(track.points)
        cycle = np.concatenate([points, points[::-1]], axis=0)
        reps = -(-frames // len(cycle))
        tiled = np.concatenate([cycle] * reps, axis=0)[:frames]
        return (
            baseset,
            Track(tiled, track.indices, track.fps, track.image_size),
            f"lipgl demo face_a ({baseset.width}x{baseset.height}, m={baseset.m}, "
            f"n={baseset.n}), konnichiwa track ({track.p} points) played back and forth",
        )
    baseset = synthetic_baseset(size)
    pts = synthetic_track_points(np.asarray(baseset.points), frames)
    return (
        baseset,
        Track(pts, LIP_INDICES, 25.0, size),
        f"synthetic face ({size[0]}x{size[1]}, m={baseset.m}, n={baseset.n}), "
        f"{len(LIP_INDICES)} lip points moving through the vowels",
    )


# --------------------------------------------------------------------------- worker


def peak_rss_mb() -> float:
    """This process's resident-set high-water mark (VmHWM) in MiB."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def current_rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def run_worker(cfg: dict) -> dict:
    """Run one configuration in this process and return its measurements."""
    from lipgl.synth import Synthesizer
    from lipgl.video import VideoWriter, probe, write_video

    kind, frames = cfg["kind"], cfg["frames"]
    t0 = time.perf_counter()
    baseset, track, _ = make_inputs(cfg["bases"], tuple(cfg["size"]), frames)
    synth = Synthesizer(baseset)
    renderer = synth.renderer  # GL context + texture upload: set-up, not timed below
    # One untimed frame: llvmpipe compiles the shaders at the first draw.
    renderer.render(baseset.points[0], np.eye(baseset.m)[0])
    info = dict(renderer.ctx.info)
    setup_s = time.perf_counter() - t0
    result = {"kind": kind, "frames": frames, "setup_s": setup_s}
    out_dir = Path(cfg["workdir"])
    video = out_dir / f"{kind}-{frames}-{os.getpid()}.mp4"
    options = {"fps": track.fps, "crf": cfg["crf"], "preset": cfg["preset"]}
    try:
        if kind == "render":
            t0 = time.perf_counter()
            it = synth.frames(track)  # fits the whole track now
            t_fit = time.perf_counter() - t0
            count = 0
            for _ in it:
                count += 1
            elapsed = time.perf_counter() - t0
            result.update(fit_s=t_fit, seconds=elapsed, fps=count / elapsed)
        elif kind == "encode":
            held = list(synth.frames(track))  # untimed: encode-only needs the frames ready
            rss_before = current_rss_mb()
            t0 = time.perf_counter()
            with VideoWriter(video, **options) as writer:
                for frame in held:
                    writer.write(frame)
            elapsed = time.perf_counter() - t0
            result.update(seconds=elapsed, fps=frames / elapsed, rss_before_mb=rss_before)
        elif kind == "stream":
            rss_before = current_rss_mb()
            t0 = time.perf_counter()
            write_video(video, synth.frames(track), queue_size=cfg["queue_size"], **options)
            elapsed = time.perf_counter() - t0
            result.update(seconds=elapsed, fps=frames / elapsed, rss_before_mb=rss_before)
        else:
            raise SystemExit(f"unknown worker kind {kind!r}")
        if video.exists():
            meta = probe(video)
            if meta["frames"] != frames:
                raise SystemExit(f"{video} has {meta['frames']} frames, expected {frames}")
            result.update(video_bytes=video.stat().st_size, video_frames=meta["frames"])
    finally:
        synth.close()
        if video.exists():
            video.unlink()
    result["peak_rss_mb"] = peak_rss_mb()
    result["gl_info"] = {k: info.get(k, "?") for k in ("GL_RENDERER", "GL_VENDOR", "GL_VERSION")}
    return result


def spawn(cfg: dict) -> dict:
    """Run one configuration in a fresh Python process; return its measurements."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(cfg)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(
            f"benchmark worker {cfg['kind']} ({cfg['frames']} frames) failed with exit code "
            f"{proc.returncode}:\n{proc.stderr.strip()}"
        )
    for line in proc.stdout.splitlines():
        if line.startswith(RESULT_TAG):
            return json.loads(line[len(RESULT_TAG) :])
    raise SystemExit(f"benchmark worker {cfg['kind']} printed no result:\n{proc.stdout}")


# --------------------------------------------------------------------------- main


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WxH, e.g. 512x512, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"size must be at least 16x16, got {text!r}")
    return w, h


def median_of(runs: list[dict], key: str) -> float:
    return float(statistics.median(r[key] for r in runs))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=250, help="track length (default 250)")
    parser.add_argument(
        "--long-frames",
        type=int,
        default=2500,
        help="length of the long track for the memory check (default 2500)",
    )
    parser.add_argument(
        "--size",
        type=parse_size,
        default=(512, 512),
        help="frame size of the synthetic base set (default 512x512)",
    )
    parser.add_argument(
        "--bases",
        choices=("auto", "demo", "synthetic"),
        default="auto",
        help="demo: lipgl's demo face A (512x512) and its track; synthetic: "
        "benchmarks/synthetic.py at --size; auto (default): demo when "
        "installed, else synthetic",
    )
    parser.add_argument("--preset", default="veryfast", help="x264 preset (default veryfast)")
    parser.add_argument("--crf", type=float, default=18, help="x264 crf (default 18)")
    parser.add_argument(
        "--queue-size",
        type=int,
        default=8,
        help="write_video's queue between renderer and encoder (default 8)",
    )
    parser.add_argument(
        "--repeat",
        type=int,
        default=5,
        help="runs of each 250-frame configuration, taken in turn (default 5)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smoke test: synthetic 64x64, 2 frames (long: 6), one repeat",
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        help="output JSON (default benchmarks/results/pipeline.json; "
        "pipeline-quick.json with --quick)",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.worker:
        print(RESULT_TAG + json.dumps(run_worker(json.loads(args.worker))), flush=True)
        return 0

    if args.quick:
        frames, long_frames, repeat, size, bases = 2, 6, 1, (64, 64), "synthetic"
    else:
        frames, long_frames, repeat, size = args.frames, args.long_frames, args.repeat, args.size
        bases = args.bases
    if bases == "auto":
        bases = "demo" if demo_face() is not None else "synthetic"
    if frames < 1 or long_frames < 1 or repeat < 1:
        parser.error("--frames, --long-frames and --repeat must be at least 1")
    out_path = args.json or RESULTS / ("pipeline-quick.json" if args.quick else "pipeline.json")
    baseset, _, description = make_inputs(bases, size, 1)
    size = baseset.size

    runs: dict[str, list[dict]] = {"render": [], "encode": [], "stream": []}
    load_at_start = loadavg()
    with tempfile.TemporaryDirectory(prefix="lipgl-bench-") as workdir:
        common = {
            "bases": bases,
            "size": list(size),
            "preset": args.preset,
            "crf": args.crf,
            "queue_size": args.queue_size,
            "workdir": workdir,
        }
        for r in range(repeat):
            for kind in runs:
                res = spawn({**common, "kind": kind, "frames": frames})
                runs[kind].append(res)
                print(
                    f"run {r + 1}/{repeat} {kind:6s} {frames} frames: {res['fps']:7.1f} fps, "
                    f"peak RSS {res['peak_rss_mb']:.0f} MiB",
                    flush=True,
                )
        long_run = spawn({**common, "kind": "stream", "frames": long_frames})
        print(
            f"stream {long_frames} frames: {long_run['fps']:7.1f} fps, "
            f"peak RSS {long_run['peak_rss_mb']:.0f} MiB",
            flush=True,
        )

    render_fps = median_of(runs["render"], "fps")
    encode_fps = median_of(runs["encode"], "fps")
    stream_fps = median_of(runs["stream"], "fps")
    serial_fps = 1.0 / (1.0 / render_fps + 1.0 / encode_fps)
    peak_short = max(r["peak_rss_mb"] for r in runs["stream"])
    rates = {
        "render_fps": render_fps,
        "encode_fps": encode_fps,
        "stream_fps": stream_fps,
        "serial_fps": serial_fps,
        "stream_over_serial": stream_fps / serial_fps,
        "stream_long_fps": long_run["fps"],
        # The same ratio within each round (render, encode, stream run back to back):
        # its spread shows how much load from other processes moved the numbers.
        "stream_over_serial_per_round": [
            s["fps"] * (1.0 / r["fps"] + 1.0 / e["fps"])
            for r, e, s in zip(runs["render"], runs["encode"], runs["stream"], strict=True)
        ],
    }
    memory = {
        "stream_frames": frames,
        "stream_peak_rss_mb": peak_short,
        "stream_long_frames": long_frames,
        "stream_long_peak_rss_mb": long_run["peak_rss_mb"],
        "long_over_short": long_run["peak_rss_mb"] / peak_short,
    }
    is_target = size == (512, 512) and args.preset == "veryfast" and not args.quick
    targets = None
    if is_target:
        targets = {
            "stream_fps": stream_fps,
            "stream_fps_min": TARGET_FPS,
            "stream_over_serial": rates["stream_over_serial"],
            "stream_over_serial_min": TARGET_OVERLAP,
            # "Flat": the 10x longer track may not raise the peak by more than 10 %.
            "long_over_short_max": 1.1,
            "fps_met": stream_fps >= TARGET_FPS,
            "overlap_met": rates["stream_over_serial"] >= TARGET_OVERLAP,
            "memory_met": memory["long_over_short"] <= 1.1,
        }
    data = {
        "benchmark": "pipeline",
        "created": now_iso(),
        "command": command_line(),
        "quick": bool(args.quick),
        "machine": machine_info(runs["render"][0]["gl_info"], loadavg_at_start=load_at_start),
        "config": {
            "bases": description,
            "size": list(size),
            "frames": frames,
            "long_frames": long_frames,
            "repeat": repeat,
            "preset": args.preset,
            "crf": args.crf,
            "queue_size": args.queue_size,
            "timing": "each configuration in its own subprocess, taken in turn; medians of "
            "the repeats; set-up (GL context, textures, shape model) excluded",
        },
        "rates": rates,
        "memory": memory,
        "targets": targets,
        "runs": {**runs, "stream_long": [long_run]},
    }
    write_json_atomic(out_path, data)
    print()
    print(rates_table(data))
    print(per_round_line(data))
    print()
    print(memory_table(data))
    if targets:
        print(
            f"\ntargets: end-to-end {stream_fps:.1f} fps (>= {TARGET_FPS:g}: "
            f"{'met' if targets['fps_met'] else 'NOT met'}), stream / serial "
            f"{rates['stream_over_serial']:.2f} (>= {TARGET_OVERLAP}: "
            f"{'met' if targets['overlap_met'] else 'NOT met'}), memory "
            f"{long_frames} / {frames} frames {memory['long_over_short']:.2f} "
            f"({'flat' if targets['memory_met'] else 'NOT flat'})"
        )
    print(f"\nwrote {out_path}")
    return 0


def rates_table(data: dict) -> str:
    r, c = data["rates"], data["config"]
    return table(
        ["configuration", "frames/s", "ms/frame"],
        [
            [
                f"render only (fit + {c['frames']} frames, read back)",
                r["render_fps"],
                1e3 / r["render_fps"],
            ],
            [
                f"encode only (x264 {c['preset']}, crf {c['crf']:g})",
                r["encode_fps"],
                1e3 / r["encode_fps"],
            ],
            ["serial 1 / (1/render + 1/encode)", r["serial_fps"], 1e3 / r["serial_fps"]],
            ["streamed end-to-end (write_video)", r["stream_fps"], 1e3 / r["stream_fps"]],
            ["stream / serial", r["stream_over_serial"], None],
        ],
    )


def per_round_line(data: dict) -> str:
    per_round = data["rates"].get("stream_over_serial_per_round") or []
    return "stream / serial within each round: " + ", ".join(f"{v:.2f}" for v in per_round)


def memory_table(data: dict) -> str:
    mem, r = data["memory"], data["rates"]
    return table(
        ["streamed track", "peak RSS MiB", "frames/s"],
        [
            [f"{mem['stream_frames']} frames", mem["stream_peak_rss_mb"], r["stream_fps"]],
            [
                f"{mem['stream_long_frames']} frames",
                mem["stream_long_peak_rss_mb"],
                r["stream_long_fps"],
            ],
        ],
    )


if __name__ == "__main__":
    sys.exit(main())
