"""``lipgl track``: landmarks in every frame of a clip, or of several clips into a folder.

One clip is tracked by :func:`lipgl.realface.landmarks.track_video`; several clips, or
folders of them, by :func:`track_many`, one track file each in a folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lipgl.cli.options import add_command, add_max_gap
from lipgl.cli.parse import input_file
from lipgl.cli.progress import Progress, progress_bar
from lipgl.cli.report import add_json_option, json_output, say, writable_output, write_report
from lipgl.errors import LipglError
from lipgl.realface.landmarks import track_video
from lipgl.realface.tracks import TrackedClip, clips_in, track_clips

__all__ = ["EXAMPLE", "add_track_command", "cmd_track", "track_many"]

EXAMPLE = "lipgl track clip.mpg -o clip.track.json"
#: ``lipgl track --help``: what the command does, and the library call it maps onto
_SUMMARY = "find landmarks in every frame of a video (needs lipgl[track])"
_API = "lipgl.realface.landmarks.track_video(path)"


def cmd_track(args: argparse.Namespace) -> None:
    """Run ``lipgl track``: one clip to a track file, or several into a folder."""
    if len(args.video) > 1 or Path(args.video[0]).is_dir():
        track_many(args)  # a folder of track files
        return
    video = input_file(args.video[0], "video")
    output = writable_output(args.output, inputs=[video])
    report = json_output(args, [video], outputs=[output])
    with progress_bar(args, 0, label="tracking") as bar:
        result = track_video(
            video,
            max_gap=args.max_gap,
            step=args.step,
            max_frames=args.max_frames,
            progress=bar,
        )
    result.track.save(output)
    if result.missing:
        frames = ", ".join(str(i) for i in result.missing)
        print(f"no face found in {len(result.missing)} frame(s), interpolated: {frames}")
    say(args, f"wrote {output} ({result.track.T} frames, {result.track.p} points)")
    clip = {"clip": video, "output": str(output), "frames": result.track.T, "error": None}
    write_report(report, {"clips": [{**clip, "missing": list(result.missing)}]}, args)


def track_many(args: argparse.Namespace) -> None:
    """Track ``args.video`` (clips and folders of clips) into the folder ``args.output``."""
    clips = clips_in(args.video)
    report = json_output(args, clips, [args.output])
    bars: list[Progress] = []

    def progress(clip: Path) -> Progress:
        bars.append(progress_bar(args, 0, label=f"tracking {clip.name}"))
        return bars[-1]

    def ended(result: TrackedClip) -> None:
        if bars:
            bars.pop().close()
        if result.error is not None:
            print(f"failed: {result.clip}: {result.error}", file=sys.stderr)
        elif not args.quiet:
            gaps = f"; {len(result.missing)} frame(s) without a face" if result.missing else ""
            print(f"wrote {result.output} ({result.frames} frames{gaps})")

    try:
        results = track_clips(
            clips,
            args.output,
            max_gap=args.max_gap,
            step=args.step,
            max_frames=args.max_frames,
            progress=progress,
            on_clip=ended,
        )
    finally:
        for bar in bars:
            bar.close()
    clips = [
        {"clip": str(r.clip), "output": str(r.output), "frames": r.frames, "error": r.error}
        | {"missing": list(r.missing)}
        for r in results
    ]
    write_report(report, {"clips": clips}, args)
    failed = [r for r in results if r.error is not None]
    if failed:
        raise LipglError(
            f"{len(failed)} of {len(results)} clips failed (listed above); the others were "
            f"tracked into {args.output}"
        )


def add_track_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``track`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "track", _SUMMARY, _API, EXAMPLE)
    p.add_argument(
        "video", nargs="+", help="video file; or several, or folders of them (a data set)"
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="track JSON to write; for several clips a folder, one STEM.track.json each",
    )
    add_max_gap(p)
    p.add_argument("--step", type=int, default=1, help="track every STEP-th frame (default 1)")
    p.add_argument("--max-frames", type=int, help="track only the first N (tracked) frames")
    add_json_option(p, "the frames tracked, per clip")
    p.set_defaults(func=cmd_track)
    return p
