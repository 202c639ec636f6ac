"""The local engine: N worker processes on this machine, one GL context per base set each.

Workers are started with multiprocessing's ``"spawn"`` method: a fresh
interpreter, never a fork of a process that may hold a GL context or threads
(a forked EGL/llvmpipe state is undefined). Each worker sets ``LP_NUM_THREADS``
(llvmpipe's rasteriser threads) before it makes any GL context, so N workers
share the cores instead of each spawning one thread per core.

The parent hands each idle worker one job at a time over a pipe and reports
every result as it arrives; which job, and what a death or a stop means, is
:func:`~lipgl.batch.schedule.schedule`'s to decide (the Ray engine's too). A
worker that dies (a crash in the GL driver, the OOM killer) fails only the job
it had; a new worker takes its place.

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
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import Connection, wait
from pathlib import Path

from lipgl._temps import remove_pending
from lipgl.batch.jobs import JobResult, JobRunner
from lipgl.batch.manifest import Job
from lipgl.batch.schedule import Event, schedule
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
    """One worker process and the parent's end of its pipe."""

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
        self.ready = False


class _Processes:
    """The local transport of :func:`~lipgl.batch.schedule.schedule`: spawned processes."""

    plural = "worker processes"

    def __init__(self, outdir: Path, workers: int, threads: int, backend: str | None) -> None:
        self.outdir, self.workers, self.threads, self.backend = outdir, workers, threads, backend
        self.ctx = multiprocessing.get_context("spawn")
        self.pool: list[_Worker] = []
        self.numbered = iter(range(1_000_000))

    def start(self, jobs: int) -> list[_Worker]:
        for _ in range(max(1, min(int(self.workers), jobs))):
            self.add()
        return list(self.pool)

    def add(self) -> _Worker:
        worker = _Worker(self.ctx, self.outdir, self.threads, self.backend, next(self.numbered))
        self.pool.append(worker)
        return worker

    def up(self) -> bool:
        return all(w.ready for w in self.pool)

    def send(self, worker: _Worker, job: Job) -> str | None:
        try:
            worker.conn.send(job)
        except OSError:  # it died since its last message
            return self._gone(worker)
        return None

    def wait(self) -> Iterator[Event]:
        ready = wait([w.conn for w in self.pool] + [w.process.sentinel for w in self.pool])
        for worker in list(self.pool):
            if worker.conn in ready:
                try:
                    kind, payload = worker.conn.recv()
                except (EOFError, OSError):
                    kind, payload = "died", self._gone(worker)
                if kind == "ready":
                    worker.ready = True
                yield worker, kind, payload
            elif worker.process.sentinel in ready:
                yield worker, "died", self._gone(worker)

    def _gone(self, worker: _Worker) -> str:
        """Forget a dead worker; why its job failed."""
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
        self.pool.remove(worker)
        worker.conn.close()
        return f"the worker process died (exit code {code}) while rendering"

    def finish(self) -> None:
        for worker in self.pool:
            worker.conn.send(None)
        for worker in self.pool:
            worker.process.join(_STOP_GRACE)

    def stop(self, busy: Sequence[_Worker]) -> list[tuple[_Worker, JobResult]]:
        """SIGTERM (the workers abort their video cleanly), then SIGKILL.

        A job that finished meanwhile is still reported (its output is complete).
        """
        for worker in self.pool:
            if worker.process.is_alive():
                worker.process.terminate()
        deadline = time.monotonic() + _STOP_GRACE
        for worker in self.pool:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
        finished = []
        for worker in busy:
            try:
                while worker.conn.poll():
                    kind, payload = worker.conn.recv()
                    if kind == "result":
                        finished.append((worker, payload))
                        break
            except (EOFError, OSError):
                pass
        return finished

    def close(self) -> None:
        for worker in self.pool:
            if worker.process.is_alive():
                worker.process.kill()
            worker.process.join()
            worker.conn.close()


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
    schedule(jobs, _Processes(outdir, workers, threads, backend), outdir, on_result, on_ready)
