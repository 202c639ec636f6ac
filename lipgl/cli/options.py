"""What the commands' parsers share: a command's subparser, and the options several take.

:func:`add_command` makes each command's subparser the one way (``--help``'s summary,
the Python call it maps onto, an example). The shared options are declared once and
read back as one ``Settings``.

``render``'s declarations are the ones: ``eval``, ``transfer``, ``pca``, ``batch``,
``dub``, ``speak`` and ``demo`` take each shared option they have from
:func:`add_options`, so that a flag has the same name, type, default and help
wherever it appears (``tests/test_cli_options.py`` checks the parsers). The
differences that are meant are declared here too, each under its own name:

- :func:`add_align_choice`: ``eval``'s ``--align similarity|none``, in the words
  of :func:`lipgl.eval.run.evaluate`, where render's and batch's is a switch;
- :func:`add_fixed_method`: ``pca``'s ``--method``, whose default is the paper's
  model (Table 1 is the paper's), not the tool's.

``--fps`` means one thing in every command (:data:`FPS_MEANS`): the output's frame
rate, the motion sampled at it over its own time. Its default differs: a track's
own rate (render, batch), 25 for speech, which has none (speak), and the footage's
for a dub (where it is refused: the footage decides).

:func:`settings_of` turns the parsed options into the :class:`lipgl.settings.Settings`
of a synthesis: the tool's defaults, or ``--paper``'s, as overridden.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from lipgl.cli.parse import fps_value, k_value, power_value, size_value
from lipgl.settings import DEFAULTS, PAPER, X264_PRESET, Settings

__all__ = [
    "FPS_MEANS",
    "SHARED",
    "add_command",
    "add_align_choice",
    "add_fixed_method",
    "add_max_gap",
    "add_options",
    "add_paper_option",
    "settings_of",
]

#: What ``--fps`` means, in every command's help.
FPS_MEANS = "frames per second of the video; the motion is sampled at it over its own time"


def add_command(
    sub: argparse._SubParsersAction,
    parents: Sequence[argparse.ArgumentParser],
    name: str,
    summary: str,
    api: str,
    example: str,
) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` to ``lipgl``'s parser and return its parser.

    Parameters
    ----------
    sub : the ``add_subparsers()`` object of ``lipgl``'s parser
    parents : parsers whose options the command shares (``--quiet``, ``--debug``)
    name, summary : the command and its one-line help
    api : the library call the command maps onto, shown by ``--help``
    example : a command line, shown by ``--help``
    """
    return sub.add_parser(
        name,
        parents=list(parents),
        help=summary,
        description=f"{summary}\n\nPython: {api}",
        epilog=f"example:\n  {example}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


_METHODS = (
    "'paper': Eq. 3 as written (pooled x/y PCA, separate coefficients); "
    "'joint': centred PCA of the stacked 2n-vectors, steadier from few tracked points"
)

#: flag -> the keywords of its ``add_argument``: the one declaration of each shared option.
#: A default of None is the tool's (settings.DEFAULTS, resolved by settings_of), or the
#: inputs' (the track's frame rate, the bases' size), or batch's manifest line's own.
_DECLARED: dict[str, dict[str, Any]] = {
    "--k": {
        "type": k_value,
        "default": None,
        "help": "principal components: a count, or a variance fraction such as 0.95 "
        "(default: as many as the tracked points can determine)",
    },
    "--method": {
        "choices": ("paper", "joint"),
        "default": None,
        "help": f"{_METHODS} (default: {DEFAULTS.method})",
    },
    "--power": {
        "type": power_value,
        "default": None,
        "help": f"texture weight 1/d^power (default {DEFAULTS.power:g})",
    },
    "--smooth": {
        "type": float,
        "default": None,
        "help": "temporal Gaussian smoothing of the coefficients, sigma in frames (0 = off; "
        f"default {DEFAULTS.smooth:g})",
    },
    "--align": {
        "action": argparse.BooleanOptionalAction,
        "default": None,
        "help": "map each tracked frame onto the bases' frame by a similarity: of its stable "
        "points for a track of lipgl's scheme (default on), fitted to the points for a "
        "hand-marked track (asked for with --align)",
    },
    "--fps": {
        "type": fps_value,
        "help": f"{FPS_MEANS} (default: the track's own rate)",
    },
    "--size": {"type": size_value, "help": "output size WxH (default: the bases')"},
    "--crf": {"type": int, "default": 18, "help": "x264 quality, 0-51 (default 18)"},
    "--preset": {"default": X264_PRESET, "help": f"x264 preset (default {X264_PRESET})"},
    "--backend": {"help": "moderngl backend (default egl, or $LIPGL_GL_BACKEND)"},
    "--max-gap": {
        "type": int,
        "default": 5,
        "help": "longest run of frames without a face to interpolate (default 5)",
    },
}

#: the shared options' flags
SHARED = tuple(_DECLARED)


def add_options(parser: argparse.ArgumentParser | argparse._ArgumentGroup, *flags: str) -> None:
    """Add the shared options ``flags`` (of :data:`SHARED`) to ``parser``, in that order.

    ``parser`` may be an argument group (batch's render options).
    """
    for flag in flags:
        parser.add_argument(flag, **_DECLARED[flag])


def add_max_gap(parser: argparse.ArgumentParser) -> None:
    """``--max-gap`` (track, bases)."""
    add_options(parser, "--max-gap")


def add_fixed_method(parser: argparse.ArgumentParser, method: str) -> None:
    """``--method`` with a default of its own: ``pca``'s, since Table 1 is the paper's model's."""
    parser.add_argument(
        "--method",
        choices=("paper", "joint"),
        default=method,
        help=f"{_METHODS} (default: {method})",
    )


def add_align_choice(parser: argparse.ArgumentParser) -> None:
    """``eval``'s ``--align similarity|none``: evaluate()'s own words for the alignment.

    Not render's switch (``--align/--no-align``): eval names the alignment it scores, as
    its JSON report does. :func:`settings_of` reads both.
    """
    parser.add_argument(
        "--align",
        choices=("similarity", "none"),
        default=None,
        help="align the clip's face onto the bases' frame (default similarity; none with --paper)",
    )


#: --paper's settings (settings.PAPER) in the words of the options that set them; "align" is
#: the switch (render), "align_choice" eval's --align similarity|none.
_PAPER_WORDS = {
    "method": f"--method {PAPER.method}",
    "power": f"--power {PAPER.power:g}",
    "align": "--align" if PAPER.align else "--no-align",
    "align_choice": f"--align {'similarity' if PAPER.align else 'none'}",
    "smooth": f"--smooth {PAPER.smooth:g}",
}


def add_paper_option(parser: argparse.ArgumentParser, *sets: str) -> None:
    """``--paper``; its help names what it sets, in the command's own options ``sets``.

    ``sets``: keys of ``_PAPER_WORDS``, only those of options the command has (eval has
    no --smooth: its help says nothing of one).
    """
    parser.add_argument(
        "--paper",
        action="store_true",
        help="the paper's settings read literally: "
        + " ".join(_PAPER_WORDS[key] for key in sets)
        + " (options given beside it still win)",
    )


def settings_of(args: argparse.Namespace) -> Settings:
    """The synthesis settings of a command: the tool's defaults (or --paper's), as overridden.

    An option the command does not have is the default's.
    """
    base = PAPER if getattr(args, "paper", False) else DEFAULTS
    align = getattr(args, "align", None)
    if isinstance(align, str):  # eval's --align similarity|none
        align = align == "similarity"
    method, power, smooth = (getattr(args, name, None) for name in ("method", "power", "smooth"))
    return Settings(
        method=method or base.method,
        power=base.power if power is None else power,
        align=base.align if align is None else align,
        smooth=base.smooth if smooth is None else smooth,
        blend=base.blend,
        k=getattr(args, "k", None),
    )
