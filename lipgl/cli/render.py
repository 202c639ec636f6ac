"""``lipgl render``: a track on a base set, to an MP4 (over :class:`lipgl.synth.Synthesizer`).

The library calls are :func:`_render_driver` (what drives the bases) and
:func:`_render_video` (the frames, written with their sound); :func:`cmd_render`
checks the inputs and outputs around them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lipgl._io import check_output
from lipgl.cli.options import add_command, add_options, add_paper_option, settings_of
from lipgl.cli.parse import input_file
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import say
from lipgl.errors import TrackError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.realface.retarget import TRANSFER_MODES, default_transfer, scheme_track, track_driver
from lipgl.settings import Settings
from lipgl.synth import Synthesizer
from lipgl.video import check_video_output, write_video

__all__ = ["EXAMPLE", "add_render_command", "cmd_render"]

EXAMPLE = "lipgl render face/ talk.track.json -o talk.mp4 --audio talk.wav"
#: ``lipgl render --help``: what the command does, and the library call it maps onto
_SUMMARY = "render a track on a base set to an MP4"
_API = "lipgl.Synthesizer(baseset).frames(track) and lipgl.write_video(path, frames, fps)"


def _render_driver(args, track: Track, baseset: BaseSet, source: BaseSet | None, settings):
    """(base set to render, what drives it): track_driver with render's flags."""
    target, drive, _ = track_driver(
        track,
        baseset,
        source,
        args.transfer,
        align=settings.align,
        k=args.k,
        method=settings.method,
        smooth=settings.smooth,
        # --region auto keeps the first frame's pixels outside the face region, whose
        # top edge is the brows: tracked brows moving there would tear the forehead.
        brows=getattr(args, "region", None) is None,
    )
    return target, drive


def _render_video(
    args: argparse.Namespace,
    output: Path,
    target: BaseSet,
    drive,
    settings: Settings,
    fit_align: bool,
    fps: float,
    frames: int,
) -> Path:
    """Render ``drive`` on ``target`` and write the MP4 (``frames``: the bar's total)."""
    with Synthesizer(
        target,
        k=args.k,
        method=settings.method,
        size=args.size,
        power=settings.power,
        smooth=settings.smooth,
        align=fit_align,
        transfer_from=None,  # the driver carries the motion over (transfer_driver)
        backend=args.backend,
        region=getattr(args, "region", None),
    ) as synth:
        bar = progress_bar(args, frames)
        try:
            path = write_video(
                output,
                synth.frames(drive),
                fps=fps,
                crf=args.crf,
                preset=args.preset,
                audio=args.audio,
                progress=bar,
            )
        finally:
            bar.close()
    return path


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
    mode = args.transfer or (default_transfer(baseset, source) if source is not None else None)
    # A scheme track is aligned on its stable points (the default, as eval and dub do);
    # a hand-marked one only with an explicit --align (a similarity fitted to its points).
    stable = settings.align and scheme_track(track, source or baseset)
    fit_align = args.align is True and not stable
    try:
        # aligned or retargeted frames are mapped onto the bases whatever the frame size
        track.check_baseset(
            source or baseset, allow_other_size=stable or fit_align or mode == "retarget"
        )
    except TrackError as exc:
        raise TrackError(f"{args.track}: {exc}") from None
    target, drive = _render_driver(args, track, baseset, source, settings)
    fps = args.fps if args.fps else track.fps
    path = _render_video(args, output, target, drive, settings, fit_align, fps, track.T)
    say(args, f"wrote {path} ({track.T} frames at {fps:g} fps)")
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
