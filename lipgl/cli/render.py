"""``lipgl render``: a track on a base set, to an MP4 (over :class:`lipgl.synth.Synthesizer`).

The library calls are :func:`lipgl.drive.choose.track_driver` (what drives the
bases: the one decision of it) and :func:`_render_video` (the frames, written with
their sound); :func:`cmd_render` checks the inputs and outputs around them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lipgl._io import check_output
from lipgl.cli.options import add_command, add_options, add_paper_option, settings_of
from lipgl.cli.parse import input_file
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import say
from lipgl.drive.base import Resampled
from lipgl.drive.choose import TRANSFER_MODES, track_driver
from lipgl.errors import TrackError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.settings import Settings
from lipgl.synth import Synthesizer
from lipgl.video import check_video_output, write_video

__all__ = ["EXAMPLE", "add_render_command", "cmd_render"]

EXAMPLE = "lipgl render face/ talk.track.json -o talk.mp4 --audio talk.wav"
#: ``lipgl render --help``: what the command does, and the library call it maps onto
_SUMMARY = "render a track on a base set to an MP4"
_API = "lipgl.Synthesizer(baseset).frames(track) and lipgl.write_video(path, frames, fps)"


def _render_video(
    args: argparse.Namespace,
    output: Path,
    target: BaseSet,
    drive,
    settings: Settings,
    fps: float,
) -> tuple[Path, int]:
    """Draw ``drive`` on ``target`` and write the MP4; (the path, the frames written)."""
    region = getattr(args, "region", None)
    with Synthesizer(
        target, settings=settings, size=args.size, backend=args.backend, region=region
    ) as synth:
        motion = synth.motion(drive)  # fitted now: its frame count is the bar's total
        with progress_bar(args, motion.T) as bar:
            path = write_video(
                output,
                synth.frames(motion),
                fps=fps,
                crf=args.crf,
                preset=args.preset,
                audio=args.audio,
                progress=bar,
            )
    return path, motion.T


def cmd_render(args: argparse.Namespace) -> None:
    """Run ``lipgl render``: check every input and output, then render and write."""
    # The output (folder, suffix, not an input) is checked before anything is read.
    output = check_video_output(args.output)
    check_output(
        output,
        inputs=[
            input_file(args.track, "track"),
            input_file(args.audio, "--audio") if args.audio else None,
        ],
        input_folders=[args.baseset, args.transfer_from],
    )
    baseset = BaseSet.load(args.baseset)
    source = BaseSet.load(args.transfer_from) if args.transfer_from else None
    track = Track.load(args.track)
    settings = settings_of(args)
    try:  # the one decision of how a track is driven (lipgl.drive.choose)
        target, drive, _ = track_driver(
            track,
            baseset,
            source,
            args.transfer,
            settings,
            # a hand-marked track takes a similarity fit only when --align is given
            fit_align=args.align is True,
            # --region auto keeps the first frame's pixels outside the face region, whose
            # top edge is the brows: tracked brows moving there would tear the forehead.
            brows=getattr(args, "region", None) is None,
        )
    except TrackError as exc:
        raise TrackError(f"{args.track}: {exc}") from None
    fps = track.fps
    if args.fps and args.fps != track.fps:  # the same time, sampled at --fps
        fps, drive = args.fps, Resampled(drive, args.fps)
    path, frames = _render_video(args, output, target, drive, settings, fps)
    say(args, f"wrote {path} ({frames} frames at {fps:g} fps)")
    width, height = args.size or baseset.size
    if width % 2 or height % 2:
        say(
            args,
            f"note: H.264 in yuv420p needs even sizes, so {width}x{height} was padded to "
            f"{width + width % 2}x{height + height % 2} by repeating the last column/row",
        )


def add_render_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``render`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "render", _SUMMARY, _API, EXAMPLE)
    p.add_argument("baseset", help="base-set folder (with baseset.json)")
    p.add_argument("track", help="track JSON (sample points per frame)")
    p.add_argument("-o", "--output", required=True, help="MP4 to write")
    add_options(p, "--k", "--method", "--fps", "--size")
    p.add_argument("--audio", help="sound file to mux in, trimmed or padded to the video")
    p.add_argument(
        "--transfer-from",
        metavar="BASESET",
        help="the track is of this base set's person (experiment B): carry its motion onto "
        "BASESET (see --transfer)",
    )
    p.add_argument(
        "--transfer",
        choices=TRANSFER_MODES,
        help="how another person's motion reaches BASESET: retarget (no driver bases needed) "
        "adds the lip motion to BASESET's closed mouth; match pairs the two base sets' labels "
        "by lip shape, then carries the coefficients; labels carries them by the labels as "
        "they are (the paper's A I U E O N). Default with --transfer-from: labels for bases "
        "named alike, retarget for automatic ones (B0..)",
    )
    add_options(p, "--power")
    add_paper_option(p, "method", "power", "align", "smooth")
    add_options(p, "--align", "--smooth", "--crf", "--preset", "--backend")
    p.add_argument(
        "--region",
        choices=("auto",),
        help="auto: draw the first frame whole, then only the face region over it "
        "(a static camera; much faster on large frames)",
    )
    p.set_defaults(func=cmd_render)
    return p
