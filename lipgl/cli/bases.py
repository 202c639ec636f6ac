"""``lipgl bases``: a base set from a video's frames or from photos (needs lipgl[track]).

The frames are chosen by :func:`lipgl.realface.bases.bases_from_video` (or named with
``--at``), the photos read by :func:`lipgl.realface.bases.bases_from_images`; the
output folder is checked before the video is tracked.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lipgl._io import check_folder_name, resolved
from lipgl.cli.options import add_command, add_max_gap
from lipgl.cli.parse import input_file, parse_at
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import add_json_option, json_output, say, write_report
from lipgl.errors import InputError
from lipgl.model.baseset import JSON_NAME
from lipgl.realface.bases import bases_from_images, bases_from_video

__all__ = ["EXAMPLE", "add_bases_command", "cmd_bases"]

EXAMPLE = "lipgl bases clip.mpg -o bases/ --at A=1.04s,I=1.6s,U=2.2s,E=0.4s,O=0.8s,N=0.1s"
#: ``lipgl bases --help``: what the command does, and the library call it maps onto
_SUMMARY = "pick base frames from a video and write a base set (needs lipgl[track])"
_API = "lipgl.realface.bases.bases_from_video(path, m, at)"


def _check_bases_output(folder: str, video: str, overwrite: bool) -> None:
    """``lipgl bases -o DIR``: a new or empty folder, or a base set with --overwrite.

    Checked before the video is tracked (the slow part). The video itself may not
    be inside DIR: replacing the folder would take it along.
    """
    root = Path(folder)
    check_folder_name(folder)
    real_video, real_root = resolved(video, "video"), resolved(folder, "--output")
    if real_video == real_root:
        raise InputError(f"--output {folder!r} is the input video; give a folder to write")
    if real_video.is_relative_to(real_root):
        raise InputError(
            f"--output {folder!r} holds the input video {video!r}; write the base set to "
            "another folder"
        )
    if root.exists() and not root.is_dir():
        raise InputError(
            f"--output {folder!r} is a file, not a folder; lipgl bases writes a base-set folder"
        )
    if not root.is_dir():
        return  # a new folder
    if (root / JSON_NAME).is_file():
        if not overwrite:
            raise InputError(
                f"--output {folder!r} holds a lipgl base set already; pass --overwrite to "
                "replace it, or choose another folder"
            )
        return
    if any(root.iterdir()):
        raise InputError(
            f"--output {folder!r} holds files but no lipgl base set ({JSON_NAME}); lipgl bases "
            "writes only into an empty or new folder, or over a base set with --overwrite"
        )


def _bases_from_images(args: argparse.Namespace) -> None:
    if args.video or args.at or args.labels:
        raise InputError(
            "--images names the photos and their labels: give no video, --at or --labels"
        )
    photos = {}
    for item in args.images.split(","):
        label, sep, path = item.partition("=")
        if not sep or not label.strip() or not path.strip():
            raise InputError(f"--images wants LABEL=FILE items, got {item!r}")
        if label.strip() in photos:
            raise InputError(f"--images names the label {label.strip()!r} twice")
        photos[label.strip()] = input_file(path.strip(), f"--images {label.strip()}")
    if len(photos) < 2:
        raise InputError("--images needs at least two photos, e.g. A=a.jpg,N=n.jpg")
    for path in photos.values():
        _check_bases_output(args.output, path, args.overwrite)
    report = json_output(args, list(photos.values()), [args.output])
    replacing = (Path(args.output) / JSON_NAME).is_file()
    baseset = bases_from_images(photos, allow_blink=args.allow_blink)
    path = baseset.save(args.output, overwrite=args.overwrite)
    how = "replaced the base set in" if replacing else "wrote"
    say(args, f"{how} {path} ({baseset.m} bases from photos: {' '.join(baseset.labels)})")
    bases = [{"label": label, "photo": photos[label]} for label in baseset.labels]
    write_report(report, {"baseset": str(path), "bases": bases}, args)


def cmd_bases(args: argparse.Namespace) -> None:
    """Run ``lipgl bases``: check the output folder, choose the bases, save them."""
    if args.images:
        _bases_from_images(args)
        return
    if not args.video:
        raise InputError("give a video, or photos with --images A=a.jpg,...")
    at = parse_at(args.at) if args.at else None
    labels = args.labels.split(",") if args.labels else None
    video = input_file(args.video, "video")
    _check_bases_output(args.output, video, args.overwrite)
    # not inside the base set: the folder is replaced whole
    report = json_output(args, [video], [args.output])
    replacing = (Path(args.output) / JSON_NAME).is_file()
    with progress_bar(args, 0, label="tracking") as bar:
        baseset = bases_from_video(
            video,
            m=args.m,
            at=at,
            labels=labels,
            max_gap=args.max_gap,
            allow_blink=args.allow_blink,
            progress=bar,
        )
    path = baseset.save(args.output, overwrite=args.overwrite)
    how = "replaced the base set in" if replacing else "wrote"
    say(args, f"{how} {path} ({baseset.m} bases: {' '.join(baseset.labels)})")
    # The chosen frames are printed (and recorded in baseset.json) so that a user can
    # check them, and so that an evaluation of this clip can leave them out.
    chosen = []
    for label, source in zip(baseset.labels, baseset.sources or (), strict=False):
        if source is not None and source.frame is not None:
            say(args, f"  {label}: frame {source.frame} at {source.time:.2f} s")
            chosen.append({"label": label, "frame": source.frame, "time": source.time})
    write_report(report, {"video": video, "baseset": str(path), "bases": chosen}, args)


def add_bases_command(sub, parents=()) -> argparse.ArgumentParser:
    """Add ``bases`` to ``sub``, lipgl's subcommands (see ``options.add_command``)."""
    p = add_command(sub, parents, "bases", _SUMMARY, _API, EXAMPLE)
    p.add_argument("video", nargs="?", help="video file (or --images)")
    p.add_argument(
        "--images", help="photos by label instead of a video: A=a.jpg,I=i.jpg,...,N=n.jpg"
    )
    p.add_argument("-o", "--output", required=True, help="base-set folder to write")
    p.add_argument("--m", type=int, default=6, help="number of bases chosen by PCA (default 6)")
    p.add_argument("--at", help="frames named by label and time instead: A=1.04s,I=2.0s,...")
    p.add_argument("--labels", help="labels for the PCA-chosen bases, comma separated")
    p.add_argument("--overwrite", action="store_true", help="replace an existing base set")
    p.add_argument(
        "--allow-blink",
        action="store_true",
        help="keep a photo or --at frame whose eyes are shut (refused otherwise: every frame "
        "it weighs in would squint)",
    )
    add_max_gap(p)
    add_json_option(p, "the labels and the frames chosen")
    p.set_defaults(func=cmd_bases)
    return p
