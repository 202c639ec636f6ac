"""``lipgl show``: a picture of a base set (and a track) to check before rendering.

Thin over :func:`lipgl.overlay.inspection_sheet`. The output is named with
``-o``: there is no default, since the one obvious place, beside the images,
is inside the base set, which no output may touch.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from PIL import Image

from lipgl._io import atomic_write, check_output
from lipgl.cli.parse import input_file, whole_number
from lipgl.cli.report import default_output
from lipgl.errors import InputError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.overlay import REGIONS, inspection_sheet, recorded_clip

__all__ = ["EXAMPLE", "add_show_command", "cmd_show"]

EXAMPLE = "lipgl show bases/ -o bases.png --track clip.track.json"

_DESCRIPTION = """\
draw every base of a base set with its points (coloured by group for the lipgl
landmark scheme), its mesh and its label -- and the clip and frame it came from,
when the base set records them -- to check a marking or a base choice (a base
caught mid-blink, a point on the wrong lip corner, a folded triangle) before
rendering; with --track, a few frames of the clip with the tracked points below

Python: lipgl.overlay.inspection_sheet(baseset, track, video)"""


def add_show_command(
    sub: argparse._SubParsersAction, parents: Sequence[argparse.ArgumentParser] = ()
) -> argparse.ArgumentParser:
    """Add ``show`` to ``lipgl``'s subcommands and return its parser (arguments as for batch)."""
    p = sub.add_parser(
        "show",
        parents=list(parents),
        help="draw a base set's images with their points, labels and mesh to a PNG",
        description=_DESCRIPTION,
        epilog=f"example:\n  {EXAMPLE}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("baseset", help="base-set folder (with baseset.json)")
    p.add_argument(
        "-o",
        "--output",
        help="PNG to write (default NAME.png here, NAME the base set's folder or the track's "
        "stem; never replacing one already there)",
    )
    p.add_argument("--track", help="track JSON: its points are drawn on frames of its clip")
    p.add_argument(
        "--video",
        help="the clip the --track was made from (default: the clip the track records, "
        "if that file is there)",
    )
    p.add_argument(
        "--frames", type=whole_number, default=4, help="track frames to show (default 4)"
    )
    p.add_argument("--numbers", action="store_true", help="write each point's index beside it")
    p.add_argument(
        "--region",
        choices=REGIONS,
        default="face",
        help="face: the same box around the points on every tile; frame: whole frames "
        "(default face)",
    )
    p.add_argument("--no-mesh", action="store_true", help="draw the points without the mesh")
    p.set_defaults(func=cmd_show)
    return p


def _track_video(args: argparse.Namespace, track: Track) -> str:
    """The clip to draw the track on: --video, else the one the track records."""
    if args.video:
        return input_file(args.video, "--video", must_exist=True)
    found = recorded_clip(track, args.track)
    if found is not None:
        return str(found)
    clip = getattr(track, "clip", None)
    if clip is not None:
        where = f", which is not at {clip.path!r}" if getattr(clip, "path", None) else ""
        raise InputError(
            f"--track {args.track!r} was made from {clip.name!r}{where}: give the clip with "
            "--video CLIP"
        )
    raise InputError(
        f"--track {args.track!r} does not say which clip it was made from: give it with "
        "--video CLIP"
    )


def _default_sheet(args: argparse.Namespace) -> str:
    """show's default output: the track's stem, else the base set folder's name, .png."""
    if args.track:
        return Path(args.track).name.removesuffix(".json").removesuffix(".track") + ".png"
    folder = Path(args.baseset)
    folder = folder.parent if folder.name == "baseset.json" else folder
    return f"{folder.resolve().name or 'sheet'}.png"


def cmd_show(args: argparse.Namespace) -> None:
    """Run ``lipgl show``: check the output, draw the sheet, write it atomically."""
    if args.video and not args.track:
        raise InputError("--video goes with --track: the tracked points are drawn on its frames")
    output = Path(default_output(args.output, _default_sheet(args)))
    if output.suffix.lower() != ".png":
        raise InputError(f"--output {str(output)!r} must end in .png (the sheet is a PNG)")
    folder = output.parent if str(output.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"--output {str(output)!r}: the folder {str(folder)!r} does not exist")
    track = video = None
    if args.track:
        track = Track.load(input_file(args.track, "--track", must_exist=True))
        video = _track_video(args, track)
    check_output(output, inputs=[args.track, video], input_folders=[args.baseset])
    baseset = BaseSet.load(args.baseset)
    sheet = inspection_sheet(
        baseset,
        track,
        video,
        frames=args.frames,
        mesh=not args.no_mesh,
        numbers=args.numbers,
        region=args.region,
    )
    picture = Image.fromarray(sheet)
    atomic_write(output, lambda p: picture.save(p, format="PNG", optimize=True))
    if not args.quiet:
        shown = f"{baseset.m} bases"
        if track is not None:
            shown += f"; {Path(args.track).name} on {Path(video).name}"
        print(f"wrote {output} ({shown}, {sheet.shape[1]}x{sheet.shape[0]} px)")
