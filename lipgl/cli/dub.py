"""``lipgl dub``: new lip motion rendered into real footage (over :func:`lipgl.dub.dub`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from lipgl._io import check_output
from lipgl._temps import work_folder
from lipgl.cli.options import add_options, settings_of
from lipgl.cli.parse import input_file, whole_number
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import add_json_option, json_output, write_report
from lipgl.cli.speak import CUES_HELP, add_dat_fps_argument, check_text_alone, speech_driver
from lipgl.dub.footage import LOOPS, footage_rate
from lipgl.dub.run import DubResult, check_scheme, dub, mouth_driver
from lipgl.errors import InputError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.speech.learn import visemes_for
from lipgl.speech.visemes import load_map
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

Frame rate: speech (--text, --audio, --cues) is sampled at the footage's own
frame times and written at the footage's rate, exactly (29.97 fps footage gives
30000/1001 fps), one output frame per footage frame. A --track keeps its frame
rate, each of its frames showing the footage frame at its time. There is no
--fps: the rate is the footage's (or the track's); convert the footage first to
dub at another.

Python: lipgl.dub.dub(footage, baseset, driver, output)"""


def add_dub_command(
    sub: argparse._SubParsersAction, parents: Sequence[argparse.ArgumentParser] = ()
) -> argparse.ArgumentParser:
    """Add ``dub`` to ``lipgl``'s subcommands and return its parser (arguments as for batch)."""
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
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--track",
        help="track JSON of all 48 scheme points (`lipgl track`), of any person: its lip motion",
    )
    what.add_argument("--text", help="text to say, made into speech by espeak-ng (lipgl[speech])")
    what.add_argument("--cues", help=CUES_HELP)
    add_dat_fps_argument(p)
    p.add_argument(
        "--audio",
        help="speech audio that drives the mouth (lipgl[speech]); with --track or --cues, only "
        "the sound muxed in",
    )
    p.add_argument("--transcript", help="the words of --audio: text or a text file")
    p.add_argument(
        "--lang", default="en", help="language of --text: en or ja (romaji, kana or kanji)"
    )
    p.add_argument("--map", help="JSON phone -> viseme map, as for speak (default: A I U E O N)")
    p.add_argument(
        "--retarget",
        action="store_true",
        help="the --track is another person's: carry its lip displacements, not its lip shapes",
    )
    p.add_argument("-o", "--output", required=True, help="MP4 to write")
    p.add_argument("--loop", choices=LOOPS, default="pingpong", help="default pingpong")
    add_options(p, "--power")
    p.add_argument(
        "--track-every",
        type=whole_number,
        default=1,
        metavar="N",
        help="find the face on every N-th footage frame only, interpolating between (faster, "
        "an approximation; default 1: every frame)",
    )
    # Refused with the reason (the rate is the footage's), rather than argparse's
    # "unrecognized arguments" for a flag that speak and render take.
    p.add_argument("--fps", help=argparse.SUPPRESS)
    add_options(p, "--crf", "--preset", "--backend")
    p.add_argument(
        "--force",
        action="store_true",
        help="dub footage of another person than the bases' (refused otherwise: the bases' "
        "mouth would be pasted onto another face)",
    )
    add_json_option(p, "the frames dubbed and passed through")
    p.set_defaults(func=cmd_dub)
    return p


def cmd_dub(args: argparse.Namespace) -> None:
    """Run ``lipgl dub``: check every output first, then stream the footage."""
    if not (args.track or args.text is not None or args.cues or args.audio):
        raise InputError("say what drives the mouth: --track, --text, --cues or --audio")
    check_text_alone(args)
    if args.transcript and (args.track or args.cues or not args.audio):
        raise InputError("--transcript goes with --audio (without --track or --cues)")
    output = check_video_output(args.output)
    check_output(
        output,
        inputs=[
            input_file(args.footage, "FOOTAGE", must_exist=True),
            input_file(args.track, "--track", must_exist=True) if args.track else None,
            input_file(args.cues, "--cues", must_exist=True) if args.cues else None,
            input_file(args.audio, "--audio", must_exist=True) if args.audio else None,
            input_file(args.map, "--map", must_exist=True) if args.map else None,
        ],
        input_folders=[args.bases],
    )
    report = json_output(
        args, [args.footage, args.track, args.cues, args.audio, args.map], [args.bases], [output]
    )
    info = probe(args.footage)  # one line naming the file when it has no video stream
    if args.fps is not None:
        rate = footage_rate(info.get("fps"))[0]
        rate = f"{rate:.5g} fps" if rate else "none given"
        raise InputError(
            f"dub takes no --fps: speech is written at the footage's frame rate ({rate} for "
            f"{args.footage}), one frame per footage frame, and a --track at its own rate; "
            "to dub at another rate, convert the footage first"
        )
    baseset = BaseSet.load(args.bases)
    check_scheme(baseset)
    with work_folder("lipgl-dub-") as work:
        if args.track:
            driver = mouth_driver(Track.load(args.track), baseset, retarget=args.retarget)
            audio = args.audio
        else:
            # Bases made from this footage (B0..) have no visemes yet: the footage is
            # the same person (dub checks), so they are learnt from its own sound.
            mapping = load_map(args.map) if args.map else None
            with progress_bar(args, 0, label="learning visemes") as bar:
                visemes = visemes_for(baseset, args.footage, mapping, progress=bar)
            driver = speech_driver(args, work, **({} if visemes is None else {"visemes": visemes}))
            audio = getattr(driver, "audio", None)
        result = _run(args, baseset, driver, output, audio)
    write_report(
        report,
        {
            "output": str(result.path),
            "frames": result.frames,
            "fps": result.fps,
            "passed_through": result.passed_through,
            "no_face": list(result.no_face),
            "bad_size": list(result.bad_size),
            "notes": list(result.notes),
            "seconds": result.seconds,
        },
        args,
    )


def _run(args: argparse.Namespace, baseset, driver, output, audio) -> DubResult:
    with progress_bar(args, 0, label="dubbing") as bar:
        result = dub(
            args.footage,
            baseset,
            driver,
            output,
            audio=audio,
            loop=args.loop,
            power=settings_of(args).power,  # the tool's (settings.DEFAULTS) unless --power
            crf=args.crf,
            preset=args.preset,
            backend=args.backend,
            progress=bar,
            track_every=args.track_every,
            force=args.force,
        )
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
    return result
