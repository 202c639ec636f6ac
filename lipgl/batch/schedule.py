"""The one batch scheduler: jobs handed to workers, results reported, failures and stops handled.

Both engines share it; what differs between them is only how a worker is started,
given a job, heard from and stopped, which a :class:`Transport` does (worker
processes over pipes in :mod:`lipgl.batch.local`, Ray actors in
:mod:`lipgl.batch.ray_engine`). The scheduler decides everything else:

- each idle worker gets the next job of the base set it holds
  (:class:`~lipgl.batch.jobs.JobQueue`), one job at a time;
- every result is reported (``on_result``) the moment it arrives;
- a worker that dies fails only the job it had, its temporary files are removed,
  and a new worker takes its place (at most three times as many replacements as
  workers: a worker that dies again and again, such as a broken GL install that
  crashes at start, is not restarted for ever); once none is left, the jobs still
  queued fail unrun;
- ``on_ready`` is told once every worker is up;
- on any exception (Ctrl-C, SIGTERM, an error of the run) the workers are stopped,
  the jobs that finished meanwhile are still reported and the temporary files of
  the others removed, then the exception goes on.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

from lipgl.batch.jobs import JobQueue, JobResult, remove_partials
from lipgl.batch.manifest import Job

__all__ = ["Event", "Transport", "schedule"]

#: What a transport reports of a worker (``Transport.wait``): the handle, what
#: happened, and with it
#:
#: - ``"ready"``: the worker is up (None);
#: - ``"result"``: its job ended (the JobResult);
#: - ``"failed"``: its job failed outside the job itself, the worker lives on (why);
#: - ``"died"``: the worker is gone, and so is its job if it had one (why; the
#:   transport has already forgotten it).
Event = tuple[Hashable, Literal["ready", "result", "failed", "died"], Any]


class Transport(Protocol):
    """Where the jobs run: how workers are started, handed jobs, heard and stopped.

    A worker is known to the scheduler by the handle the transport gave it.
    """

    #: The workers, as a failure message names them ("worker processes").
    plural: str
    #: ``LP_NUM_THREADS`` of every worker, known once :meth:`start` returned.
    threads: int

    def start(self, jobs: int) -> list[Hashable]:
        """Start the workers (at most one per job, at least one); their handles."""

    def add(self) -> Hashable:
        """Start one more worker, in place of one that died."""

    def up(self) -> bool:
        """Whether every worker has started (its imports done)."""

    def send(self, worker: Hashable, job: Job) -> str | None:
        """Hand ``job`` to an idle worker: None, or why the worker is gone (it died)."""

    def wait(self) -> Iterator[Event]:
        """Block until a worker reports; what each one that did reports, in turn."""

    def finish(self) -> None:
        """Every job is done: let the workers end by themselves."""

    def stop(self, busy: Sequence[Hashable]) -> list[tuple[Hashable, JobResult]]:
        """Stop every worker now; the results of ``busy`` workers that came meanwhile."""

    def close(self) -> None:
        """Release what is left (the last step, whatever happened)."""


@dataclass
class _Seat:
    """A worker as the scheduler sees it: the job it has, the base set it holds."""

    worker: Hashable
    job: Job | None = None
    group: tuple | None = None
    started: float = 0.0


def schedule(
    jobs: Sequence[Job],
    transport: Transport,
    outdir: Path,
    on_result: Callable[[JobResult], None],
    on_ready: Callable[[int, int], None] | None = None,
) -> None:
    """Run ``jobs`` on the workers of ``transport``; ``on_result`` is called as each ends.

    Parameters
    ----------
    jobs : sequence of Job
        The jobs to run, in manifest order.
    transport : Transport
        The engine's workers; closed at the end.
    outdir : Path
        The output folder (where a dead worker's temporary files are removed).
    on_result : callable(JobResult)
        Called for every job, in the order they end.
    on_ready : callable(workers, threads), optional
        Called once every worker has started.

    Raises
    ------
    BaseException
        Whatever stopped the run (KeyboardInterrupt, a worker that could not
        start), after the workers are stopped and their temporary files removed.
    """
    _Scheduler(jobs, transport, outdir, on_result, on_ready).run()


class _Scheduler:
    """One run's state: the queue, the seats, the replacements left."""

    def __init__(
        self,
        jobs: Sequence[Job],
        transport: Transport,
        outdir: Path,
        on_result: Callable[[JobResult], None],
        on_ready: Callable[[int, int], None] | None,
    ) -> None:
        self.queue = JobQueue(jobs)
        self.transport = transport
        self.outdir = outdir
        self.on_result = on_result
        self.on_ready = on_ready
        self.seats: list[_Seat] = []
        self.count = 0
        self.replacements = 0
        self.told_ready = False

    def run(self) -> None:
        try:
            self.seats = [_Seat(w) for w in self.transport.start(len(self.queue))]
            self.count = len(self.seats)
            self.replacements = 3 * self.count
            self._tell_ready()
            while self._hand_out():
                for worker, kind, payload in self.transport.wait():
                    self._heard(worker, kind, payload)
                    self._tell_ready()
            self.transport.finish()
        except BaseException:
            self._stop()
            raise
        finally:
            self.transport.close()

    def _hand_out(self) -> bool:
        """Give every idle worker a job; False once no job is running or left."""
        while True:
            for seat in list(self.seats):
                if seat.job is None and len(self.queue):
                    self._give(seat)
            if any(seat.job is not None for seat in self.seats):
                return True
            if not len(self.queue):
                return False
            # a job put back (its worker died before taking it) goes to another

    def _give(self, seat: _Seat) -> None:
        busy = [s.group for s in self.seats if s.job is not None]
        job = self.queue.take(seat.group, busy=busy)
        gone = self.transport.send(seat.worker, job)
        if gone is not None:  # it died since its last message: the job is not lost
            self.queue.put_back(job)
            self._died(seat, gone)
            return
        seat.job, seat.group, seat.started = job, job.group, time.monotonic()

    def _heard(self, worker: Hashable, kind: str, payload: Any) -> None:
        """A worker's event (see :data:`Event`)."""
        seat = next(s for s in self.seats if s.worker is worker)
        if kind == "result":
            seat.job = None
            self.on_result(payload)
        elif kind == "failed":
            job, seat.job = seat.job, None
            self.on_result(JobResult.failed(job, payload, time.monotonic() - seat.started))
        elif kind == "died":
            self._died(seat, payload)

    def _died(self, seat: _Seat, why: str) -> None:
        """The worker is gone: its job fails, and a new worker takes its place."""
        self.seats.remove(seat)
        if seat.job is not None:
            remove_partials(self.outdir / seat.job.output)
            self.on_result(JobResult.failed(seat.job, why, time.monotonic() - seat.started))
        if len(self.queue) and self.replacements > 0:
            self.replacements -= 1
            self.seats.append(_Seat(self.transport.add()))
        elif len(self.queue) and not self.seats:
            for job in self.queue.drain():
                message = f"the {self.transport.plural} kept dying; not run"
                self.on_result(JobResult.failed(job, message))

    def _tell_ready(self) -> None:
        if self.on_ready is not None and not self.told_ready and self.transport.up():
            self.told_ready = True
            self.on_ready(self.count, self.transport.threads)

    def _stop(self) -> None:
        """Stop every worker; report what finished meanwhile, remove what the rest left."""
        busy = [s for s in self.seats if s.job is not None]
        finished = self.transport.stop([s.worker for s in busy])
        for worker, result in finished:
            next(s for s in busy if s.worker is worker).job = None
            self.on_result(result)
        for seat in busy:
            if seat.job is not None:
                remove_partials(self.outdir / seat.job.output)
