"""``lipgl pca``: the variance table of a base set's shape model (the paper's Table 1)."""

from __future__ import annotations

import argparse

from lipgl.cli.options import add_command, add_fixed_method, add_options
from lipgl.cli.parse import origin_value
from lipgl.cli.report import add_json_option, json_output, write_report
from lipgl.model.baseset import BaseSet
from lipgl.model.shape import ShapeModel, format_variance_table

__all__ = ["EXAMPLE", "add_pca_command", "cmd_pca"]

EXAMPLE = "lipgl pca assets/demo/face_a"
#: ``lipgl pca --help``: what the command does, and the library call it maps onto
_SUMMARY = "print the variance table of a base set's shape model (the paper's Table 1)"
_API = "lipgl.ShapeModel.from_baseset(baseset).variance_table()"


def cmd_pca(args: argparse.Namespace) -> None:
    """Run ``lipgl pca``: print the table (and write it with ``--json``)."""
    report = json_output(args, input_folders=[args.baseset])
    baseset = BaseSet.load(args.baseset)
    model = ShapeModel.from_baseset(baseset, k=args.k, method=args.method, origin=args.origin)
    if args.method == "paper":
        x, y = model.origin
        how = f" ({args.origin})" if isinstance(args.origin, str) else ""
        print(f"paper model, coordinates measured from ({x:.1f}, {y:.1f}) px{how}")
    rows = model.variance_table()
    print(format_variance_table(rows))
    names = ("component", "eigenvalue", "proportion", "cumulative")
    doc = {"baseset": str(args.baseset), "method": model.method, "k": model.k}
    doc["origin"] = list(model.origin) if args.method == "paper" else None
    doc["rows"] = [dict(zip(names, row, strict=True)) for row in rows]
    write_report(report, doc, args)


def add_pca_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``pca`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "pca", _SUMMARY, _API, EXAMPLE)
    p.add_argument("baseset", help="base-set folder (with baseset.json)")
    add_options(p, "--k")
    add_fixed_method(p, "paper")  # Table 1 is the paper's model's
    p.add_argument(
        "--origin",
        type=origin_value,
        default="centroid",
        help="where the paper model measures coordinates from: centroid (the mean face's "
        "centre, as the paper's Table 1 evidently did; default), corner (the image's top-left) "
        "or X,Y in pixels",
    )
    add_json_option(p, "the variance table")
    p.set_defaults(func=cmd_pca)
    return p
