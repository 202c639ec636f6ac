"""The CLI's commands are one module each, and share their options' one declaration.

- Every shared option (the synthesis settings of ``lipgl.settings`` and the render
  options beside them) has the same option strings, type, default and help in
  every command that has it, save for the differences that are meant, named here.
- ``--paper``'s help names only flags of its own command.
- ``build_parser`` adds no command itself: each subparser is made by the command
  module named after it.
- The table that names library parameters as flags, read off the parsers,
  translates every row of the hand-written table it replaced as that did.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import pytest

from lipgl.cli import options
from lipgl.cli.main import _PARAMETER_FLAGS, _cli_terms, build_parser

MAIN = Path(__file__).resolve().parents[1] / "lipgl" / "cli" / "main.py"

#: the options declared once, in lipgl.cli.options
SHARED = (
    "--method",
    "--power",
    "--smooth",
    "--align",
    "--k",
    "--fps",
    "--size",
    "--crf",
    "--preset",
    "--backend",
    "--max-gap",
)

#: (command, flag) -> why its option is not the shared one
MEANT = {
    ("eval", "--align"): "a choice similarity|none, in evaluate()'s words, not render's switch",
    ("pca", "--method"): "Table 1 is the paper's model's: default paper",
    ("speak", "--fps"): "speech has no frame rate of its own: default 25",
    ("dub", "--fps"): "hidden: refused with the reason (the rate is the footage's)",
}


def _commands(parser: argparse.ArgumentParser | None = None) -> dict[str, argparse.ArgumentParser]:
    parser = parser or build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _action(command: argparse.ArgumentParser, flag: str) -> argparse.Action | None:
    return command._option_string_actions.get(flag)


def _declaration(action: argparse.Action) -> tuple:
    return (
        tuple(action.option_strings),
        type(action),
        action.type,
        action.default,
        action.choices,
        action.help,
    )


def _differences(commands: dict[str, argparse.ArgumentParser]) -> list[str]:
    """Each shared option that some command declares otherwise than the shared module."""
    reference = argparse.ArgumentParser()
    options.add_options(reference, *SHARED)
    found = []
    for flag in SHARED:
        expected = _declaration(_action(reference, flag))
        for name, command in commands.items():
            action = _action(command, flag)
            if action is None or (name, flag) in MEANT:
                continue
            if _declaration(action) != expected:
                found.append(f"{name} {flag}: {_declaration(action)} != {expected}")
    return found


def test_every_shared_option_is_declared_alike_in_every_command():
    commands = _commands()
    assert not _differences(commands)
    # The options are shared: each is in several commands.
    having = {flag: [n for n, c in commands.items() if _action(c, flag)] for flag in SHARED}
    assert {"render", "batch", "dub"} <= set(having["--power"]) & set(having["--crf"])
    assert {"render", "eval", "transfer", "pca", "batch"} <= set(having["--k"])
    assert {"render", "transfer", "batch"} <= set(having["--smooth"])


def test_a_command_declaring_a_shared_option_its_own_way_is_found():
    commands = _commands()
    render = commands["render"]
    action = _action(render, "--crf")
    action.type = float  # batch's --crf was a float, render's an int
    assert _differences(commands) == [
        f"render --crf: {_declaration(action)} != "
        f"(('--crf',), {type(action)}, {int}, 18, None, 'x264 quality, 0-51 (default 18)')"
    ]
    action.type = int
    action.help = "x264 quality"
    assert len(_differences(commands)) == 1


def test_the_meant_differences_are_the_named_declarations():
    commands = _commands()
    for (name, flag), why in MEANT.items():
        assert _action(commands[name], flag) is not None, (name, flag, why)
    choice = argparse.ArgumentParser()
    options.add_align_choice(choice)
    assert _declaration(_action(commands["eval"], "--align")) == _declaration(
        _action(choice, "--align")
    )
    assert _action(commands["eval"], "--align").choices == ("similarity", "none")
    assert _action(commands["pca"], "--method").default == "paper"


def test_settings_of_reads_both_kinds_of_align():
    parser = _commands()
    render = parser["render"].parse_args(["B", "t.json", "-o", "o.mp4", "--no-align"])
    evaluate = parser["eval"].parse_args(["B", "clip.mp4", "--align", "none"])
    assert options.settings_of(render).align is False
    assert options.settings_of(evaluate).align is False
    paper = parser["eval"].parse_args(["B", "clip.mp4", "--paper", "--align", "similarity"])
    assert options.settings_of(paper).align is True  # an option beside --paper wins
    assert options.settings_of(paper).method == "paper"


def test_paper_help_names_only_the_commands_own_flags():
    checked = 0
    for name, command in _commands().items():
        action = _action(command, "--paper")
        if action is None:
            continue
        checked += 1
        flags = set(re.findall(r"--[a-z][a-z-]*", action.help))
        assert flags, name
        assert flags <= set(command._option_string_actions), (name, action.help)
    assert checked == 3  # render, eval, transfer
    helps = {n: _action(c, "--paper").help for n, c in _commands().items() if n in ("eval",)}
    assert "--smooth" not in helps["eval"] and "--align none" in helps["eval"]


def test_build_parser_adds_no_command_itself():
    assert "add_parser(" not in MAIN.read_text(encoding="utf-8")


def test_each_subparser_is_made_by_the_module_named_after_it(monkeypatch):
    made: dict[str, str] = {}
    add_parser = argparse._SubParsersAction.add_parser

    def recording(self, name, **kwargs):
        # The first caller outside the shared options module: the command's own module.
        frame = sys._getframe(1)
        while frame.f_globals["__name__"] == "lipgl.cli.options":
            frame = frame.f_back
        made[name] = frame.f_globals["__name__"]
        return add_parser(self, name, **kwargs)

    monkeypatch.setattr(argparse._SubParsersAction, "add_parser", recording)
    commands = _commands()
    speech = {"cues": "speak", "visemes": "speak"}  # speak.py adds the three speech commands
    assert made == {name: f"lipgl.cli.{speech.get(name, name)}" for name in commands}


#: The hand-written table the derived one replaced: (parameter, flag, is a switch, commands).
OLD_TABLE = (
    ("overwrite", "--overwrite", True, {"bases", "batch"}),
    ("allow_blink", "--allow-blink", True, {"bases"}),
    ("force", "--force", True, {"dub", "eval", "visemes"}),
    ("jobs", "--jobs", False, {"batch"}),
    ("engine", "--engine", False, {"batch"}),
    ("address", "--address", False, {"batch"}),
    ("threads", "--threads", False, {"batch"}),
    ("results", "--results", False, {"batch"}),
    ("outdir", "--outdir", False, {"batch"}),
    ("align", "--align", True, {"render"}),
    ("align", "--align", False, {"eval"}),
    ("transfer_from", "--transfer-from", False, {"render", "transfer"}),
    ("method", "--method", False, {"render", "pca", "eval", "transfer"}),
    ("k", "--k", False, {"render", "pca", "eval", "transfer"}),
    ("origin", "--origin", False, {"pca"}),
    ("power", "--power", False, {"render", "eval", "transfer"}),
    ("transfer", "--transfer", False, {"render", "transfer"}),
    ("smooth", "--smooth", False, {"render", "transfer"}),
    ("at", "--at", False, {"bases"}),
    ("images", "--images", False, {"bases"}),
    ("labels", "--labels", False, {"bases"}),
    ("max_gap", "--max-gap", False, {"track", "bases"}),
    ("max_frames", "--max-frames", False, {"track", "eval"}),
    ("step", "--step", False, {"track"}),
    ("mapping", "--map", False, {"speak", "dub"}),
    ("dat_fps", "--dat-fps", False, {"speak", "dub", "cues"}),
    ("fmt", "--format", False, {"cues"}),
    ("fit_indices", "--fit-points", False, {"eval"}),
    ("exclude_frames", "--exclude-frames", False, {"eval"}),
    ("mouth_pad", "--mouth-pad", False, {"eval"}),
)

_OLD_CASES = [(name, flag, switch, c) for name, flag, switch, cs in OLD_TABLE for c in sorted(cs)]


@pytest.mark.parametrize("name,flag,switch,command", _OLD_CASES, ids=lambda v: str(v))
def test_the_derived_table_has_every_row_of_the_old_one(name, flag, switch, command):
    rows = [row for row in _PARAMETER_FLAGS if row[0] == name and command in row[3]]
    assert [(row[1], row[2]) for row in rows] == [(flag, switch)]


@pytest.mark.parametrize("name,flag,switch,command", _OLD_CASES, ids=lambda v: str(v))
def test_library_parameters_read_as_before(name, flag, switch, command):
    if switch:
        said = {
            f"pass {name}=True": f"pass {flag}",
            f"pass {name}=True ({flag}) to go on": f"pass {flag} to go on",
            f"with {name}=False,": f"with without {flag},",
        }
    else:
        said = {
            f"pass {name}='a b'.": f"pass {flag} a b.",
            f'got {name}="x"': f"got {flag} x",
            f"with {name}=3, not": f"with {flag} 3, not",
            f"pass {name}= (or ridge)": f"pass {flag} (or ridge)",
        }
    for message, expected in said.items():
        assert _cli_terms(message, command) == expected, message
    # a longer name that merely ends in the parameter's stays as it is
    assert _cli_terms(f"x{name}=True", command) == f"x{name}=True"
