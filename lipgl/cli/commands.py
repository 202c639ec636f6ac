"""The commands of ``lipgl``: each one reads its arguments, calls the library, reports.

Every output is checked before any work (:func:`lipgl._io.check_output`): never
an input of the same run, a file inside an input base set, or anything that is
not a regular file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lipgl._io import all_or_none, atomic_write_text, check_folder_name, check_output, resolved
from lipgl.cli.parse import (
    input_file,
    int_list,
    parse_at,
    parse_points,
)
from lipgl.cli.progress import Progress
from lipgl.cli.report import json_output, writable_output, write_report
from lipgl.cli.track import track_many
from lipgl.demo import demo_dir, run_demo
from lipgl.errors import InputError, TrackError
from lipgl.eval.report import format_table, write_json, write_sheet
from lipgl.eval.run import evaluate, transfer_motion
from lipgl.model.baseset import JSON_NAME, BaseSet
from lipgl.model.shape import ShapeModel, format_variance_table
from lipgl.model.track import Track
from lipgl.realface.bases import bases_from_images, bases_from_video
from lipgl.realface.landmarks import track_video
from lipgl.realface.retarget import default_transfer, scheme_track, track_driver
from lipgl.settings import DEFAULTS, PAPER, Settings
from lipgl.synth import Synthesizer
from lipgl.video import check_video_output, write_video

__all__ = [
    "cmd_bases",
    "cmd_demo",
    "cmd_eval",
    "cmd_pca",
    "cmd_render",
    "cmd_track",
    "cmd_transfer",
    "settings_of",
]


def _same_path(a: str | Path, b: str | Path) -> bool:
    """True when two outputs name one file (symbolic links followed)."""
    return Path(a).resolve() == Path(b).resolve()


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


def _progress(args: argparse.Namespace, total: int, label: str = "rendering") -> Progress:
    return Progress(total, label=label, enabled=not args.quiet)


def _say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text)


# --- commands --------------------------------------------------------------


def cmd_demo(args: argparse.Namespace) -> None:
    output = check_video_output(args.output)
    check_output(output, input_folders=[demo_dir()])
    total = Track.load(demo_dir() / "konnichiwa.track.json").T
    bar = _progress(args, total)
    try:
        result = run_demo(output, crf=args.crf, preset=args.preset, progress=bar)
    finally:
        bar.close()
    panels = "ground truth | experiment A | B | real face"
    print(f"wrote {result.path} ({result.frames} frames: {panels})")
    print(f"experiment A landmark RMS error: {result.landmark_rmse:.3f} px (all points)")
    print(
        f"experiment A mean PSNR vs ground truth: {result.mean_psnr:.2f} dB "
        f"({result.identical} of {result.frames} frames pixel-identical, left out of the mean)"
    )


def settings_of(args: argparse.Namespace) -> Settings:
    """The synthesis settings of a command: the tool's defaults (or --paper's), as overridden."""
    base = PAPER if getattr(args, "paper", False) else DEFAULTS
    align = getattr(args, "align", None)
    if isinstance(align, str):  # eval's --align similarity|none
        align = align == "similarity"
    return Settings(
        method=args.method or base.method,
        power=base.power if args.power is None else args.power,
        align=base.align if align is None else align,
        smooth=base.smooth if getattr(args, "smooth", None) is None else args.smooth,
        blend=base.blend,
    )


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


def cmd_render(args: argparse.Namespace) -> None:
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
        bar = _progress(args, track.T)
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
    _say(args, f"wrote {path} ({track.T} frames at {fps:g} fps)")
    width, height = args.size or baseset.size
    if width % 2 or height % 2:
        _say(
            args,
            f"note: H.264 in yuv420p needs even sizes, so {width}x{height} was padded to "
            f"{width + width % 2}x{height + height % 2} by repeating the last column/row",
        )


def cmd_pca(args: argparse.Namespace) -> None:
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


def cmd_track(args: argparse.Namespace) -> None:
    if len(args.video) > 1 or Path(args.video[0]).is_dir():
        track_many(args)  # a folder of track files
        return
    video = input_file(args.video[0], "video")
    output = writable_output(args.output, inputs=[video])
    report = json_output(args, [video], outputs=[output])
    bar = _progress(args, 0, label="tracking")
    try:
        result = track_video(
            video,
            max_gap=args.max_gap,
            step=args.step,
            max_frames=args.max_frames,
            progress=bar,
        )
    finally:
        bar.close()
    result.track.save(output)
    if result.missing:
        frames = ", ".join(str(i) for i in result.missing)
        print(f"no face found in {len(result.missing)} frame(s), interpolated: {frames}")
    _say(args, f"wrote {output} ({result.track.T} frames, {result.track.p} points)")
    clip = {"clip": video, "output": str(output), "frames": result.track.T, "error": None}
    write_report(report, {"clips": [{**clip, "missing": list(result.missing)}]}, args)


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
    _say(args, f"{how} {path} ({baseset.m} bases from photos: {' '.join(baseset.labels)})")
    bases = [{"label": label, "photo": photos[label]} for label in baseset.labels]
    write_report(report, {"baseset": str(path), "bases": bases}, args)


def cmd_bases(args: argparse.Namespace) -> None:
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
    bar = _progress(args, 0, label="tracking")
    try:
        baseset = bases_from_video(
            video,
            m=args.m,
            at=at,
            labels=labels,
            max_gap=args.max_gap,
            allow_blink=args.allow_blink,
            progress=bar,
        )
    finally:
        bar.close()
    path = baseset.save(args.output, overwrite=args.overwrite)
    how = "replaced the base set in" if replacing else "wrote"
    _say(args, f"{how} {path} ({baseset.m} bases: {' '.join(baseset.labels)})")
    # The chosen frames are printed (and recorded in baseset.json) so that a user can
    # check them, and so that an evaluation of this clip can leave them out.
    chosen = []
    for label, source in zip(baseset.labels, baseset.sources or (), strict=False):
        if source is not None and source.frame is not None:
            _say(args, f"  {label}: frame {source.frame} at {source.time:.2f} s")
            chosen.append({"label": label, "frame": source.frame, "time": source.time})
    write_report(report, {"video": video, "baseset": str(path), "bases": chosen}, args)


def cmd_eval(args: argparse.Namespace) -> None:
    video = input_file(args.video, "video")
    json_out = sheet_out = None
    if args.json:
        json_out = writable_output(args.json, [video], [args.baseset], what="--json")
    if args.sheet:
        sheet_out = writable_output(args.sheet, [video], [args.baseset], what="--sheet")
    if json_out and sheet_out and _same_path(json_out, sheet_out):
        raise InputError(f"--json and --sheet are the same file {args.json!r}; give two names")
    baseset = BaseSet.load(args.baseset)
    settings = settings_of(args)
    bar = _progress(args, 0, label="evaluating")
    try:
        result = evaluate(
            baseset,
            video,
            fit_indices=parse_points(args.fit_points) if args.fit_points else None,
            exclude_frames=int_list(args.exclude_frames) if args.exclude_frames else (),
            align="similarity" if settings.align else "none",
            k=args.k,
            method=settings.method,
            power=settings.power,
            max_frames=args.max_frames,
            sheet_frames=args.sheet_frames,
            mouth_pad=args.mouth_pad,
            force=args.force,
            progress=bar,
        )
    finally:
        bar.close()
    print(format_table(result))
    with all_or_none():  # a full disk at the sheet must not leave the JSON alone
        if json_out:
            write_json(result, json_out)
        if sheet_out:
            write_sheet(result, sheet_out, region=args.sheet_region)
    for written in (json_out, sheet_out):
        if written:
            _say(args, f"wrote {written}")


def cmd_transfer(args: argparse.Namespace) -> None:
    video = input_file(args.video, "video")
    folders = [args.baseset, args.transfer_from]
    output = json_out = None
    if args.output:
        output = check_video_output(args.output)
        check_output(output, inputs=[video], input_folders=folders)
    if args.json:
        json_out = writable_output(args.json, [video], folders, what="--json")
    if output and json_out and _same_path(output, json_out):
        raise InputError(f"-o and --json are the same file {args.json!r}; give two names")
    baseset = BaseSet.load(args.baseset)
    source = BaseSet.load(args.transfer_from) if args.transfer_from else None
    settings = settings_of(args)
    bar = _progress(args, 0, label="transferring")
    try:
        result = transfer_motion(
            baseset,
            video,
            k=args.k,
            method=settings.method,
            power=settings.power,
            max_frames=args.max_frames,
            out_video=output,
            source=source,
            transfer=args.transfer,
            smooth=settings.smooth,
            progress=bar,
        )
    finally:
        bar.close()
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
        _say(args, f"wrote {json_out}")
    if output:
        _say(args, f"wrote {output}")
