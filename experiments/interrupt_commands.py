"""Interrupt render, speak, dub, bases and batch in their first seconds: what is left?

From the repository root:

    .venv/bin/python experiments/interrupt_commands.py --runs 120 --out docs/interruptions.md

Each run starts one ``lipgl`` command (the console script, as a user's shell would)
on inputs long enough that it is still working after 5 s, waits until lipgl's own
signal handlers are in place (the program's first step; before it runs only the
interpreter's start-up, which no program controls), then sends SIGINT or SIGTERM
(alternately) at a uniformly random moment of the next ``--within`` seconds: during
the imports, the set-up, the GL context, the first frames. Commands take turns.

A run passes when the command exits 130 (SIGINT) or 143 (SIGTERM), stderr ends with
"lipgl: interrupted" / "lipgl: terminated" and holds no traceback and no line but
lipgl's (batch says first how to carry on, on one line of its own), and nothing is
damaged: each output is its old version (every output exists before the run) or a
whole new one, no hidden ``.partial`` file is left, the base set loads, and the batch
results file holds only whole JSON lines. ``dub`` and ``bases`` need the shared GRID
clip (``LIPGL_DATA``, default ../shared/data) and lipgl[track]; without them they
are left out and the page says so. ``--commands`` picks some (the CI test runs a
few runs of the quick ones).
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from lipgl.demo import demo_dir  # noqa: E402
from lipgl.model.baseset import BaseSet  # noqa: E402
from lipgl.video import probe  # noqa: E402

CLIP = "grid/id2_vcd_swwp2s.mpg"
WORDS = {signal.SIGINT: (130, "lipgl: interrupted"), signal.SIGTERM: (143, "lipgl: terminated")}


@dataclass(frozen=True)
class Command:
    """One command to interrupt: its arguments and the outputs it may touch."""

    name: str
    args: list[str]
    videos: list[Path]  # each must be its old bytes or a whole video
    folder: Path | None = None  # a base set that must load
    results: Path | None = None  # JSON Lines that must hold whole lines only


def _data() -> Path:
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def _long_track(work: Path) -> Path:
    data = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"] * 8  # ~400 frames: seconds of work here
    path = work / "long.track.json"
    path.write_text(json.dumps(data))
    return path


def _cues(work: Path, seconds: float = 30.0) -> Path:
    shapes = "ABCDEFGHX"
    step = 0.12
    rows = [f"{i * step:.2f}\t{shapes[i % len(shapes)]}" for i in range(int(seconds / step))]
    path = work / "long.tsv"
    path.write_text("\n".join(rows) + "\n")
    return path


def _lipgl(*args: str) -> list[str]:
    return [str(Path(sys.executable).with_name("lipgl")), *args, "-q"]


def _prepare(work: Path, names: list[str]) -> tuple[list[Command], list[str]]:
    """The commands, their inputs made and every output's old version in place."""
    track, cues = _long_track(work), _cues(work)
    face = str(demo_dir() / "face_a")
    fast = ["--preset", "ultrafast"]
    commands, left_out = [], []
    if "render" in names:
        out = work / "render.mp4"
        commands.append(
            Command("render", _lipgl("render", face, str(track), "-o", str(out), *fast), [out])
        )
    if "speak" in names:
        out = work / "speak.mp4"
        commands.append(
            Command(
                "speak", _lipgl("speak", face, "--cues", str(cues), "-o", str(out), *fast), [out]
            )
        )
    if "batch" in names:
        outdir = work / "batch"
        manifest = work / "m.jsonl"
        lines = [
            {
                "bases": face,
                "track": str(track),
                "output": f"c{i}.mp4",
                "options": {"preset": "ultrafast"},
            }
            for i in range(3)
        ]
        manifest.write_text("".join(json.dumps(line) + "\n" for line in lines))
        args = _lipgl("batch", str(manifest), "-o", str(outdir), "--jobs", "2", "--overwrite")
        videos = [outdir / f"c{i}.mp4" for i in range(3)]
        commands.append(Command("batch", args, videos, results=outdir / "results.jsonl"))
    clip = _data() / CLIP
    wants_clip = [n for n in ("dub", "bases") if n in names]
    if wants_clip and not clip.is_file():
        left_out += [
            f"{n}: the shared clip {CLIP} is not at {_data()} (set LIPGL_DATA)" for n in wants_clip
        ]
        wants_clip = []
    bases = work / "bases"
    if wants_clip:
        made = subprocess.run(
            _lipgl("bases", str(clip), "-o", str(bases)), capture_output=True, text=True
        )
        if made.returncode != 0:
            left_out += [f"{n}: lipgl bases failed: {made.stderr.strip()}" for n in wants_clip]
            wants_clip = []
    if "dub" in wants_clip:
        out = work / "dub.mp4"
        args = _lipgl(
            "dub", str(clip), "--bases", str(bases), "--cues", str(cues), "-o", str(out), *fast
        )
        commands.append(Command("dub", args, [out]))
    if "bases" in wants_clip:
        again = work / "bases2"
        subprocess.run(
            _lipgl("bases", str(clip), "-o", str(again)), check=True, capture_output=True
        )
        args = _lipgl("bases", str(clip), "-o", str(again), "--overwrite")
        commands.append(Command("bases", args, [], folder=again))
    for command in commands:  # every output's old version: one whole run each
        if command.videos:
            done = subprocess.run(command.args, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"{command.name} failed uninterrupted: {done.stderr}")
    return commands, left_out


def _snapshot(command: Command) -> dict[Path, bytes]:
    files = [*command.videos]
    if command.folder is not None:
        files += sorted(p for p in command.folder.iterdir() if p.is_file())
    return {p: p.read_bytes() for p in files if p.is_file()}


def _damage(command: Command, before: dict[Path, bytes], frames: dict[Path, int]) -> list[str]:
    """What the interrupted run left that is neither old nor whole."""
    problems = []
    for video in command.videos:
        if not video.is_file():
            problems.append(f"{video.name} is gone")
        elif video.read_bytes() != before.get(video):
            info = probe(video)
            if info.get("frames") != frames[video]:
                problems.append(f"{video.name}: a new video of {info.get('frames')} frames")
    if command.folder is not None:
        try:
            BaseSet.load(command.folder)
        except Exception as exc:  # any failure to load is damage
            problems.append(f"the base set does not load: {exc}")
    if command.results is not None and command.results.is_file():
        for number, line in enumerate(command.results.read_text().splitlines(), 1):
            try:
                json.loads(line)
            except ValueError:
                problems.append(f"results line {number} is not whole JSON")
    roots = {v.parent for v in command.videos} | (
        {command.folder.parent} if command.folder else set()
    )
    for root in roots:
        problems += [f"left {p.name}" for p in root.rglob("*") if ".partial-" in p.name]
    return problems


def _wait_for_handler(pid: int, sig: int, limit: float = 30.0) -> float:
    """Wait until ``pid`` catches ``sig`` (its /proc status's SigCgt mask); the time waited."""
    bit = 1 << (int(sig) - 1)
    start = time.monotonic()
    while time.monotonic() - start < limit:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except FileNotFoundError:
            break
        caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
        if int(caught.split()[1], 16) & bit:
            return time.monotonic() - start
        time.sleep(0.002)
    raise RuntimeError(f"process {pid} never caught signal {sig}")


def _page(rows: list[dict], left_out: list[str], argv: list[str], within: float) -> str:
    by = collections.defaultdict(list)
    for row in rows:
        by[row["command"]].append(row)
    lines = [
        "# Interrupted in the first seconds",
        "",
        f"Measured by `.venv/bin/python experiments/interrupt_commands.py {' '.join(argv)}` "
        f"({time.strftime('%Y-%m-%d')}, this machine: {os.cpu_count()} cores, llvmpipe). Each "
        f"run sends SIGINT or SIGTERM at a random moment of the {within:g} s after lipgl's "
        "handlers are in place; a run passes with exit 130/143, no traceback, lipgl's one "
        "line on stderr (batch adds one saying how to carry on) and no damaged or "
        "half-written output (see the script's docstring).",
        "",
        "| command | runs | passed | exit 130 | exit 143 | finished first (0) | failed |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, group in by.items():
        codes = collections.Counter(row["code"] for row in group)
        passed = sum(row["ok"] for row in group)
        lines.append(
            f"| {name} | {len(group)} | {passed} | {codes[130]} | {codes[143]} | {codes[0]} | "
            f"{len(group) - passed} |"
        )
    total = sum(row["ok"] for row in rows)
    lines += ["", f"All commands: {total} of {len(rows)} runs passed."]
    failures = [row for row in rows if not row["ok"]]
    if failures:
        lines += ["", "Failures:", ""]
        lines += [
            f"- run {r['run']} ({r['command']}, {r['signal']} at {r['delay']:.2f} s): {r['why']}"
            for r in failures
        ]
    if left_out:
        lines += ["", "Left out:", ""] + [f"- {why}" for why in left_out]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=120)
    parser.add_argument("--within", type=float, default=5.0, help="seconds after the handlers")
    parser.add_argument("--commands", default="render,speak,dub,bases,batch")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, help="write the page (markdown) here")
    args = parser.parse_args(argv)
    names = args.commands.split(",")
    rng = random.Random(args.seed)
    rows = []
    with tempfile.TemporaryDirectory(prefix="lipgl-interrupt-") as tmp:
        commands, left_out = _prepare(Path(tmp), names)
        frames = {v: probe(v)["frames"] for c in commands for v in c.videos}
        for run in range(args.runs):
            command = commands[run % len(commands)]
            sig = (signal.SIGINT, signal.SIGTERM)[(run // len(commands)) % 2]
            code, said = WORDS[sig]
            before = _snapshot(command)
            child = subprocess.Popen(
                command.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
            )
            _wait_for_handler(child.pid, signal.SIGTERM)
            delay = rng.uniform(0.0, args.within)
            time.sleep(delay)
            child.send_signal(sig)
            _, err = child.communicate(timeout=120)
            why = []
            if child.returncode not in (code, 0):
                why.append(f"exit {child.returncode}")
            lines = err.splitlines()
            odd = [line for line in lines if not line.startswith("lipgl")]
            if "Traceback" in err or odd or (child.returncode == code and lines[-1:] != [said]):
                why.append(f"stderr {err[-300:]!r}")
            why += _damage(command, before, frames)
            rows.append(
                {
                    "run": run,
                    "command": command.name,
                    "signal": sig.name,
                    "delay": delay,
                    "code": child.returncode,
                    "ok": not why,
                    "why": "; ".join(why),
                }
            )
            print(
                f"run {run} {command.name} {sig.name} {delay:.2f} s: exit {child.returncode}"
                + (f" FAILED {'; '.join(why)}" if why else ""),
                flush=True,
            )
    page = _page(rows, left_out, sys.argv[1:] if argv is None else argv, args.within)
    if args.out:
        args.out.write_text(page)
    print(page)
    return 0 if all(row["ok"] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
