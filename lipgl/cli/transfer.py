"""``lipgl transfer``: experiment B, another person's clip driving a base set.

Over :func:`lipgl.eval.run.transfer_motion`, the library call of :func:`_transfer`;
:func:`cmd_transfer` checks the outputs before it and reports after it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lipgl._io import atomic_write_text, check_output
from lipgl.cli.options import add_command, add_options, add_paper_option, settings_of
from lipgl.cli.parse import input_file
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import same_path, say, writable_output
from lipgl.drive.choose import TRANSFER_MODES
from lipgl.errors import InputError
from lipgl.eval.run import TransferResult, transfer_motion
from lipgl.model.baseset import BaseSet
from lipgl.settings import Settings
from lipgl.video import check_video_output

__all__ = ["EXAMPLE", "add_transfer_command", "cmd_transfer"]

EXAMPLE = "lipgl transfer her_bases/ his_clip.mpg -o side_by_side.mp4"
#: ``lipgl transfer --help``: what the command does, and the library call it maps onto
_SUMMARY = (
    "experiment B: another person's clip drives a base set; side-by-side MP4 and the "
    "correlation of the mouth openings"
)
_API = "lipgl.eval.run.transfer_motion(baseset, video, out_video=..., transfer=...)"


def _transfer(
    args: argparse.Namespace,
    baseset: BaseSet,
    video: str,
    output: Path | None,
    source: BaseSet | None,
    settings: Settings,
) -> TransferResult:
    """The transfer run of ``video`` onto ``baseset`` with transfer's flags, under a bar."""
    with progress_bar(args, 0, label="transferring") as bar:
        result = transfer_motion(
            baseset,
            video,
            settings,
            max_frames=args.max_frames,
            out_video=output,
            source=source,
            transfer=args.transfer,
            progress=bar,
        )
    return result


def cmd_transfer(args: argparse.Namespace) -> None:
    """Run ``lipgl transfer``: check the outputs, run, print the correlation, write JSON."""
    video = input_file(args.video, "video")
    folders = [args.baseset, args.transfer_from]
    output = json_out = None
    if args.output:
        output = check_video_output(args.output)
        check_output(output, inputs=[video], input_folders=folders)
    if args.json:
        json_out = writable_output(args.json, [video], folders, what="--json")
    if output and json_out and same_path(output, json_out):
        raise InputError(f"-o and --json are the same file {args.json!r}; give two names")
    baseset = BaseSet.load(args.baseset)
    source = BaseSet.load(args.transfer_from) if args.transfer_from else None
    settings = settings_of(args)
    result = _transfer(args, baseset, video, output, source, settings)
    print(
        f"opening correlation with the driver: {result.correlation:.3f} "
        f"({len(result.frames)} frames, {result.no_face} output frames without a face)"
    )
    if json_out:
        doc = {
            "video": result.video,
            "baseset": str(args.baseset),
            "transfer": result.transfer,
            "labels": list(result.labels),
            "correlation": result.correlation,
            "no_face": result.no_face,
            "driver_opening": result.driver_opening.tolist(),
            "output_opening": [None if np.isnan(v) else v for v in result.output_opening.tolist()],
        }
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
        say(args, f"wrote {json_out}")
    if output:
        say(args, f"wrote {output}")


def add_transfer_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``transfer`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "transfer", _SUMMARY, _API, EXAMPLE)
    p.add_argument("baseset", help="the target person's base-set folder")
    p.add_argument("video", help="the driver's clip (another person)")
    p.add_argument("-o", "--output", help="side-by-side MP4 to write (driver | output)")
    p.add_argument(
        "--transfer-from", metavar="BASESET", help="the driver's own bases (for --transfer match)"
    )
    p.add_argument(
        "--transfer",
        choices=TRANSFER_MODES,
        default=None,
        help="retarget (default), match or labels, as for lipgl render",
    )
    add_options(p, "--k", "--method", "--power")
    add_paper_option(p, "method", "power", "smooth")
    add_options(p, "--smooth")
    p.add_argument("--max-frames", type=int, help="use only the first N frames")
    p.add_argument("--json", help="write the openings and the correlation as JSON")
    p.set_defaults(func=cmd_transfer)
    return p
