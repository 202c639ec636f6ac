"""The ``lipgl`` command: a thin layer over the public API.

Every command maps onto library calls a Python user can make directly (named in
each command's help). Exit codes: 0 on success, 2 on a usage error (argparse),
1 on any other error, reported as one line without a traceback unless
``--debug`` is given; 130 on SIGINT (Ctrl-C) and 143 on SIGTERM, after the
temporary files are removed (the previous output is left as it was).
``--quiet`` and ``--debug`` go before or after the command.

No output may replace an input of the same run, a file inside an input base
set, or anything that is not a regular file (``/dev/null``, a FIFO, a folder):
each command checks its outputs before any work (:func:`lipgl._io.check_output`).

The library's messages name Python parameters ("pass overwrite=True"); the
one-line error names the command's flags instead ("pass --overwrite"), through
the table :data:`_PARAMETER_FLAGS`.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import textwrap
import threading
import warnings
from collections.abc import Sequence

from lipgl import __version__
from lipgl._signals import signals_deferred
from lipgl._temps import remove_pending
from lipgl.cli.app import EXAMPLE as APP_EXAMPLE
from lipgl.cli.app import add_app_command
from lipgl.cli.batch import EXAMPLE as BATCH_EXAMPLE
from lipgl.cli.batch import add_batch_command
from lipgl.cli.commands import (
    cmd_bases,
    cmd_demo,
    cmd_eval,
    cmd_pca,
    cmd_render,
    cmd_track,
    cmd_transfer,
)
from lipgl.cli.dub import EXAMPLE as DUB_EXAMPLE
from lipgl.cli.dub import add_dub_command
from lipgl.cli.parse import (
    fps_value,
    k_value,
    origin_value,
    positive_float,
    size_value,
)
from lipgl.cli.report import add_json_option
from lipgl.cli.show import add_show_command
from lipgl.cli.speak import EXAMPLES as SPEECH_EXAMPLES
from lipgl.cli.speak import add_speech_commands
from lipgl.errors import InputError, LipglError, LipglWarning
from lipgl.realface.retarget import TRANSFER_MODES
from lipgl.settings import DEFAULTS, X264_PRESET

__all__ = ["main", "run", "build_parser", "EXAMPLES"]

EXAMPLES = {
    "demo": "lipgl demo -o demo.mp4",
    "render": "lipgl render face/ talk.track.json -o talk.mp4 --audio talk.wav",
    "pca": "lipgl pca assets/demo/face_a",
    "track": "lipgl track clip.mpg -o clip.track.json",
    "bases": "lipgl bases clip.mpg -o bases/ --at A=1.04s,I=1.6s,U=2.2s,E=0.4s,O=0.8s,N=0.1s",
    "eval": "lipgl eval bases/ other_clip.mpg --json eval.json --sheet eval.png",
    "transfer": "lipgl transfer her_bases/ his_clip.mpg -o side_by_side.mp4",
    "batch": BATCH_EXAMPLE,
    "dub": DUB_EXAMPLE,
    "app": APP_EXAMPLE,
    **SPEECH_EXAMPLES,
}


# --- parser ----------------------------------------------------------------


def _add_max_gap(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--max-gap",
        type=int,
        default=5,
        help="longest run of frames without a face to interpolate (default 5)",
    )


def _add_model_options(parser: argparse.ArgumentParser, method: str | None = None) -> None:
    """--k and --method; ``method`` None: the tool's default (settings.DEFAULTS, or --paper's)."""
    parser.add_argument(
        "--k",
        type=k_value,
        default=None,
        help="principal components: a count, or a variance fraction such as 0.95 "
        "(default: as many as the tracked points can determine)",
    )
    parser.add_argument(
        "--method",
        choices=("paper", "joint"),
        default=method,
        help="'paper': Eq. 3 as written (pooled x/y PCA, separate coefficients); "
        "'joint': centred PCA of the stacked 2n-vectors, steadier from few tracked "
        + (
            f"points (default: {method})"
            if method
            else f"points (default: {DEFAULTS.method}; paper with --paper)"
        ),
    )


def _add_synthesis_options(parser: argparse.ArgumentParser, align: bool = True) -> None:
    """The texture-weight and alignment options, with the tool's one set of defaults."""
    parser.add_argument(
        "--power",
        type=positive_float,
        default=None,
        help=f"texture weight 1/d^power (default {DEFAULTS.power:g}; 1 with --paper)",
    )
    parser.add_argument(
        "--paper",
        action="store_true",
        help="the paper's settings read literally: --method paper --power 1 --no-align "
        "--smooth 0 (options given beside it still win)",
    )
    if align:
        parser.add_argument(
            "--align",
            action=argparse.BooleanOptionalAction,
            default=None,
            help="map each tracked frame onto the bases' frame by a similarity: of its stable "
            "points for a track of lipgl's scheme (default on; off with --paper), fitted to "
            "the points for a hand-marked track (asked for with --align)",
        )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lipgl",
        description="Talking-face synthesis from several real views "
        "(Gao, Mukaigawa, Ohta), rendered in one headless OpenGL pass.",
        epilog="example:\n  " + "\n  ".join(EXAMPLES.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"lipgl {__version__}")
    # --quiet and --debug are accepted before the command and after it. The
    # command's copies default to SUPPRESS, so that an option given before the
    # command is not reset to False by the subparser's default.
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress bar or notes")
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        default=argparse.SUPPRESS,
        help="no progress bar or notes",
    )
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show a traceback on errors",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def command(name: str, summary: str, api: str) -> argparse.ArgumentParser:
        return sub.add_parser(
            name,
            parents=[common],
            help=summary,
            description=f"{summary}\n\nPython: {api}",
            epilog=f"example:\n  {EXAMPLES[name]}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )

    p = command(
        "demo",
        "render experiments A and B on the embedded demo faces to an MP4",
        "lipgl.demo.run_demo(output)",
    )
    p.add_argument("-o", "--output", default="demo.mp4", help="MP4 to write (default demo.mp4)")
    p.add_argument("--crf", type=int, default=18, help="x264 quality, 0-51 (default 18)")
    p.add_argument("--preset", default=X264_PRESET, help=f"x264 preset (default {X264_PRESET})")
    p.set_defaults(func=cmd_demo)

    p = command(
        "render",
        "render a track on a base set to an MP4",
        "lipgl.Synthesizer(baseset).frames(track) and lipgl.write_video(path, frames, fps)",
    )
    p.add_argument("baseset", help="base-set folder (with baseset.json)")
    p.add_argument("track", help="track JSON (sample points per frame)")
    p.add_argument("-o", "--output", required=True, help="MP4 to write")
    _add_model_options(p)
    p.add_argument("--fps", type=fps_value, help="frame rate (default: the track's)")
    p.add_argument("--size", type=size_value, help="output size WxH (default: the bases')")
    p.add_argument("--audio", help="sound file to mux in, trimmed or padded to the video")
    p.add_argument(
        "--transfer-from",
        metavar="BASESET",
        help="the track is of this base set's person (experiment B): carry its motion onto "
        "BASESET (see --transfer)",
    )
    p.add_argument(
        "--transfer",
        choices=TRANSFER_MODES,
        help="how another person's motion reaches BASESET: retarget (no driver bases needed) "
        "adds the lip motion to BASESET's closed mouth; match pairs the two base sets' labels "
        "by lip shape, then carries the coefficients; labels carries them by the labels as "
        "they are (the paper's A I U E O N). Default with --transfer-from: labels for bases "
        "named alike, retarget for automatic ones (B0..)",
    )
    _add_synthesis_options(p)
    p.add_argument(
        "--smooth",
        type=float,
        default=None,
        help="temporal Gaussian smoothing of the coefficients, sigma in frames (0 = off; "
        f"default {DEFAULTS.smooth:g}, 0 with --paper)",
    )
    p.add_argument("--crf", type=int, default=18, help="x264 quality, 0-51 (default 18)")
    p.add_argument("--preset", default=X264_PRESET, help=f"x264 preset (default {X264_PRESET})")
    p.add_argument("--backend", help="moderngl backend (default egl, or $LIPGL_GL_BACKEND)")
    p.add_argument(
        "--region",
        choices=("auto",),
        help="auto: draw the first frame whole, then only the face region over it "
        "(a static camera; much faster on large frames)",
    )
    p.set_defaults(func=cmd_render)

    p = command(
        "pca",
        "print the variance table of a base set's shape model (the paper's Table 1)",
        "lipgl.ShapeModel.from_baseset(baseset).variance_table()",
    )
    p.add_argument("baseset", help="base-set folder (with baseset.json)")
    _add_model_options(p, method="paper")  # Table 1 is the paper's model's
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

    p = command(
        "track",
        "find landmarks in every frame of a video (needs lipgl[track])",
        "lipgl.realface.landmarks.track_video(path)",
    )
    p.add_argument(
        "video", nargs="+", help="video file; or several, or folders of them (a data set)"
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="track JSON to write; for several clips a folder, one STEM.track.json each",
    )
    _add_max_gap(p)
    p.add_argument("--step", type=int, default=1, help="track every STEP-th frame (default 1)")
    p.add_argument("--max-frames", type=int, help="track only the first N (tracked) frames")
    add_json_option(p, "the frames tracked, per clip")
    p.set_defaults(func=cmd_track)

    p = command(
        "bases",
        "pick base frames from a video and write a base set (needs lipgl[track])",
        "lipgl.realface.bases.bases_from_video(path, m, at)",
    )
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
    _add_max_gap(p)
    add_json_option(p, "the labels and the frames chosen")
    p.set_defaults(func=cmd_bases)

    p = command(
        "eval",
        "re-synthesise a real clip from a base set and score it against the real frames "
        "and three baselines (needs lipgl[track])",
        "lipgl.eval.run.evaluate(baseset, video)",
    )
    p.add_argument("baseset", help="base-set folder of the same person")
    p.add_argument("video", help="driving clip")
    _add_model_options(p)
    _add_synthesis_options(p, align=False)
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
    p.add_argument(
        "--align",
        choices=("similarity", "none"),
        default=None,
        help="align the clip's face onto the bases' frame (default similarity; none with --paper)",
    )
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
    p = command(
        "transfer",
        "experiment B: another person's clip drives a base set; side-by-side MP4 and the "
        "correlation of the mouth openings",
        "lipgl.eval.run.transfer_motion(baseset, video, out_video=..., transfer=...)",
    )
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
    _add_model_options(p)
    _add_synthesis_options(p, align=False)
    p.add_argument(
        "--smooth",
        type=float,
        default=None,
        help=f"temporal smoothing, sigma in frames (default {DEFAULTS.smooth:g})",
    )
    p.add_argument("--max-frames", type=int, help="use only the first N frames")
    p.add_argument("--json", help="write the openings and the correlation as JSON")
    p.set_defaults(func=cmd_transfer)
    add_batch_command(sub, [common])
    add_dub_command(sub, [common])
    add_show_command(sub, [common])
    add_speech_commands(sub, [common])
    add_app_command(sub, [common])
    return parser


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt so that clean-up runs.

    A BaseException, not an Exception: no ``except Exception`` on the way may
    swallow it, and every ``finally`` and ``except BaseException`` (the atomic
    writers' abort, the video encoder's stop) runs as for Ctrl-C.
    """


def _on_sigterm(signum: int, frame: object) -> None:
    # Once: a second SIGTERM during the clean-up must not cut it short.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise _Terminated


# Positional arguments that name files; the others are shown as --flags.
_POSITIONALS = frozenset({"baseset", "track", "video", "clip", "speech"})


def _refuse_nul(args: argparse.Namespace) -> None:
    """A NUL byte cannot be in a file name: say so for the argument, in one line."""
    for dest, given in vars(args).items():
        for value in given if isinstance(given, list) else [given]:  # nargs="+": a list
            if isinstance(value, str) and "\x00" in value:
                name = dest if dest in _POSITIONALS else "--" + dest.replace("_", "-")
                raise InputError(f"{name} {value!r} contains a NUL character; no file name can")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``lipgl`` command; returns the exit code.

    SIGTERM is handled like SIGINT while the command runs: the temporary files are
    removed, the previous output stays, and the exit code is 143 (130 for SIGINT).
    """
    # First thing, before the parser: a SIGTERM at any moment after this runs the clean-up.
    in_main_thread = threading.current_thread() is threading.main_thread()
    old_handler = signal.signal(signal.SIGTERM, _on_sigterm) if in_main_thread else None
    try:
        try:
            code = _main(argv)
        except _Terminated:
            print("lipgl: terminated", file=sys.stderr)
            code = 143
        except KeyboardInterrupt:  # during start-up, before the command's own handler
            print("lipgl: interrupted", file=sys.stderr)
            code = 130
        if code in (130, 143):
            # A signal that landed between a temporary file's making and the moment its
            # writer held on to it left the file to nobody: remove it. A second Ctrl-C
            # waits until this is done, and then changes nothing.
            try:
                with signals_deferred():
                    remove_pending()
            except (KeyboardInterrupt, _Terminated):
                pass
        return code
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, old_handler)


def run() -> None:
    """The ``lipgl`` program (console script, ``python -m lipgl.cli``): :func:`main`, then exit.

    After an interruption (exit 130 or 143) the clean-up has already run inside
    :func:`main`: the temporary files are gone and the previous outputs intact.
    The process then ends at once (``os._exit``): nothing is left to do, and the
    interpreter's teardown of the native libraries (Mesa's llvmpipe threads, EGL,
    FFmpeg) after a signal gains nothing. The rare SIGSEGV an interrupted
    ``lipgl render`` used to end with was the signal landing in Mesa's shader
    compile, which :class:`~lipgl.gl.renderer.Renderer` now holds signals back from.
    """
    code = main()
    if code in (130, 143):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing left to say
                pass
        os._exit(code)
    sys.exit(code)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", LipglWarning)
            _refuse_nul(args)
            args.func(args)
        # lipgl's warnings become one "note:" line each, after the command's output,
        # in the CLI's terms like the errors.
        said = set()
        for warning in caught:
            if issubclass(warning.category, LipglWarning):
                note = _cli_terms(str(warning.message), args.command)
                if note not in said:
                    said.add(note)
                    print(f"note: {note}", file=sys.stderr)
            else:
                warnings.showwarning(
                    warning.message, warning.category, warning.filename, warning.lineno
                )
    except KeyboardInterrupt:
        print("lipgl: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one line for every failure; --debug for the traceback
        if args.debug:
            raise
        print(f"lipgl {args.command}: error: {_one_line(exc, args.command)}", file=sys.stderr)
        return 1
    return 0


# Python parameter named in a library message -> the CLI flag that sets it, for
# the commands that have that flag: (parameter, flag, is a boolean flag, commands).
# A boolean reads "overwrite=True" -> "--overwrite"; a valued one reads
# "method='joint'" -> "--method joint" and a bare "k=" -> "--k".
_PARAMETER_FLAGS: tuple[tuple[str, str, bool, frozenset[str]], ...] = (
    ("overwrite", "--overwrite", True, frozenset({"bases", "batch"})),
    ("allow_blink", "--allow-blink", True, frozenset({"bases"})),
    ("force", "--force", True, frozenset({"dub", "eval", "visemes"})),
    ("jobs", "--jobs", False, frozenset({"batch"})),
    ("engine", "--engine", False, frozenset({"batch"})),
    ("address", "--address", False, frozenset({"batch"})),
    ("threads", "--threads", False, frozenset({"batch"})),
    ("results", "--results", False, frozenset({"batch"})),
    ("outdir", "--outdir", False, frozenset({"batch"})),
    ("align", "--align", True, frozenset({"render"})),
    ("align", "--align", False, frozenset({"eval"})),
    ("transfer_from", "--transfer-from", False, frozenset({"render", "transfer"})),
    ("method", "--method", False, frozenset({"render", "pca", "eval", "transfer"})),
    ("k", "--k", False, frozenset({"render", "pca", "eval", "transfer"})),
    ("origin", "--origin", False, frozenset({"pca"})),
    ("power", "--power", False, frozenset({"render", "eval", "transfer"})),
    ("transfer", "--transfer", False, frozenset({"render", "transfer"})),
    ("smooth", "--smooth", False, frozenset({"render", "transfer"})),
    ("at", "--at", False, frozenset({"bases"})),
    ("images", "--images", False, frozenset({"bases"})),
    ("labels", "--labels", False, frozenset({"bases"})),
    ("max_gap", "--max-gap", False, frozenset({"track", "bases"})),
    ("max_frames", "--max-frames", False, frozenset({"track", "eval"})),
    ("step", "--step", False, frozenset({"track"})),
    ("mapping", "--map", False, frozenset({"speak", "dub"})),
    ("dat_fps", "--dat-fps", False, frozenset({"speak", "dub", "cues"})),
    ("fmt", "--format", False, frozenset({"cues"})),
    ("fit_indices", "--fit-points", False, frozenset({"eval"})),
    ("exclude_frames", "--exclude-frames", False, frozenset({"eval"})),
    ("mouth_pad", "--mouth-pad", False, frozenset({"eval"})),
)

# A parameter's value as a message shows it: quoted, or up to the next space/punctuation.
_VALUE = r"""(?:'([^']*)'|"([^"]*)"|([^\s,;:()'"]+))?"""


def _cli_terms(text: str, command: str) -> str:
    """Rewrite the Python parameters named in ``text`` as ``command``'s flags."""
    for name, flag, boolean, commands in _PARAMETER_FLAGS:
        if command not in commands:
            continue
        if boolean:
            # "align=True (--align)": a message that already names the flag says it once.
            text = re.sub(rf"\b{name}=True\b(?:\s*\({re.escape(flag)}\))?", flag, text)
            text = re.sub(rf"\b{name}=False\b", f"without {flag}", text)
        else:

            def valued(match: re.Match[str], flag: str = flag) -> str:
                value = next((g for g in match.groups() if g is not None), "")
                return f"{flag} {value}" if value else flag

            text = re.sub(rf"\b{name}={_VALUE}", valued, text)
    return text


def _one_line(exc: BaseException, command: str = "") -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        # "B/baseset.json: Permission denied" rather than "[Errno 13] Permission denied: ..."
        text = f"{exc.filename}: {exc.strerror}"
    if isinstance(exc, LipglError):
        text = _cli_terms(text, command)
    if not isinstance(exc, (LipglError, OSError)):
        text = f"{type(exc).__name__}: {text} (an internal error; rerun with --debug)"
    return textwrap.shorten(text, width=400, placeholder=" ...")


if __name__ == "__main__":
    sys.exit(main())
