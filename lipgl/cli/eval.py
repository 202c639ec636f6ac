"""``lipgl eval``: experiment A on a real clip, scored (over :func:`lipgl.eval.run.evaluate`).

The library call is :func:`_evaluate`; :func:`cmd_eval` checks the outputs before
it and writes the reports after it.
"""

from __future__ import annotations

import argparse

from lipgl._io import all_or_none
from lipgl.cli.options import (
    add_align_choice,
    add_command,
    add_options,
    add_paper_option,
    settings_of,
)
from lipgl.cli.parse import input_file, int_list, parse_points
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import same_path, say, writable_output
from lipgl.errors import InputError
from lipgl.eval.report import format_table, write_json, write_sheet
from lipgl.eval.run import EvalResult, evaluate
from lipgl.model.baseset import BaseSet
from lipgl.settings import Settings

__all__ = ["EXAMPLE", "add_eval_command", "cmd_eval"]

EXAMPLE = "lipgl eval bases/ other_clip.mpg --json eval.json --sheet eval.png"
#: ``lipgl eval --help``: what the command does, and the library call it maps onto
_SUMMARY = (
    "re-synthesise a real clip from a base set and score it against the real frames "
    "and three baselines (needs lipgl[track])"
)
_API = "lipgl.eval.run.evaluate(baseset, video)"


def _evaluate(
    args: argparse.Namespace, baseset: BaseSet, video: str, settings: Settings
) -> EvalResult:
    """The evaluation of ``video`` on ``baseset`` with eval's flags, under a progress bar."""
    with progress_bar(args, 0, label="evaluating") as bar:
        result = evaluate(
            baseset,
            video,
            fit_indices=parse_points(args.fit_points) if args.fit_points else None,
            exclude_frames=int_list(args.exclude_frames) if args.exclude_frames else (),
            settings=settings,  # --paper's smoothing 0 included
            max_frames=args.max_frames,
            sheet_frames=args.sheet_frames,
            mouth_pad=args.mouth_pad,
            force=args.force,
            progress=bar,
        )
    return result


def cmd_eval(args: argparse.Namespace) -> None:
    """Run ``lipgl eval``: check the outputs, evaluate, print the table, write the reports."""
    video = input_file(args.video, "video")
    json_out = sheet_out = None
    if args.json:
        json_out = writable_output(args.json, [video], [args.baseset], what="--json")
    if args.sheet:
        sheet_out = writable_output(args.sheet, [video], [args.baseset], what="--sheet")
    if json_out and sheet_out and same_path(json_out, sheet_out):
        raise InputError(f"--json and --sheet are the same file {args.json!r}; give two names")
    baseset = BaseSet.load(args.baseset)
    settings = settings_of(args)
    result = _evaluate(args, baseset, video, settings)
    print(format_table(result))
    with all_or_none():  # a full disk at the sheet must not leave the JSON alone
        if json_out:
            write_json(result, json_out)
        if sheet_out:
            write_sheet(result, sheet_out, region=args.sheet_region)
    for written in (json_out, sheet_out):
        if written:
            say(args, f"wrote {written}")


def add_eval_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``eval`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "eval", _SUMMARY, _API, EXAMPLE)
    p.add_argument("baseset", help="base-set folder of the same person")
    p.add_argument("video", help="driving clip")
    add_options(p, "--k", "--method", "--power")
    add_paper_option(p, "method", "power", "align_choice")
    p.add_argument(
        "--fit-points",
        help="scheme groups or indices to fit to, e.g. MOUTH or OUTER_LIP,JAW (default: MOUTH)",
    )
    p.add_argument(
        "--exclude-frames", help="driver frames not to score, e.g. the base frames: 20,22,40"
    )
    p.add_argument("--sheet-frames", type=int, default=4, help="frames on the contact sheet")
    p.add_argument(
        "--mouth-pad",
        type=float,
        default=0.25,
        help="padding of the mouth box, as a fraction of its size (default 0.25)",
    )
    add_align_choice(p)  # not render's switch: evaluate()'s align="similarity" or "none"
    p.add_argument("--max-frames", type=int, help="evaluate only the first N frames")
    p.add_argument("--json", help="write the numbers as JSON")
    p.add_argument("--sheet", help="write a contact sheet PNG (real | lipgl | baselines)")
    p.add_argument(
        "--force",
        action="store_true",
        help="score a clip of another person than the bases' (refused otherwise: experiment A "
        "is the same person's; lipgl transfer is another person's)",
    )
    p.add_argument(
        "--sheet-region",
        choices=("face", "mouth"),
        default="face",
        help="what the contact sheet's cells show: the face (default) or a mouth close-up",
    )
    p.set_defaults(func=cmd_eval)
    return p
