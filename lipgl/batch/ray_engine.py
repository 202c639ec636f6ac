"""The Ray engine: the same jobs as Ray tasks on stateful actors, one GL context each.

Each actor is a :class:`~lipgl.batch.jobs.JobRunner` in a Ray worker process:
it sets ``LP_NUM_THREADS`` before it makes any GL context and keeps its
Synthesizers from job to job, like a local worker. Ray places the actors
(locally, or across a cluster at ``address``), ships the jobs and results and
reports dead actors; lipgl only hands each idle actor the next job of the base
set it holds (:class:`~lipgl.batch.jobs.JobQueue`).

Ray is the optional extra ``lipgl[ray]`` and is imported only here, inside the
functions. A local Ray is started for the run (``num_cpus`` = the workers, no
dashboard, bound to 127.0.0.1, usage statistics off, workers' logs not echoed)
and shut down afterwards; a Ray that is already initialised in this process, or a
cluster at ``address``, is used as it is and left running. On a cluster, the
manifest's files and the output folder must be at the same paths on every node
(a shared file system), and lipgl must be installed on the nodes.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from lipgl.batch.jobs import (
    JobQueue,
    JobResult,
    JobRunner,
    JobStopped,
    describe_error,
    remove_partials,
)
from lipgl.batch.manifest import Job
from lipgl.errors import InputError

__all__ = ["RayWorker", "run_ray"]

#: Seconds cancelled jobs get to remove their temporary files before actors are killed.
_STOP_GRACE = 10.0


class RayWorker:
    """A Ray actor's state: a JobRunner with ``LP_NUM_THREADS`` set first.

    Made a Ray actor class by :func:`run_ray` (``ray.remote`` is applied there so
    that importing this module does not need Ray).
    """

    def __init__(self, outdir: str, threads: int, backend: str | None = None) -> None:
        # Before any GL context exists: llvmpipe reads it when the EGL display starts.
        os.environ["LP_NUM_THREADS"] = str(threads)
        self._runner = JobRunner(outdir, backend=backend, stop=self._cancelled)
        self._context = None

    def _cancelled(self) -> bool:
        # ray.cancel cannot interrupt a running task of a sync actor; it sets this flag.
        if self._context is None:
            import ray

            self._context = ray.get_runtime_context()
        return self._context.is_canceled()

    def ping(self) -> int:
        """The actor's process id, once it is up."""
        return os.getpid()

    def run(self, job: Job) -> JobResult | None:
        """Run one job (see :meth:`JobRunner.run`); None when it was cancelled."""
        try:
            return self._runner.run(job)
        except JobStopped:
            return None  # the video's temporary file is already removed


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise InputError(
            "engine='ray' needs Ray, which is not installed: pip install 'lipgl[ray]'"
        ) from exc
    return ray


def _cores() -> int:
    """CPUs this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _start(ray, address: str | None, workers: int) -> bool:
    """Connect to Ray; True when this call started it (and so must shut it down)."""
    if ray.is_initialized():
        return False
    quiet = dict(log_to_driver=False, configure_logging=True, logging_level=logging.ERROR)
    if address:
        try:
            ray.init(address=address, **quiet)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise InputError(
                f"cannot connect to the Ray cluster at address={address!r}: {exc}"
            ) from exc
        return True
    # A throw-away local Ray: nothing leaves the machine, nothing is reported home.
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(
        num_cpus=workers,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        **quiet,
    )
    return True


def run_ray(
    jobs: Sequence[Job],
    outdir: str | os.PathLike,
    workers: int | None,
    threads: int | None,
    on_result: Callable[[JobResult], None],
    address: str | None = None,
    backend: str | None = None,
    on_ready: Callable[[int, int], None] | None = None,
) -> None:
    """Run ``jobs`` on ``workers`` Ray actors; ``on_result`` is called as each finishes.

    Parameters are those of :func:`lipgl.batch.local.run_local`, and:

    workers : int or None
        Actors; None: this machine's CPUs, or on a cluster the cluster's CPUs.
    threads : int or None
        ``LP_NUM_THREADS`` of every actor; None: this machine's CPUs per worker,
        or 1 on a cluster (each actor holds one of the cluster's CPUs).
    address : str, optional
        A Ray cluster (``"ray://head:10001"``, ``"head:6379"`` or ``"auto"``);
        default a local Ray started for this run with ``num_cpus=workers``.

    Raises
    ------
    InputError
        Ray is not installed, or the cluster cannot be reached.
    KeyboardInterrupt
        After the running jobs are cancelled (their videos aborted) and the
        actors stopped.
    """
    ray = _import_ray()
    outdir = Path(outdir)
    queue = JobQueue(jobs)
    cores = _cores()
    if workers is None and not address:
        workers = cores
    started = _start(ray, address, max(1, min(workers or 1, len(queue))))
    actor_class = ray.remote(num_cpus=1)(RayWorker)
    actors: list = []
    running: dict = {}  # object ref -> (actor, job, start time)
    group: dict = {}  # actor -> the group of its last job
    try:
        if workers is None:
            workers = int(ray.cluster_resources().get("CPU", 1))
        count = max(1, min(int(workers), len(queue)))
        if threads is None:
            threads = 1 if address else max(1, cores // count)
        actors = [actor_class.remote(str(outdir), threads, backend) for _ in range(count)]
        ray.get([a.ping.remote() for a in actors])
        if on_ready:
            on_ready(count, threads)
        idle = list(actors)
        replacements = 3 * count
        while True:
            while idle and len(queue):
                actor = idle.pop(0)
                busy = [group.get(a) for a, _, _ in running.values()]
                job = queue.take(group.get(actor), busy=busy)
                group[actor] = job.group
                running[actor.run.remote(job)] = (actor, job, time.monotonic())
            if not running:
                break
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                actor, job, since = running.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayActorError as exc:
                    # The actor's process died: its job fails, a new actor takes its place.
                    remove_partials(outdir / job.output)
                    result = JobResult.failed(
                        job,
                        f"the Ray actor died while rendering: {describe_error(exc)}",
                        time.monotonic() - since,
                    )
                    actors.remove(actor)
                    if replacements > 0 and len(queue):
                        replacements -= 1
                        actor = actor_class.remote(str(outdir), threads, backend)
                        actors.append(actor)
                    else:
                        actor = None
                except ray.exceptions.RayError as exc:
                    result = JobResult.failed(job, describe_error(exc), time.monotonic() - since)
                on_result(result)
                if actor is not None:
                    idle.append(actor)
            if not actors and len(queue):
                for job in queue.drain():
                    on_result(JobResult.failed(job, "the Ray actors kept dying; not run"))
    except BaseException:
        _stop(ray, running, outdir, on_result)
        raise
    finally:
        for actor in actors:
            ray.kill(actor)
        if started:
            ray.shutdown()


def _stop(ray, running: dict, outdir: Path, on_result: Callable[[JobResult], None]) -> None:
    """Cancel the running jobs; record those that finished meanwhile.

    A cancelled job stops at its next frame and removes its temporary file; after
    the grace period the actors are killed and what they left is removed.
    """
    for ref in running:
        try:
            ray.cancel(ref)
        except Exception:  # noqa: BLE001 - best effort while stopping
            pass
    done = []
    if running:
        done, _ = ray.wait(list(running), num_returns=len(running), timeout=_STOP_GRACE)
    for ref in done:
        try:
            result = ray.get(ref)
        except Exception:  # noqa: BLE001 - cancelled before it started, or the actor died
            result = None
        if isinstance(result, JobResult):
            running.pop(ref)
            on_result(result)
    for _, job, _ in running.values():
        remove_partials(outdir / job.output)
