"""Do fuzzed cue files, viseme maps, visemes.json and manifests end in anything but a lipgl error?

From the repository root (the nightly size, two to three minutes here):

    .venv/bin/python experiments/fuzz_readers.py --cases 5000 --seed 27

Runs ``tests/test_fuzz_readers.py``'s cases (valid files from lipgl's own
writers, mutated: JSON trees, hostile numbers, dropped and doubled lines, NUL,
BOM, CRLF, bytes that are no UTF-8, XML entity bombs and deep nesting) through
each reader, ``--cases`` per reader, and counts the outcomes: read (``ok``),
refused with a lipgl error (``lipgl error``), or anything else (``other``: a bug,
counted by exception and place; the first ``--show`` tracebacks are printed).
Exits 1 when any case is ``other``. ``--reader`` picks some of the readers (cues,
map, visemes, manifest). To fuzz another commit's lipgl with the same cases:

    git archive COMMIT lipgl | tar -x -C /tmp/old
    PYTHONPATH=/tmp/old .venv/bin/python experiments/fuzz_readers.py

Measured (2026-12-20, the 2-core machine, ``--cases 5000 --seed 27``), after the
#27 fixes of the readers:

    cues      5000 cases: 768 ok, 4232 lipgl error, 0 other
    map       5000 cases: 791 ok, 4209 lipgl error, 0 other
    visemes   5000 cases: 626 ok, 4374 lipgl error, 0 other
    manifest  5000 cases: 507 ok, 4493 lipgl error, 0 other
    20000 cases in 146 s: 0 other

(The ok counts move by a few from run to run of one seed: Hypothesis adapts its
generation. ``--seed 1``: 0 other too.) With the speech and footage lines added to
the manifest's files (text, audio + transcript, cues, footage jobs and their
options), ``--reader manifest``: 5000 cases, 358 ok, 4642 lipgl error, 0 other
(29 s). The same cases on the readers before the fixes
(516f905): 1418 other. Cues 77: OverflowError of a JSON time of 400 digits,
ValueError of a .dat frame of 5000 digits. Map 484: a weight of 400 digits
accepted, which ``float()`` in the keyframes overflows (or NaN, Infinity),
RecursionError of deep nesting, ValueError of a number of 5000 digits. Visemes
852: OverflowError of a coordinate of 400 digits, RecursionError. Manifest 5:
ValueError of a ``size`` string of 5000 digits.
"""

from __future__ import annotations

import argparse
import collections
import importlib.util
import sys
import tempfile
import time
import traceback
from pathlib import Path

from hypothesis import HealthCheck, Phase, given, seed, settings

from lipgl.errors import LipglError

REPO = Path(__file__).resolve().parent.parent


def _cases_module():
    path = REPO / "tests" / "test_fuzz_readers.py"
    spec = importlib.util.spec_from_file_location("test_fuzz_readers", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def fuzz(reader, cases: int, seed_value: int, show: int) -> collections.Counter:
    """Run ``cases`` of ``reader`` and count them; print the first ``show`` others."""
    counts: collections.Counter = collections.Counter()
    kinds: collections.Counter = collections.Counter()

    @settings(
        max_examples=cases,
        deadline=None,
        database=None,
        phases=[Phase.generate],  # nothing fails the test, so nothing to shrink
        suppress_health_check=list(HealthCheck),
    )
    @seed(seed_value)
    @given(case=reader.cases)
    def one(case) -> None:
        try:
            reader.read(case)
        except LipglError:
            counts["lipgl error"] += 1
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # MemoryError, RecursionError ... : the bugs counted
            counts["other"] += 1
            where = traceback.extract_tb(exc.__traceback__)[-1]
            kinds[f"{type(exc).__name__} at {Path(where.filename).name}:{where.lineno}"] += 1
            if counts["other"] <= show:
                print(f"--- {reader.name}: other #{counts['other']}: {type(exc).__name__}")
                print("".join(traceback.format_exception(exc))[-3000:])
        else:
            counts["ok"] += 1

    one()
    for kind, count in kinds.most_common():
        print(f"  {reader.name}: {count} x {kind}")
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=5000, help="cases per reader (5000)")
    parser.add_argument("--seed", type=int, default=27, help="the cases' seed (27)")
    parser.add_argument("--show", type=int, default=3, help="tracebacks printed per reader (3)")
    parser.add_argument("--reader", action="append", choices=["cues", "map", "visemes", "manifest"])
    args = parser.parse_args(argv)
    module = _cases_module()
    others = total = 0
    began = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="lipgl-fuzz-") as folder:
        readers = module.make_readers(Path(folder))
        for name in args.reader or list(readers):
            counts = fuzz(readers[name], args.cases, args.seed, args.show)
            done = sum(counts.values())
            print(
                f"{name:9s} {done} cases: {counts['ok']} ok, {counts['lipgl error']} lipgl "
                f"error, {counts['other']} other",
                flush=True,
            )
            others += counts["other"]
            total += done
    print(f"{total} cases in {time.monotonic() - began:.0f} s: {others} other")
    return 1 if others else 0


if __name__ == "__main__":
    sys.exit(main())
