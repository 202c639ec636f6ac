"""``lipgl track`` of several clips or a folder of clips: one track file each in a folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lipgl.cli.progress import Progress
from lipgl.cli.report import json_output, write_report
from lipgl.errors import LipglError
from lipgl.realface.tracks import TrackedClip, clips_in, track_clips

__all__ = ["track_many"]


def track_many(args: argparse.Namespace) -> None:
    """Track ``args.video`` (clips and folders of clips) into the folder ``args.output``."""
    clips = clips_in(args.video)
    report = json_output(args, clips, [args.output])
    bars: list[Progress] = []

    def progress(clip: Path) -> Progress:
        bars.append(Progress(0, label=f"tracking {clip.name}", enabled=not args.quiet))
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
