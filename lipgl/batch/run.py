"""``lipgl.batch.run``: a manifest's jobs on local worker processes or on Ray, resumably.

The manifest is read and checked whole first (:func:`~lipgl.batch.manifest.load_manifest`);
then every job whose output already exists is skipped (outputs are written
atomically, so an existing one is a finished one), and the others run on the
engine. Every job's outcome is appended to the results file (JSON Lines) the
moment it is known, so a run that is interrupted, or a machine that dies,
loses only the jobs that were running; the next run with the same arguments
carries on.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lipgl._io import check_output
from lipgl.batch.jobs import JobResult
from lipgl.batch.local import run_local
from lipgl.batch.manifest import Job, ManifestError, Options, Problem, load_manifest
from lipgl.batch.ray_engine import run_ray
from lipgl.errors import InputError

__all__ = ["ENGINES", "BatchSummary", "default_threads", "run", "usable_cpus"]

#: The engines :func:`run` knows.
ENGINES = ("local", "ray")


@dataclass(frozen=True)
class BatchSummary:
    """What a :func:`run` did.

    Attributes
    ----------
    total, done, failed, skipped : int
        Jobs in the manifest, and how each ended.
    seconds : float
        Wall time of the run (manifest check, engine start-up and shut-down included).
    startup_seconds : float or None
        Time until every worker was up (None when nothing had to run).
    running_seconds : float or None
        From every worker up to the last job's end: the rate without start-up and
        shut-down is ``(done + failed) / running_seconds``.
    frames : int
        Frames written by the jobs done.
    engine : str
    workers, threads : int
        Worker processes or actors, and ``LP_NUM_THREADS`` of each (0 when nothing ran).
    results : Path
        The results file.
    failures : tuple of JobResult
        The failed jobs, in the order they finished.
    """

    total: int
    done: int
    failed: int
    skipped: int
    seconds: float
    startup_seconds: float | None
    running_seconds: float | None
    frames: int
    engine: str
    workers: int
    threads: int
    results: Path
    failures: tuple[JobResult, ...]

    @property
    def ok(self) -> bool:
        """True when no job failed."""
        return self.failed == 0


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask, else the machine's count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def default_threads(workers: int, cores: int | None = None) -> int:
    """llvmpipe threads per worker: ``LP_NUM_THREADS`` if set, else the cores shared out.

    ``max(1, cores // workers)``: N workers each with one thread per core would run
    N times as many rasteriser threads as there are cores.
    """
    text = os.environ.get("LP_NUM_THREADS", "").strip()
    if text.isdecimal() and int(text) > 0:  # isdigit() passes "²", which int() refuses
        return int(text)
    return max(1, (cores or usable_cpus()) // max(1, workers))


def _positive(value: Any, name: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{name}={value!r}: give a whole number >= 1")
    return value


@dataclass(frozen=True)
class _Inputs:
    """Every file and base-set folder the jobs of a run read, resolved once.

    Resolving once keeps a manifest of 10,000 lines checked in a moment
    (``check_output`` per job against every input would be quadratic).
    """

    files: dict[Path, Path]  # resolved -> as the manifest names it
    folders: dict[Path, Path]

    @classmethod
    def of(cls, manifest: Path, jobs: list[Job]) -> _Inputs:
        files = {p for job in jobs for p in job.inputs}
        files.add(manifest)
        folders = {p if p.is_dir() else p.parent for job in jobs for p in job.group if p}
        return cls({p.resolve(): p for p in files}, {p.resolve(): p for p in folders})

    def clash(self, target: Path, real: Path) -> str | None:
        """Why writing ``target`` (resolving to ``real``) would harm an input, or None."""
        if real in self.files:
            return f"{str(target)!r} is the input {str(self.files[real])!r}"
        folder = next((self.folders[f] for f in real.parents if f in self.folders), None)
        if folder is not None:
            return f"{str(target)!r} is inside the base set {str(folder)!r}"
        return None


def _check_outputs(path: Path, jobs: list[Job], outdir: Path, inputs: _Inputs) -> dict[Path, Job]:
    """No output may replace an input of any job, leave OUTDIR, or be another line's output.

    Returns
    -------
    dict
        Each job's output, resolved (symbolic links followed), to its job.
    """
    home = outdir.resolve()
    outputs: dict[Path, Job] = {}
    problems = []

    def refuse(job: Job, message: str) -> None:
        problems.append(Problem(job.line, "output", message))

    for job in jobs:
        target = outdir / job.output
        try:
            check_output(target)  # a device, FIFO or folder where the video would go
        except InputError as exc:
            refuse(job, str(exc))
            continue
        real = target.resolve()
        clash = inputs.clash(target, real)
        if clash is not None:
            refuse(job, clash)
        elif not real.is_relative_to(home):
            refuse(
                job,
                f"{str(target)!r} leaves the output folder through a symbolic link (it is "
                f"{str(real)!r}); batch writes only inside the output folder",
            )
        elif real in outputs:
            other = outputs[real]
            refuse(
                job,
                f"{str(target)!r} is the same file as line {other.line}'s output "
                f"{str(outdir / other.output)!r} (through a symbolic link)",
            )
        else:
            outputs[real] = job
    if problems:
        raise ManifestError(path, problems)
    return outputs


def _check_results(results: Path, inputs: _Inputs, outputs: dict[Path, Job]) -> None:
    """The results file is appended to: it must be no input and no job's video."""
    check_output(results, what="results")
    real = results.resolve()
    clash = inputs.clash(results, real)
    if clash is None and real in outputs:
        job = outputs[real]
        clash = f"{str(results)!r} is the output of the manifest's line {job.line}"
    if clash is not None:
        raise InputError(
            f"results {clash}; appending to it would destroy it: choose another results file"
        )


def _append(results: Path, result: JobResult) -> None:
    # One write() of one whole line, in append mode: concurrent readers (and a
    # crash) see complete lines only; the file is a log, never rewritten.
    line = json.dumps(result.record(), ensure_ascii=False) + "\n"
    fd = os.open(results, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        os.write(fd, line.encode("utf-8"))
    finally:
        os.close(fd)


def run(
    manifest: str | os.PathLike,
    outdir: str | os.PathLike,
    *,
    jobs: int | None = None,
    engine: str = "local",
    address: str | None = None,
    threads: int | None = None,
    options: Options | dict[str, Any] | None = None,
    results: str | os.PathLike | None = None,
    overwrite: bool = False,
    backend: str | None = None,
    on_result: Callable[[JobResult], None] | None = None,
    on_start: Callable[[int, int, int], None] | None = None,
) -> BatchSummary:
    """Render every job of a manifest into ``outdir``.

    Parameters
    ----------
    manifest : path
        JSON Lines, one job per line (see :mod:`lipgl.batch.manifest`).
    outdir : path
        Where the outputs go (made if missing); the manifest's ``output`` paths are
        relative to it.
    jobs : int, optional
        Worker processes (``engine="local"``) or Ray actors. Default: the CPUs of
        this machine, or of the Ray cluster at ``address``.
    engine : {"local", "ray"}
        ``"local"``: worker processes on this machine. ``"ray"``: Ray actors, on a
        local Ray started for the run or on the cluster at ``address`` (extra
        ``lipgl[ray]``).
    address : str, optional
        The Ray cluster to use (with ``engine="ray"``).
    threads : int, optional
        llvmpipe threads per worker (``LP_NUM_THREADS``, set in each worker before
        its GL context is made). Default: ``LP_NUM_THREADS`` if set, else this
        machine's CPUs divided among the workers (at least 1); 1 on a cluster.
    options : Options or dict, optional
        Render options for every job (as ``lipgl render``'s flags: fps, size,
        method, k, power, smooth, align, crf, preset, audio, transfer_from); a
        line's own ``options`` override them.
    results : path, optional
        The results file, appended to (default ``outdir / "results.jsonl"``).
    overwrite : bool
        Render every job again, even those whose output exists.
    backend : str, optional
        moderngl backend of the workers' renderers.
    on_result : callable(JobResult), optional
        Called in this process as each job ends (skipped ones first).
    on_start : callable(workers, threads, pending), optional
        Called when the workers are up, with the number of jobs they will run.

    Returns
    -------
    BatchSummary

    Raises
    ------
    ManifestError
        The manifest has bad lines (every one is listed); nothing was run.
    InputError
        A bad argument, or Ray missing or unreachable.
    KeyboardInterrupt
        The run was interrupted: the running jobs were stopped and their
        temporary files removed; finished outputs and the results file stay, and
        the next run carries on.
    """
    started = time.monotonic()
    jobs, threads = _check_arguments(engine, address, jobs, threads)
    manifest, outdir = Path(manifest), Path(outdir)
    every = load_manifest(manifest, options)
    results = _check_paths(manifest, every, outdir, results)
    outdir.mkdir(parents=True, exist_ok=True)
    tally = _Tally(results, started, on_result, on_start)
    todo = _skip_finished(every, outdir, overwrite, tally.record)
    if todo:
        tally.pending = len(todo)
        _run_engine(engine, todo, outdir, jobs, threads, address, backend, tally)
    return tally.summary(len(every), engine)


def _check_arguments(
    engine: str, address: str | None, jobs: Any, threads: Any
) -> tuple[int | None, int | None]:
    """The engine and its address agree; ``jobs`` and ``threads`` are whole numbers or None."""
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if address and engine != "ray":
        raise InputError(f"address={address!r} needs engine='ray'")
    return _positive(jobs, "jobs"), _positive(threads, "threads")


def _check_paths(
    manifest: Path, jobs: list[Job], outdir: Path, results: str | os.PathLike | None
) -> Path:
    """Nothing the run writes may harm an input or another output; the results file."""
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"outdir {str(outdir)!r} exists and is not a folder")
    inputs = _Inputs.of(manifest, jobs)
    outputs = _check_outputs(manifest, jobs, outdir, inputs)
    results = Path(results) if results is not None else outdir / "results.jsonl"
    _check_results(results, inputs, outputs)
    return results


class _Tally:
    """A run's outcome so far: each result appended to the results file and counted."""

    def __init__(
        self,
        results: Path,
        started: float,
        on_result: Callable[[JobResult], None] | None,
        on_start: Callable[[int, int, int], None] | None,
    ) -> None:
        self.results, self.started = results, started
        self.on_result, self.on_start = on_result, on_start
        self.counts = {"done": 0, "failed": 0, "skipped": 0}
        self.frames = 0
        self.failures: list[JobResult] = []
        self.pending = 0  # jobs handed to the engine
        self.workers = self.threads = 0
        self.startup: float | None = None  # seconds until every worker was up
        self.last: float | None = None  # seconds until the last job (not skipped) ended

    def record(self, result: JobResult) -> None:
        _append(self.results, result)
        self.counts[result.status] += 1
        self.frames += result.frames
        if result.status == "failed":
            self.failures.append(result)
        if result.status != "skipped":
            self.last = time.monotonic() - self.started
        if self.on_result is not None:
            self.on_result(result)

    def ready(self, workers: int, threads: int) -> None:
        self.workers, self.threads = workers, threads
        self.startup = time.monotonic() - self.started
        if self.on_start is not None:
            self.on_start(workers, threads, self.pending)

    def summary(self, total: int, engine: str) -> BatchSummary:
        running = None
        if self.last is not None and self.startup is not None:
            running = self.last - self.startup
        return BatchSummary(
            total=total,
            done=self.counts["done"],
            failed=self.counts["failed"],
            skipped=self.counts["skipped"],
            seconds=time.monotonic() - self.started,
            startup_seconds=self.startup,
            running_seconds=running,
            frames=self.frames,
            engine=engine,
            workers=self.workers,
            threads=self.threads,
            results=self.results,
            failures=tuple(self.failures),
        )


def _skip_finished(
    jobs: list[Job], outdir: Path, overwrite: bool, record: Callable[[JobResult], None]
) -> list[Job]:
    """The jobs to run; each whose output exists (a finished one) is recorded as skipped."""
    todo = []
    for job in jobs:
        if not overwrite and (outdir / job.output).is_file():
            record(JobResult(job.id, job.line, "skipped", job.output))
        else:
            todo.append(job)
    return todo


def _run_engine(
    engine: str,
    todo: list[Job],
    outdir: Path,
    jobs: int | None,
    threads: int | None,
    address: str | None,
    backend: str | None,
    tally: _Tally,
) -> None:
    """Run ``todo`` on the engine, with the workers and threads it gets by default."""
    if engine == "local":
        workers = min(jobs or usable_cpus(), len(todo))
        run_local(
            todo,
            outdir,
            workers,
            threads or default_threads(workers),
            tally.record,
            backend=backend,
            on_ready=tally.ready,
        )
        return
    if threads is None and not address:  # a cluster's CPUs are not this machine's
        threads = default_threads(min(jobs or usable_cpus(), len(todo)))
    run_ray(todo, outdir, jobs, threads, tally.record, address, backend, on_ready=tally.ready)
