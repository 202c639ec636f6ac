"""``lipgl batch``: a manifest's clips on local worker processes or Ray, thin over lipgl.batch.run.

:func:`add_batch_command` adds the command to ``lipgl``'s parser; the command
prints a progress bar over the jobs (done, failed, rate, ETA), then a summary,
and exits with 1 when any job failed (each failure is listed, and every job's
outcome is in the results file).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from lipgl.batch.folder import folder_manifest
from lipgl.batch.jobs import JobResult
from lipgl.batch.manifest import ManifestError
from lipgl.batch.run import ENGINES, BatchSummary, run
from lipgl.cli.options import add_options
from lipgl.cli.progress import Progress
from lipgl.cli.report import add_json_option, json_output, write_report
from lipgl.drive.choose import TRANSFER_MODES
from lipgl.errors import InputError, LipglError

__all__ = ["EXAMPLE", "add_batch_command", "cmd_batch"]

EXAMPLE = "lipgl batch jobs.jsonl -o clips/ --jobs 2"

_DESCRIPTION = """\
render every job of a manifest (JSON Lines, one clip per line), on local worker
processes or a Ray cluster; resumable

Each line: {"bases": "faces/anna", "track": "s1.track.json", "output": "anna/s1.mp4",
"options": {"method": "joint"}} -- paths relative to the manifest's folder, output
relative to OUTDIR, options as render's flags (fps, size, method, k, power, smooth,
align, crf, preset, audio, transfer_from, transfer). Every line is checked before anything
runs. Clips whose output exists are skipped (rerun to resume); each job's outcome
is appended to OUTDIR/results.jsonl. The render flags below apply to every line
that does not set its own.

Python: lipgl.batch.run(manifest, outdir, jobs=N, engine="local")"""


def add_batch_command(
    sub: argparse._SubParsersAction, parents: Sequence[argparse.ArgumentParser] = ()
) -> argparse.ArgumentParser:
    """Add ``batch`` to ``lipgl``'s subcommands; returns its parser.

    Parameters
    ----------
    sub : the ``add_subparsers()`` object of ``lipgl``'s parser
    parents : parsers whose options the command shares (``--quiet``, ``--debug``)
    """
    p = sub.add_parser(
        "batch",
        parents=list(parents),
        help="render a manifest of clips on local workers or a Ray cluster (resumable)",
        description=_DESCRIPTION,
        epilog=f"example:\n  {EXAMPLE}\n  lipgl batch --from tracks/ --bases faces/anna -o clips/"
        "\n  lipgl batch jobs.jsonl -o clips/ --engine ray --address ray://head:10001",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("manifest", nargs="?", help="JSON Lines file, one job per line")
    p.add_argument(
        "--from",
        dest="from_folder",
        metavar="DIR",
        help="instead of a manifest: every STEM.track.json of DIR on --bases, to STEM.mp4 "
        "(the manifest is written to OUTDIR/manifest.jsonl)",
    )
    p.add_argument("--bases", metavar="BASESET", help="the base set of --from's tracks")
    p.add_argument("-o", "--outdir", required=True, help="folder the outputs are written to")
    p.add_argument(
        "--jobs",
        "-j",
        type=int,
        metavar="N",
        help="worker processes or Ray actors (default: the CPUs of this machine or cluster)",
    )
    p.add_argument("--engine", choices=ENGINES, default="local", help="default local")
    p.add_argument(
        "--address", help="Ray cluster to run on (with --engine ray), e.g. ray://head:10001"
    )
    p.add_argument(
        "--threads",
        type=int,
        metavar="N",
        help="llvmpipe threads per worker, LP_NUM_THREADS (default: $LP_NUM_THREADS, else "
        "the CPUs divided among the workers; 1 on a cluster)",
    )
    p.add_argument("--results", help="results file to append to (default OUTDIR/results.jsonl)")
    p.add_argument("--overwrite", action="store_true", help="render finished clips again")
    add_options(p, "--backend")
    g = p.add_argument_group("render options for every line that does not set its own")
    add_options(g, "--k", "--method", "--fps", "--size")
    g.add_argument("--audio", help="sound file to mux into every clip")
    g.add_argument("--transfer-from", metavar="BASESET", help="experiment B: the tracks' person")
    g.add_argument("--transfer", choices=TRANSFER_MODES, help="as lipgl render's --transfer")
    add_options(g, "--power", "--smooth", "--align", "--crf", "--preset")
    add_json_option(p, "the summary (done, failed, skipped, rate, failures)")
    p.set_defaults(func=cmd_batch)
    return p


_OPTION_FLAGS = (
    "k",
    "method",
    "fps",
    "size",
    "audio",
    "transfer_from",
    "transfer",
    "power",
    "smooth",
    "align",
    "crf",
    "preset",
)


class _JobBar(Progress):
    """The progress bar over jobs: clips done and failed, clips per second, ETA."""

    failed = 0

    unit = "clips"

    def speed(self, rate: float | None) -> str:
        return f"{rate:.2f} clips/s" if rate else "--- clips/s"

    def note(self) -> str:
        return f" ({self.failed} failed)" if self.failed else ""


def _summary_line(s: BatchSummary) -> str:
    ran = s.done + s.failed
    rate = f", {ran / s.seconds:.2f} clips/s" if ran and s.seconds > 0 else ""
    where = f" on {s.workers} {s.engine} worker{'s' if s.workers != 1 else ''}" if ran else ""
    threads = f" ({s.threads} llvmpipe thread{'s' if s.threads != 1 else ''} each)" if ran else ""
    return (
        f"{s.done} done, {s.failed} failed, {s.skipped} skipped (already there) of {s.total} "
        f"jobs in {s.seconds:.1f} s{rate}{where}{threads}; results in {s.results}"
    )


def _summary_doc(s: BatchSummary) -> dict:
    """``--json``: the summary line's figures, and every failure."""
    doc = {k: getattr(s, k) for k in ("total", "done", "failed", "skipped", "frames")}
    doc |= {"seconds": s.seconds, "engine": s.engine, "workers": s.workers}
    doc |= {"threads": s.threads, "results": str(s.results)}
    doc["failures"] = [{"id": f.id, "line": f.line, "error": f.error} for f in s.failures]
    return doc


def _manifest_of(args: argparse.Namespace) -> str:
    """The manifest to run: the one given, or the one written for --from's tracks."""
    if (args.manifest is None) == (args.from_folder is None):
        raise InputError("give a manifest, or --from DIR --bases BASESET (not both)")
    if args.from_folder is None:
        if args.bases is not None:
            raise InputError("--bases goes with --from (a manifest names its bases per line)")
        return args.manifest
    if args.bases is None:
        raise InputError("--from DIR needs --bases BASESET: the base set its tracks are drawn on")
    return str(folder_manifest(args.from_folder, args.bases, args.outdir))


def cmd_batch(args: argparse.Namespace) -> None:
    """Run ``lipgl batch``; raises LipglError (exit code 1) when a job failed."""
    quiet = getattr(args, "quiet", False)
    options = {name: getattr(args, name) for name in _OPTION_FLAGS}
    options = {name: value for name, value in options.items() if value is not None}
    if "size" in options:
        options["size"] = list(options["size"])
    bar: _JobBar | None = None
    counts = {"done": 0, "failed": 0, "skipped": 0}
    notes: dict[str, None] = {}

    def started(workers: int, threads: int, pending: int) -> None:
        nonlocal bar
        bar = _JobBar(pending, label="batch", enabled=not quiet)

    def finished(result: JobResult) -> None:
        counts[result.status] += 1
        notes.update(dict.fromkeys(result.warnings))
        if result.status == "skipped" or bar is None:
            return
        bar.failed = counts["failed"]
        bar(counts["done"] + counts["failed"])

    manifest = _manifest_of(args)
    report = json_output(args, [manifest], [args.outdir], [args.results])
    try:
        summary = run(
            manifest,
            args.outdir,
            jobs=args.jobs,
            engine=args.engine,
            address=args.address,
            threads=args.threads,
            options=options,
            results=args.results,
            overwrite=args.overwrite,
            backend=args.backend,
            on_result=finished,
            on_start=started,
        )
    except ManifestError as exc:
        for problem in exc.problems:
            print(f"lipgl batch: {exc.path}: {problem}", file=sys.stderr)
        count = len(exc.problems)
        raise LipglError(
            f"{exc.path}: {count} problem{'s' if count != 1 else ''} (listed above); "
            "nothing was run"
        ) from None
    except BaseException as exc:
        if isinstance(exc, Exception):
            raise
        # Ctrl-C, or SIGTERM (lipgl's main raises it as a BaseException): the engine
        # has stopped the workers; say how to carry on.
        if bar is not None:
            bar.close()
        print(
            f"lipgl batch: interrupted after {counts['done']} done and {counts['failed']} "
            "failed; running clips were stopped (none half-written); run the same command "
            "again to carry on",
            file=sys.stderr,
        )
        raise
    finally:
        if bar is not None:
            bar.close()
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if not quiet:
        print(_summary_line(summary))
    write_report(report, _summary_doc(summary), args)
    for failure in summary.failures[:10]:
        print(
            f"failed: {failure.id} (line {failure.line}): {failure.error}",
            file=sys.stderr,
        )
    if len(summary.failures) > 10:
        print(f"failed: ... and {len(summary.failures) - 10} more", file=sys.stderr)
    if summary.failed:
        raise LipglError(
            f"{summary.failed} of {summary.total} jobs failed (see {summary.results}); run the "
            "same command again to retry them (finished clips are skipped)"
        )
