"""Mutation testing of lipgl's core modules, one part at a time (mutmut 3).

    .venv/bin/python tools/mutation.py --list            # the parts and their tests
    .venv/bin/python tools/mutation.py cues              # run one part (minutes to an hour here)
    .venv/bin/python tools/mutation.py cues --survivors  # the diffs of its surviving mutants
    .venv/bin/python tools/mutation.py --page docs/mutation.md   # the score page from the runs kept

Each part mutates a few modules and runs only the fast tests that cover them: mutmut
reads its settings from the ``pyproject.toml`` of the folder it runs in, so every part
gets a folder of its own under ``build/mutation/PART`` (links to the tree, a generated
``pyproject.toml``) and mutmut's ``mutants/`` copy lives there, never in the tree.
After a run the part's verdicts are saved as ``build/mutation/PART.json``.

A mutant is *killed* when a test fails (or runs out of CPU time, mutmut's "timeout", or
the test process dies, its "segfault" and "suspicious") with it in place; every
survivor is triaged in ``tools/mutation_triage/PART.toml``: either
``equivalent`` (no input can tell it from the original: the reason says why) or a
``gap`` closed by the test named. The page's score is killed / (mutants - equivalent).
Needs the ``mutation`` extra (``pip install -e ".[mutation]"``): a developer's tool, not CI's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "build" / "mutation"
TRIAGE = ROOT / "tools" / "mutation_triage"
STATUS = TRIAGE / "STATUS.md"  # what the runs behind the page did and did not cover
MUTMUT = Path(sys.executable).with_name("mutmut")


@dataclass(frozen=True)
class Part:
    """One scoped mutation run: the modules mutated and the tests that judge them."""

    name: str
    modules: tuple[str, ...]
    tests: tuple[str, ...]


# The real-clip tests track whole clips with mediapipe (tens of seconds each, per mutant);
# the parts whose modules the fast tests cover leave them out.
FAST = ("-m", "not realdata")

PARTS = {
    p.name: p
    for p in (
        Part("cues", ("lipgl/speech/cues.py",), ("tests/test_cues.py", "tests/test_speech.py")),
        Part("align", ("lipgl/speech/align.py",), ("tests/test_speech.py", "tests/test_align.py")),
        Part("io", ("lipgl/_io.py",), ("tests/test_io.py", "tests/test_outputs.py")),
        Part(
            "video",
            ("lipgl/video/write.py",),
            ("tests/test_video_writer.py", "tests/test_video.py", *FAST),
        ),
        Part(
            "batch",
            ("lipgl/batch/*",),
            (
                "tests/test_batch_manifest.py",
                "tests/test_batch.py",
                # the engines and JobRunner in this process (stand-in processes, Ray)
                "tests/test_batch_engines.py",
                *FAST,
                # a CLI run in a child process, which judges no mutant; under mutmut's
                # stats run it finished before its Ctrl-C arrived
                "--deselect=tests/test_batch.py::test_ctrl_c_stops_cleanly_and_the_rerun_carries_on",
                # the README's block, run by the CLI too (and README.md is not in mutants/)
                "--deselect=tests/test_batch.py::test_the_readme_batch_block_runs_as_written",
            ),
        ),
        Part(
            "shape",
            ("lipgl/model/shape.py", "lipgl/model/fit.py", "lipgl/model/blend.py"),
            (
                "tests/test_shape.py",
                "tests/test_fit_model.py",
                "tests/test_oracles.py",
                "tests/test_drive.py",
                # the whole demo, rendered and encoded: slow, and a count of the loop's calls
                "--deselect=tests/test_drive.py::test_the_demo_fits_its_track_once",
            ),
        ),
        Part("mesh", ("lipgl/model/mesh.py",), ("tests/test_mesh.py",)),
        Part(
            "model-files",
            (
                "lipgl/model/baseset.py",
                "lipgl/model/track.py",
                "lipgl/model/images.py",
                "lipgl/model/pointfiles.py",
                "lipgl/model/basechecks.py",
                "lipgl/model/provenance.py",
            ),
            (
                "tests/test_baseset.py",
                "tests/test_track.py",
                "tests/test_images.py",
                "tests/test_provenance.py",
                *FAST,
            ),
        ),
        Part(
            "gl",
            ("lipgl/gl/*",),
            (
                "tests/test_render.py",
                "tests/test_region.py",
                "tests/test_readback.py",
                "tests/test_threads.py",
                *FAST,
            ),
        ),
    )
}


# What mutmut calls a mutant the tests caught: a failing test, a test run out of CPU
# time, or a test process the mutant killed: "segfault" (SIGSEGV, SIGKILL) or
# "suspicious", mutmut's name for any other exit code (an abort, a read past a buffer).
KILLED = ("killed", "timeout", "segfault", "suspicious")


def _toml_list(items) -> str:
    return "[" + ", ".join(json.dumps(str(i)) for i in items) + "]"


def prepare(part: Part) -> Path:
    """The part's folder: links to the tree and mutmut's settings for this part."""
    folder = WORK / part.name
    folder.mkdir(parents=True, exist_ok=True)
    # mutmut copies tests/ into mutants/: the tests' ../shared/data is then this folder's.
    links = {name: ROOT / name for name in ("lipgl", "tests", "shaders", "assets")}
    links["shared"] = ROOT.parent / "shared"
    for name, target in links.items():
        link = folder / name
        if not link.is_symlink() and target.exists():
            link.symlink_to(target)
    tests = [t for t in part.tests if not t.endswith(".py") or (ROOT / t).is_file()]
    # -x: one failing test kills the mutant; a fixed hypothesis seed: the same verdicts
    # on every run, so a triage entry cannot flip between runs.
    settings = f"""[tool.mutmut]
source_paths = ["lipgl/"]
only_mutate = {_toml_list(part.modules)}
also_copy = ["shaders/", "assets/"]
pytest_add_cli_args_test_selection = {_toml_list(tests)}
pytest_add_cli_args = ["-x", "-q", "-p", "no:cacheprovider", "--hypothesis-seed=0"]
# Forked straight from the stats run, a worker inherits a process that made GL contexts
# and other threads' locks: some hung on a futex for good. A fork server has run none.
process_isolation = "forkserver"

[tool.pytest.ini_options]
testpaths = ["tests"]
"""
    (folder / "pyproject.toml").write_text(settings, encoding="utf-8")
    return folder


def run(part: Part, max_children: int | None) -> dict[str, str]:
    """Run mutmut on one part; save its verdicts.

    A second run of a part reruns only what mutmut reset: the mutants of changed source,
    and those covered by a changed test file (after new tests, just run the part again).
    """
    folder = prepare(part)
    cmd = [str(MUTMUT), "run"]
    if max_children:
        cmd += ["--max-children", str(max_children)]
    # mutmut sees which tests reach a function in its own process only: a test that runs
    # the CLI as a child process imports the unmutated tree and judges no mutant.
    # One BLAS thread: numpy's OpenBLAS pool, started at import in the fork server, left
    # video workers waiting on a futex forever (mutmut then called them "timeout", killed).
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    subprocess.run(cmd, cwd=folder, env=env, check=True)
    verdicts = results(part)
    (WORK / f"{part.name}.json").write_text(json.dumps(verdicts, indent=1), encoding="utf-8")
    return verdicts


def results(part: Part) -> dict[str, str]:
    """mutmut's verdict for every mutant of the part's last run."""
    out = subprocess.run(
        [str(MUTMUT), "results", "--all", "true"],
        cwd=WORK / part.name,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    verdicts = {}
    for line in out.splitlines():
        name, _, status = line.strip().partition(": ")
        if name and status:
            verdicts[name] = status
    return verdicts


def load_triage() -> dict[str, dict]:
    """Every part's triage entries, by mutant name."""
    entries: dict[str, dict] = {}
    for path in sorted(TRIAGE.glob("*.toml")):
        entries.update(tomllib.loads(path.read_text(encoding="utf-8")))
    return entries


def score(verdicts: dict[str, str], triage: dict[str, dict]) -> dict[str, int]:
    """Counts for one part: killed, equivalent, gaps, untriaged, and unchecked.

    *unchecked* are the mutants an interrupted run never reached: neither killed nor
    survived, they are left out of the score and shown beside it.
    """
    keys = ("mutants", "killed", "equivalent", "gap", "untriaged", "unchecked")
    counts = dict.fromkeys(keys, 0)
    for name, status in verdicts.items():
        counts["mutants"] += 1
        if status in KILLED:
            counts["killed"] += 1
        elif status == "not checked":
            counts["unchecked"] += 1
        else:
            kind = triage.get(name, {}).get("kind")
            counts[kind if kind in ("equivalent", "gap") else "untriaged"] += 1
    return counts


def _survived(status: str) -> bool:
    return status not in (*KILLED, "not checked")


def page(path: Path) -> None:
    """Write the score page from the saved runs and the triage file."""
    triage = load_triage()
    rows, notes = [], []
    for part in PARTS.values():
        saved = WORK / f"{part.name}.json"
        if not saved.is_file():
            rows.append(f"| {part.name} | {', '.join(part.modules)} | not run | | | | | |")
            continue
        verdicts = json.loads(saved.read_text(encoding="utf-8"))
        c = score(verdicts, triage)
        judged = c["mutants"] - c["equivalent"] - c["unchecked"]
        pct = 100.0 * c["killed"] / judged if judged else 100.0
        rows.append(
            f"| {part.name} | {', '.join(part.modules)} | {c['mutants']} | {c['killed']} | "
            f"{c['equivalent']} | {c['gap'] + c['untriaged']} | {c['unchecked']} | "
            f"{pct:.1f} % |"
        )
        for name in sorted(n for n, s in verdicts.items() if _survived(s)):
            entry = triage.get(name, {"kind": "untriaged", "why": ""})
            detail = entry.get("why") or entry.get("test", "")
            notes.append(f"| `{name}` | {entry['kind']} | {detail} |")
    text = [
        "# Mutation testing",
        "",
        "Written by `.venv/bin/python tools/mutation.py --page docs/mutation.md` from the runs",
        "`tools/mutation.py PART` saved (mutmut 3; each part's mutants judged by the tests named",
        "in the script). Score = killed / (mutants − equivalent − unchecked); a mutant that",
        "exhausts its CPU time (mutmut's *timeout*) or kills the test process (*segfault*,",
        "*suspicious*) counts as killed; *unchecked* ones were",
        "not reached by an interrupted run (`--save PART` keeps such a run's verdicts).",
        "",
        "| part | modules | mutants | killed | equivalent | not killed | unchecked | score |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        *([STATUS.read_text(encoding="utf-8").rstrip(), ""] if STATUS.is_file() else []),
        "## Mutants that survived",
        "",
        "*equivalent*: no input tells it from the original (why). *gap*: a real hole (the",
        "test that closes it, or that none does yet).",
        "",
        "| mutant | kind | why / test |",
        "|---|---|---|",
        *notes,
        "",
    ]
    path.write_text("\n".join(text), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("part", nargs="?", choices=sorted(PARTS), help="the part to run")
    ap.add_argument("--list", action="store_true", help="list the parts and their tests")
    ap.add_argument("--survivors", action="store_true", help="show the part's untriaged diffs")
    ap.add_argument("--page", type=Path, help="write the score page here")
    ap.add_argument(
        "--save", action="store_true", help="save the part's verdicts so far (an interrupted run)"
    )
    ap.add_argument("--max-children", type=int, help="mutmut's parallel workers")
    args = ap.parse_args(argv)
    if args.list:
        for p in PARTS.values():
            print(f"{p.name:12} {' '.join(p.modules)}\n{'':12} tests: {' '.join(p.tests)}")
        return 0
    if args.part and args.survivors:
        triage = load_triage()
        for name, status in results(PARTS[args.part]).items():
            if _survived(status) and name not in triage:
                subprocess.run([str(MUTMUT), "show", name], cwd=WORK / args.part, check=False)
        return 0
    if args.part and args.save:
        verdicts = results(PARTS[args.part])
        (WORK / f"{args.part}.json").write_text(json.dumps(verdicts, indent=1), encoding="utf-8")
        print(f"{args.part}: {score(verdicts, load_triage())}")
    elif args.part:
        counts = score(run(PARTS[args.part], args.max_children), load_triage())
        print(f"{args.part}: {counts}")
    if args.page:
        page(args.page)
        print(f"wrote {args.page}")
    if not (args.part or args.page):
        ap.error("name a part, --list or --page")
    return 0


if __name__ == "__main__":
    sys.exit(main())
