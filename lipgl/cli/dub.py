"""``lipgl dub``: new lip motion rendered into real footage (over :func:`lipgl.dub.dub`)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

from lipgl._io import check_output
from lipgl.cli.progress import Progress
from lipgl.dub.footage import LOOPS
from lipgl.dub.run import check_scheme, dub, mouth_driver
from lipgl.errors import InputError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.video import check_video_output, probe

__all__ = ["EXAMPLE", "add_dub_command", "cmd_dub"]

EXAMPLE = "lipgl dub clip.mp4 --bases bases/ --track other.track.json -o dubbed.mp4"

_DESCRIPTION = """\
replace the mouth of real footage with a driver's lip motion; head motion,
background and every other pixel stay the footage's

Per footage frame: the face (mediapipe, tracking mode), the similarity from the
bases' stable points (eyes, nose bridge) to the footage's, the driver's lip shape
mapped there, and only the mouth region rendered (one GL pass, feathered alpha),
colour-matched and pasted. Frames without a face are passed through and counted.
The output is as long as the driver: a shorter footage plays back and forth
(--loop pingpong), from the start (--loop repeat), or the output stops at its
end (--loop none).

Python: lipgl.dub.dub(footage, baseset, driver, output)"""


def add_dub_command(
    sub: argparse._SubParsersAction, parents: Sequence[argparse.ArgumentParser] = ()
) -> argparse.ArgumentParser:
    """Add ``dub`` to ``lipgl``'s subcommands; returns its parser.

    Parameters
    ----------
    sub : the ``add_subparsers()`` object of ``lipgl``'s parser
    parents : parsers whose options the command shares (``--quiet``, ``--debug``)
    """
    p = sub.add_parser(
        "dub",
        parents=list(parents),
        help="replace the mouth of real footage with a track's lip motion (needs lipgl[track])",
        description=_DESCRIPTION,
        epilog=f"example:\n  {EXAMPLE}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("footage", help="the video to dub")
    p.add_argument("--bases", required=True, help="base-set folder in the 48-point scheme")
    p.add_argument(
        "--track",
        required=True,
        help="track JSON of all 48 scheme points (`lipgl track`), of any person: its lip motion",
    )
    p.add_argument("-o", "--output", required=True, help="MP4 to write")
    p.add_argument("--audio", help="sound file to mux in (default: none for a track)")
    p.add_argument("--loop", choices=LOOPS, default="pingpong", help="default pingpong")
    p.add_argument("--power", type=float, default=3.0, help="texture weight 1/d^power (default 3)")
    p.add_argument("--crf", type=int, default=18, help="x264 quality, 0-51 (default 18)")
    p.add_argument("--preset", default="veryfast", help="x264 preset (default veryfast)")
    p.add_argument("--backend", help="moderngl backend (default egl, or $LIPGL_GL_BACKEND)")
    p.set_defaults(func=cmd_dub)
    return p


def _readable(path: str, flag: str) -> str:
    if os.path.isdir(path):
        raise InputError(f"{flag} {path!r} is a folder; give a file")
    if not os.path.isfile(path):
        raise InputError(f"{flag} {path!r} does not exist")
    return path


def cmd_dub(args: argparse.Namespace) -> None:
    """Run ``lipgl dub``: check every output first, then stream the footage."""
    output = check_video_output(args.output)
    check_output(
        output,
        inputs=[
            _readable(args.footage, "FOOTAGE"),
            _readable(args.track, "--track"),
            _readable(args.audio, "--audio") if args.audio else None,
        ],
        input_folders=[args.bases],
    )
    info = probe(args.footage)  # one line naming the file when it has no video stream
    baseset = BaseSet.load(args.bases)
    check_scheme(baseset)
    track = Track.load(args.track)
    driver = mouth_driver(track, baseset)
    frames = track.T if args.loop != "none" else min(track.T, int(info.get("frames") or track.T))
    bar = Progress(frames, label="dubbing", enabled=not args.quiet)
    try:
        result = dub(
            args.footage,
            baseset,
            driver,
            output,
            audio=args.audio,
            loop=args.loop,
            power=args.power,
            crf=args.crf,
            preset=args.preset,
            backend=args.backend,
            progress=bar,
        )
    finally:
        bar.close()
    if not args.quiet:
        rate = result.frames / result.seconds if result.seconds > 0 else 0.0
        print(
            f"wrote {Path(result.path)} ({result.frames} frames at {result.fps:g} fps, "
            f"{rate:.1f} frames/s); passed through unchanged: {result.passed_through} "
            f"({len(result.no_face)} without a face, {len(result.bad_size)} with a face of "
            "unusable size)"
        )
        for note in result.notes:
            print(f"note: {note}")
