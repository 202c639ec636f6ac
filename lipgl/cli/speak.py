"""The speech commands: ``lipgl speak``, ``lipgl cues`` and ``lipgl visemes`` (lipgl[speech]).

Each is thin over :mod:`lipgl.speech`: a driver from text, audio or cues, rendered
by :class:`lipgl.synth.Synthesizer` and written with its sound by
:func:`lipgl.video.write_video`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lipgl._io import check_output
from lipgl._temps import work_folder
from lipgl.cli.options import FPS_MEANS, add_command, add_options
from lipgl.cli.parse import fps_value
from lipgl.cli.progress import progress_bar
from lipgl.cli.report import add_json_option, default_output, json_output, write_report
from lipgl.demo import attribution, grid_face_dir
from lipgl.errors import InputError
from lipgl.model.baseset import BaseSet
from lipgl.speech.align import align, recognise
from lipgl.speech.audio import read_audio
from lipgl.speech.cues import (
    CUE_FORMATS,
    DAT_FPS,
    cue_format_of,
    format_cues,
    phones_to_cues,
    write_cues,
)
from lipgl.speech.inputs import speech_driver as driver_of_inputs
from lipgl.speech.learn import learn_visemes
from lipgl.speech.phones import read_transcript, transcript_file
from lipgl.speech.visemes import VISEMES_JSON, save_visemes
from lipgl.synth import Synthesizer
from lipgl.video import check_video_output, write_video

__all__ = ["add_speech_commands", "cmd_speak", "cmd_cues", "cmd_visemes", "EXAMPLES"]

#: speak's output when -o is not given (in the current folder).
SPEAK_OUTPUT = "speech.mp4"

EXAMPLES = {
    "speak": 'lipgl speak --text "hello, how are you" -o hello.mp4',
    "cues": 'lipgl cues talk.wav --transcript "hello, how are you" -o talk.tsv',
    "visemes": 'lipgl visemes clip.mpg --bases bases/ --transcript "set white with p two soon"',
}


def add_speech_commands(sub, parents) -> None:
    """Add ``speak``, ``cues`` and ``visemes`` to the ``lipgl`` subparsers."""

    def command(name: str, summary: str, api: str) -> argparse.ArgumentParser:
        return add_command(sub, parents, name, summary, api, EXAMPLES[name])

    p = command(
        "speak",
        "make a base set say text, audio or mouth cues, to an MP4 with the sound "
        "(--text needs espeak-ng, --audio lipgl[speech])",
        "lipgl.speech.from_text / from_audio / from_cues, then Synthesizer(baseset).frames(driver)",
    )
    p.add_argument(
        "baseset",
        nargs="?",
        help="base-set folder (labels A I U E O N, or a visemes.json; default: the real "
        "face that ships with lipgl, a GRID speaker)",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument("--text", help="text to say, made into speech by espeak-ng")
    what.add_argument("--cues", help=CUES_HELP)
    add_dat_fps_argument(p)
    p.add_argument("--audio", help="speech audio (any file with sound); with --cues, its sound")
    p.add_argument("--transcript", help="the words of --audio: text or a text file")
    p.add_argument(
        "--lang",
        choices=("en", "ja"),
        default="en",
        help="--text language (ja: romaji, kana or kanji)",
    )
    p.add_argument(
        "-o",
        "--output",
        help=f"MP4 to write (default {SPEAK_OUTPUT} here, never replacing one already there)",
    )
    p.add_argument("--fps", type=fps_value, default=25.0, help=f"{FPS_MEANS} (default 25)")
    p.add_argument("--map", help="JSON phone -> viseme map (default: onto A I U E O N)")
    add_options(p, "--size", "--crf", "--preset")
    add_json_option(p, "the frames, rate and length written")
    p.set_defaults(func=cmd_speak)

    p = command(
        "cues",
        "export mouth cues of speech audio for animation tools (needs lipgl[speech])",
        "lipgl.speech.cues.write_cues(path, phones_to_cues(align(read_audio(audio), text)[0]))",
    )
    p.add_argument("speech", metavar="AUDIO", help="speech audio (any file with sound)")
    p.add_argument("--transcript", help="the words said: text or a text file")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="cue file: .tsv or .txt (Rhubarb TSV), .xml, .json or .dat (Moho), or - for stdout",
    )
    p.add_argument(
        "-f",
        "--format",
        choices=CUE_FORMATS,
        help="cue format whatever the name (default: the suffix's; tsv for -o -); plain is "
        "'start end label' lines",
    )
    add_dat_fps_argument(p)
    p.add_argument("--labels", choices=("rhubarb", "lipgl"), default="rhubarb", help="cue labels")
    p.set_defaults(func=cmd_cues)

    p = command(
        "visemes",
        f"learn a base set's viseme shapes from a clip of the same person ({VISEMES_JSON})",
        "lipgl.speech.learn.learn_visemes(clip, baseset, transcript)",
    )
    p.add_argument("clip", help="video of the same person talking, with its sound")
    p.add_argument("--bases", required=True, help="base-set folder (made by lipgl bases)")
    p.add_argument("--transcript", help="the clip's words: text or a text file")
    p.add_argument(
        "--force",
        action="store_true",
        help="learn from a clip of another person than the bases' (refused otherwise: their "
        "lip shapes would drive every speak of these bases)",
    )
    p.set_defaults(func=cmd_visemes)


#: --cues of speak and dub.
CUES_HELP = "mouth cues: Rhubarb TSV, XML, JSON or Moho DAT, or 'start end label' lines"


def add_dat_fps_argument(parser: argparse.ArgumentParser) -> None:
    """``--dat-fps``: the frame rate of a Moho .dat cue file (speak, dub, cues)."""
    parser.add_argument(
        "--dat-fps",
        type=float,
        default=DAT_FPS,
        help=f"frame rate of a .dat cue file's frame numbers (default {DAT_FPS:g}, Rhubarb's)",
    )


def _inputs(args) -> list[str]:
    transcript = transcript_file(args.transcript)
    return [x for x in (args.audio, getattr(args, "cues", None), args.map, transcript) if x]


def check_text_alone(args: argparse.Namespace) -> None:
    """Refuse --text with --audio or --transcript (speak and dub, before anything is read)."""
    if args.text is not None and (args.audio or args.transcript is not None):
        raise InputError("--text makes its own audio: give --text, or --audio [--transcript]")


def speech_driver(args: argparse.Namespace, work: Path, **options):
    """The SpeechDriver of --text, --cues [--audio] or --audio [--transcript], with --map.

    ``speak`` and ``dub`` share it; ``work`` is a folder for the speech --text makes.
    The choice is :func:`lipgl.speech.inputs.speech_driver`'s, as for ``lipgl batch``;
    the flags were checked together in the commands' words before.
    """
    return driver_of_inputs(
        text=args.text,
        lang=args.lang,
        audio=args.audio or None,
        transcript=args.transcript,
        cues=getattr(args, "cues", None) or None,
        dat_fps=args.dat_fps,
        mapping=args.map or None,
        work=work,
        **options,
    )


def cmd_speak(args: argparse.Namespace) -> None:
    check_text_alone(args)
    if args.text is None and not args.cues and not args.audio:
        raise InputError("say what: give --text, --audio [--transcript] or --cues [--audio]")
    if args.transcript is not None and (not args.audio or args.cues):
        raise InputError("--transcript goes with --audio (and not with --cues, which are timed)")
    output = check_video_output(default_output(args.output, SPEAK_OUTPUT))
    folder = grid_face_dir() if args.baseset is None else args.baseset
    check_output(output, inputs=_inputs(args), input_folders=[folder])
    report = json_output(args, _inputs(args), [folder], [output])
    baseset = BaseSet.load(folder)
    with work_folder("lipgl-speak-") as work:
        driver = speech_driver(args, work, fps=args.fps)
        with Synthesizer(baseset, size=args.size) as synth:
            frames = synth.frames(driver)
            with progress_bar(args, driver.frame_count, label="rendering") as bar:
                path = write_video(
                    output,
                    frames,
                    fps=args.fps,
                    crf=args.crf,
                    preset=args.preset,
                    audio=driver.audio,
                    progress=bar,
                )
    doc = {"output": str(path), "frames": driver.frame_count, "fps": args.fps}
    write_report(report, {**doc, "seconds": driver.duration}, args)
    if not args.quiet:
        frames = driver.frame_count
        print(f"wrote {path} ({frames} frames at {args.fps:g} fps, {driver.duration:.2f} s)")
        credit = attribution(folder)
        if credit:  # the face's licence asks for it wherever the video is shown
            print(f"face: {credit}")


def cmd_cues(args: argparse.Namespace) -> None:
    to_stdout = args.output == "-"
    # The format is settled before the audio is read: a name that says none fails at once.
    fmt = args.format or ("tsv" if to_stdout else cue_format_of(args.output))
    inputs = [args.speech, transcript_file(args.transcript)]
    output = None if to_stdout else check_output(args.output, inputs=inputs)
    samples = read_audio(args.speech)
    if args.transcript is not None:
        phones = align(samples, read_transcript(args.transcript))[0]
    else:
        phones = recognise(samples)
    cues = phones_to_cues(phones, args.labels)
    if output is None:
        sys.stdout.write(format_cues(cues, fmt, sound_file=args.speech, dat_fps=args.dat_fps))
        return
    path = write_cues(output, cues, fmt, sound_file=args.speech, dat_fps=args.dat_fps)
    if not args.quiet:
        print(f"wrote {path} ({args.labels} cues, {fmt})")


def cmd_visemes(args: argparse.Namespace) -> None:
    # visemes.json is written into the base set (on purpose), but never over an input:
    # checked before the clip is tracked.
    check_output(
        Path(args.bases) / VISEMES_JSON,
        inputs=[args.clip, transcript_file(args.transcript)],
        what="visemes",
    )
    baseset = BaseSet.load(args.bases)
    transcript = read_transcript(args.transcript) if args.transcript is not None else None
    with progress_bar(args, 0, label="tracking") as bar:
        shapes = learn_visemes(args.clip, baseset, transcript, progress=bar, force=args.force)
    scheme = None if baseset.scheme is None else baseset.scheme.name
    path = save_visemes(args.bases, shapes, scheme=scheme, source=str(args.clip))
    if not args.quiet:
        print(f"wrote {path} ({' '.join(shapes)})")
