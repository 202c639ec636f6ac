"""The local engine: N worker processes on this machine, one GL context per base set each.

Workers are started with multiprocessing's ``"spawn"`` method: a fresh
interpreter, never a fork of a process that may hold a GL context or threads
(a forked EGL/llvmpipe state is undefined). Each worker sets ``LP_NUM_THREADS``
(llvmpipe's rasteriser threads) before it makes any GL context, so N workers
share the cores instead of each spawning one thread per core.

The parent hands each idle worker one job at a time over a pipe, picked by
:class:`~lipgl.batch.jobs.JobQueue` (the base set the worker already holds
first), and reports every result as it arrives. A worker that dies (a crash in
the GL driver, the OOM killer) fails only the job it had; a new worker takes
its place.

Ctrl-C: workers ignore SIGINT, so the parent alone decides. It sends SIGTERM to
each worker, which the worker turns into KeyboardInterrupt: the video being
written is aborted and its temporary file removed, nothing half-written is left.
As in any multiprocessing program, a script that calls :func:`run_local` must
guard its entry point with ``if __name__ == "__main__":`` (spawn re-imports it).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection, wait
from pathlib import Path

from lipgl._temps import remove_pending
from lipgl.batch.jobs import JobQueue, JobResult, JobRunner, remove_partials
from lipgl.batch.manifest import Job
from lipgl.errors import LipglError

__all__ = ["run_local"]

#: Seconds stopped workers get to remove their temporary files before they are killed.
_STOP_GRACE = 10.0


def _on_sigterm(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _worker_main(conn: Connection, outdir: str, threads: int, backend: str | None) -> None:
    """A worker's life: set the llvmpipe thread count, then run jobs until told to stop."""
    # Before any GL context exists: llvmpipe reads it when the EGL display starts.
    os.environ["LP_NUM_THREADS"] = str(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    runner = JobRunner(outdir, backend=backend)
    try:
        conn.send(("ready", os.getpid()))
        while True:
            try:
                job = conn.recv()
            except EOFError:  # the parent is gone
                return
            if job is None:
                return
            conn.send(("result", runner.run(job)))
    except (KeyboardInterrupt, BrokenPipeError):
        # Stopped: the job's writer removed its temporary file, or (a signal between
        # the file's making and the writer holding it) it is still pending here.
        remove_pending()
        return
    finally:
        runner.close()


class _Worker:
    def __init__(self, ctx, outdir: Path, threads: int, backend: str | None, number: int) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main,
            args=(child, str(outdir), threads, backend),
            name=f"lipgl-batch-{number}",
            daemon=True,
        )
        self.process.start()
        child.close()  # the parent keeps only its end: EOF then means the worker died
        self.job: Job | None = None
        self.group: tuple | None = None
        self.started = 0.0
        self.ready = False


def run_local(
    jobs: Sequence[Job],
    outdir: str | os.PathLike,
    workers: int,
    threads: int,
    on_result: Callable[[JobResult], None],
    backend: str | None = None,
    on_ready: Callable[[int, int], None] | None = None,
) -> None:
    """Run ``jobs`` on ``workers`` local processes; ``on_result`` is called as each finishes.

    Parameters
    ----------
    jobs : sequence of Job
        The jobs to run (none skipped here).
    outdir : path
        The output folder.
    workers : int
        Worker processes (at most one per job).
    threads : int
        ``LP_NUM_THREADS`` of every worker.
    on_result : callable(JobResult)
        Called in this process for every job, in the order they finish.
    backend : str, optional
        moderngl backend.
    on_ready : callable(workers, threads), optional
        Called once every worker has started (imports done).

    Raises
    ------
    KeyboardInterrupt
        After the workers are stopped and their temporary files removed.
    """
    outdir = Path(outdir)
    queue = JobQueue(jobs)
    count = max(1, min(int(workers), len(queue)))
    ctx = multiprocessing.get_context("spawn")
    pool: list[_Worker] = []
    # A worker that dies before finishing any job, again and again (a broken GL
    # install that crashes at start), must not be restarted forever.
    restarts_left = 3 * count
    numbered = iter(range(1_000_000))
    told_ready = False

    def died(worker: _Worker) -> None:
        """The worker is gone: its job fails, and a new worker takes its place."""
        nonlocal restarts_left
        worker.process.join(1.0)
        code = worker.process.exitcode
        if not worker.ready:
            # Died before it could take a job: no job is to blame, and another
            # worker would die the same way.
            raise LipglError(
                f"a batch worker process could not start (exit code {code}; its error is "
                "printed above). A script that calls lipgl.batch.run must guard its entry "
                "point with 'if __name__ == \"__main__\":', since worker processes are "
                "started with multiprocessing's 'spawn', which imports the script again"
            )
        if worker.job is not None:
            remove_partials(outdir / worker.job.output)
            on_result(
                JobResult.failed(
                    worker.job,
                    f"the worker process died (exit code {code}) while rendering",
                    time.monotonic() - worker.started,
                )
            )
        pool.remove(worker)
        worker.conn.close()
        if len(queue) and restarts_left > 0:
            restarts_left -= 1
            pool.append(_Worker(ctx, outdir, threads, backend, next(numbered)))
        elif len(queue) and not pool:
            for job in queue.drain():
                on_result(JobResult.failed(job, "the worker processes kept dying; not run"))

    try:
        pool = [_Worker(ctx, outdir, threads, backend, next(numbered)) for _ in range(count)]
        while True:
            for worker in list(pool):
                if worker.job is None and len(queue):
                    job = queue.take(worker.group, busy=[w.group for w in pool if w.job])
                    try:
                        worker.conn.send(job)
                    except OSError:  # it died since its last message
                        queue.put_back(job)
                        died(worker)
                        continue
                    worker.job, worker.group, worker.started = job, job.group, time.monotonic()
            if not any(w.job for w in pool):
                if len(queue):  # put back: its worker died before taking it
                    continue
                break
            ready = wait([w.conn for w in pool] + [w.process.sentinel for w in pool])
            for worker in list(pool):
                if worker.conn in ready:
                    try:
                        kind, payload = worker.conn.recv()
                    except (EOFError, OSError):
                        died(worker)
                        continue
                    if kind == "ready":
                        worker.ready = True
                        if on_ready and not told_ready and all(w.ready for w in pool):
                            told_ready = True
                            on_ready(count, threads)
                    else:
                        worker.job = None
                        on_result(payload)
                elif worker.process.sentinel in ready:
                    died(worker)
        for worker in pool:
            worker.conn.send(None)
        for worker in pool:
            worker.process.join(_STOP_GRACE)
    except BaseException:
        _stop(pool, outdir, on_result)
        raise
    finally:
        for worker in pool:
            if worker.process.is_alive():
                worker.process.kill()
            worker.process.join()
            worker.conn.close()


def _stop(pool: list[_Worker], outdir: Path, on_result: Callable[[JobResult], None]) -> None:
    """Stop every worker: SIGTERM (they abort their video cleanly), then SIGKILL.

    A job that finished meanwhile is still recorded (its output is complete).
    """
    for worker in pool:
        if worker.process.is_alive():
            worker.process.terminate()
    deadline = time.monotonic() + _STOP_GRACE
    for worker in pool:
        worker.process.join(max(0.0, deadline - time.monotonic()))
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join()
        try:
            while worker.job is not None and worker.conn.poll():
                kind, payload = worker.conn.recv()
                if kind == "result":
                    worker.job = None
                    on_result(payload)
        except (EOFError, OSError):
            pass
        if worker.job is not None:
            remove_partials(outdir / worker.job.output)
