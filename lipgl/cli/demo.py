"""``lipgl demo``: experiments A and B on the embedded demo faces, to one MP4."""

from __future__ import annotations

import argparse

from lipgl._io import check_output
from lipgl.cli.options import add_command, add_options
from lipgl.cli.progress import progress_bar
from lipgl.demo import demo_dir, run_demo
from lipgl.model.track import Track
from lipgl.video import check_video_output

__all__ = ["EXAMPLE", "add_demo_command", "cmd_demo"]

EXAMPLE = "lipgl demo -o demo.mp4"
#: ``lipgl demo --help``: what the command does, and the library call it maps onto
_SUMMARY = "render experiments A and B on the embedded demo faces to an MP4"
_API = "lipgl.demo.run_demo(output)"


def cmd_demo(args: argparse.Namespace) -> None:
    """Run ``lipgl demo``: render the demo, print its scores."""
    output = check_video_output(args.output)
    check_output(output, input_folders=[demo_dir()])
    total = Track.load(demo_dir() / "konnichiwa.track.json").T
    with progress_bar(args, total) as bar:
        result = run_demo(output, crf=args.crf, preset=args.preset, progress=bar)
    panels = "ground truth | experiment A | B | real face"
    print(f"wrote {result.path} ({result.frames} frames: {panels})")
    print(f"experiment A landmark RMS error: {result.landmark_rmse:.3f} px (all points)")
    print(
        f"experiment A mean PSNR vs ground truth: {result.mean_psnr:.2f} dB "
        f"({result.identical} of {result.frames} frames pixel-identical, left out of the mean)"
    )


def add_demo_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``demo`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "demo", _SUMMARY, _API, EXAMPLE)
    p.add_argument("-o", "--output", default="demo.mp4", help="MP4 to write (default demo.mp4)")
    add_options(p, "--crf", "--preset")
    p.set_defaults(func=cmd_demo)
    return p
