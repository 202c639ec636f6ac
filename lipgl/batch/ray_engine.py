"""The Ray engine: the same jobs as Ray tasks on stateful actors, one GL context each.

Each actor is a :class:`~lipgl.batch.jobs.JobRunner` in a Ray worker process:
it sets ``LP_NUM_THREADS`` before it makes any GL context and keeps its
Synthesizers from job to job, like a local worker. Ray places the actors
(locally, or across a cluster at ``address``), ships the jobs and results and
reports dead actors; lipgl only hands each idle actor the next job of the base
set it holds, with the scheduler the local engine uses too
(:func:`~lipgl.batch.schedule.schedule`).

Ray is the optional extra ``lipgl[ray]`` and is imported only here, inside the
functions. A local Ray is started for the run (``num_cpus`` = the workers, no
dashboard, usage statistics off, workers' logs not echoed) with every server of
it on 127.0.0.1 only (:func:`_loopback`), and shut down afterwards with every
process it started (:class:`_LocalRay`), also when the run is interrupted or the
driver dies. A Ray that is already initialised in this process, or a cluster at
``address``, is used as it is and left running. On a cluster, the manifest's
files and the output folder must be at the same paths on every node (a shared
file system), and lipgl must be installed on the nodes.

``ray.init`` puts Ray's own SIGTERM handlers in place (a C++ one that prints a
stack dump, a Python one that ends the process with exit status 1); the handlers
this process had are put back as soon as it returns, and during the run SIGTERM
stops it as Ctrl-C does (:func:`_sigterm_interrupts`), so that the CLI ends with
lipgl's clean-up and exit status 143 or 130.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from lipgl.batch.jobs import JobResult, JobRunner, JobStopped, describe_error
from lipgl.batch.manifest import Job
from lipgl.batch.schedule import Event, schedule
from lipgl.errors import InputError, LipglError

__all__ = ["RayWorker", "run_ray"]

#: Seconds cancelled jobs get to remove their temporary files before actors are killed.
_STOP_GRACE = 10.0

#: The environment variable that marks every process of a run's local Ray.
_MARK = "LIPGL_RAY_RUN"

#: Seconds the local Ray's processes get to exit after the run (or the driver's death)
#: before they are killed.
_EXIT_GRACE = 3.0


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


def _started(pid: int) -> int | None:
    """When process ``pid`` started (clock ticks since boot), None if it has ended."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
    except (OSError, IndexError):
        return None
    # fields[0] is the state: a zombie has ended, it only waits to be reaped
    return None if fields[0] == b"Z" else int(fields[19])


def _marked(mark: str) -> dict[int, int]:
    """The live processes whose environment holds ``mark`` (``NAME=value``): pid -> start.

    Linux's /proc; elsewhere none are found. This process is left out.
    """
    needle = mark.encode()
    found = {}
    try:
        names = os.listdir("/proc")
    except OSError:
        return found
    for name in names:
        if not name.isdigit() or int(name) == os.getpid():
            continue
        try:
            with open(f"/proc/{name}/environ", "rb") as f:
                if needle not in f.read().split(b"\0"):
                    continue
        except OSError:  # gone meanwhile, or not ours to read
            continue
        started = _started(int(name))
        if started is not None:
            found[int(name)] = started
    return found


def _children(known: dict[int, int]) -> dict[int, int]:
    """The live processes whose parent is one of ``known``: pid -> start.

    An agent a raylet starts may overwrite its environment (its mark) before a scan
    sees it, under load; its parent still names it, while the parent lives.
    """
    found = {}
    try:
        names = os.listdir("/proc")
    except OSError:
        return found
    for name in names:
        if not name.isdigit() or int(name) == os.getpid() or int(name) in known:
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                fields = f.read().rsplit(b")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) in known:  # fields[1]: the parent's pid
            started = _started(int(name))
            if started is not None:
                found[int(name)] = started
    return found


def _watch(mark: str, grace: float) -> None:
    """The watcher's program (see :class:`_LocalRay`).

    Until its stdin ends (the driver closed it, or died), it notes every process
    marked ``mark``, and every child of a noted one, twice a second. Then it gives
    those ``grace`` seconds to exit and SIGKILLs the rest. Noted, because a
    process's environment as /proc shows it does not last: Ray's agents overwrite
    theirs once the raylet is gone.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver's to handle
    seen: dict[int, int] = {}
    stdin = sys.stdin.fileno()
    while True:
        seen.update(_marked(mark))
        seen.update(_children(seen))
        ready, _, _ = select.select([stdin], [], [], 0.5)
        if ready and not os.read(stdin, 4096):
            break
    deadline = time.monotonic() + grace
    while True:
        seen.update(_marked(mark))
        seen.update(_children(seen))
        seen = {pid: t for pid, t in seen.items() if _started(pid) == t}
        if not seen or time.monotonic() >= deadline:
            break
        time.sleep(0.1)
    for pid in seen:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:  # gone meanwhile
            pass


class _LocalRay:
    """Every process of the local Ray started for one run, ended with it.

    Ray's processes (GCS, raylet, dashboard and runtime-env agents, monitors,
    workers) inherit the environment ``ray.init`` is called in: the variable
    ``_MARK``, set for :meth:`starting` only, marks them. A watcher process, in a
    session of its own (no terminal's signal reaches it), notes them while the run
    goes on; when its stdin ends (:meth:`close`, after ``ray.shutdown``, or the
    driver's death) it SIGKILLs those still there after ``_EXIT_GRACE`` seconds.
    Ray does not stop them all itself: its agents ignore SIGTERM, and outlive a
    raylet that was killed.
    """

    def __init__(self) -> None:
        self.mark = f"{_MARK}={os.getpid()}-{os.urandom(8).hex()}"  # a tag, no file name
        self._watcher = None
        try:
            code = "".join(inspect.getsource(f) for f in (_started, _marked, _children, _watch))
        except (OSError, TypeError):  # no source to run (bytecode only): no watcher
            return
        code = (
            "import os, select, signal, sys, time\n"
            f"{code}\n_watch({self.mark!r}, {_EXIT_GRACE!r})\n"
        )
        self._watcher = subprocess.Popen(
            [sys.executable, "-I", "-S", "-c", code],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )

    @contextlib.contextmanager
    def starting(self) -> Iterator[None]:
        """Around ``ray.init``: a new Ray, whose processes are marked and listen on loopback.

        ``RAY_ADDRESS=local``: without an address ``ray.init`` would join the Ray
        named by ``RAY_ADDRESS`` or by the file the last ``ray start`` on this machine
        left (``/tmp/ray/ray_current_cluster``, even a stale one), and refuse
        ``num_cpus``; "local" is Ray's word for a new one.
        """
        name, value = self.mark.split("=", 1)
        with _environ({name: value, "RAY_ADDRESS": "local"}), _loopback():
            yield

    def close(self) -> None:
        """After ``ray.shutdown``: wait for the watcher to end what is left of the Ray."""
        watcher = self._watcher
        if watcher is None:
            return
        with contextlib.suppress(OSError):
            watcher.stdin.close()
        try:
            watcher.wait(timeout=_EXIT_GRACE + 5)
        except subprocess.TimeoutExpired:
            watcher.kill()
            watcher.wait()


@contextlib.contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    """Within it, these environment variables have these values; then what they had."""
    before = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@contextlib.contextmanager
def _loopback() -> Iterator[None]:
    """Within it, ``ray.init`` keeps 127.0.0.1 as this node's address.

    On Linux Ray turns 127.0.0.1 (as ``_node_ip_address``, or in a GCS address) into
    the host's network address for other nodes to reach, and its servers then listen
    on every interface (GCS, raylet, object manager, the driver's and the workers'
    gRPC servers) or on that address (the runtime-env agent). On macOS and Windows it
    keeps loopback: there, Ray clusters are off (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER``,
    read into ``ray._private.ray_constants`` when Ray is imported). That switch, Ray's
    only one for it, is turned off here for the call; the environment variable is set
    too, for the processes Ray starts.
    """
    constants = sys.modules.get("ray._private.ray_constants")  # None: a stand-in for Ray
    if constants is not None and not hasattr(constants, "ENABLE_RAY_CLUSTER"):
        raise LipglError(
            "this Ray has no ray._private.ray_constants.ENABLE_RAY_CLUSTER, by which lipgl "
            "keeps a local Ray on 127.0.0.1; start a Ray yourself and pass its address"
        )
    before = getattr(constants, "ENABLE_RAY_CLUSTER", None)
    with _environ({"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}):
        if constants is not None:
            constants.ENABLE_RAY_CLUSTER = False
        try:
            yield
        finally:
            if constants is not None:
                constants.ENABLE_RAY_CLUSTER = before


def _signal_handlers() -> dict:
    """This process's Python handlers of SIGINT and SIGTERM (none outside the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    return {s: h for s, h in handlers.items() if h is not None}


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """Within it, SIGTERM stops the run as Ctrl-C does; then it goes on to the handler before.

    Ray's calls (``ray.wait``, ``ray.get``) run this process's signal handlers and
    carry a KeyboardInterrupt out of them, but no other exception (lipgl's CLI
    raises its own for SIGTERM: Ray turned it into a SystemError). So SIGTERM
    raises KeyboardInterrupt here, once (a second one does not cut the clean-up
    short); after the clean-up the handler there was gets the signal (the CLI's
    ends it with exit status 143; the default one ends the process).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.getsignal(signal.SIGTERM)
    if before is None or before is signal.SIG_IGN:
        yield
        return
    got = []

    def interrupt(signum: int, frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        got.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)
        if got:
            # The clean-up is done: the handler there was gets the signal now (lipgl's
            # CLI's raises its exception in place of the KeyboardInterrupt).
            signal.raise_signal(signal.SIGTERM)


def _start(ray, address: str | None, workers: int, local: _LocalRay | None) -> None:
    """Connect to the cluster at ``address``, or start a local Ray (``local``'s)."""
    quiet = dict(log_to_driver=False, configure_logging=True, logging_level=logging.ERROR)
    handlers = _signal_handlers()
    try:
        if address:
            try:
                ray.init(address=address, **quiet)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise InputError(
                    f"cannot connect to the Ray cluster at address={address!r}: {exc}"
                ) from exc
            return
        # A throw-away local Ray: nothing leaves the machine, nothing is reported home.
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        with local.starting():
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                **quiet,
            )
    except SystemExit:
        # Ray's own SIGTERM handler, in place during ray.init, ends with sys.exit():
        # the signal goes on to this process's handler, as if it came a moment later.
        if signal.SIGTERM in handlers:
            signal.signal(signal.SIGTERM, handlers[signal.SIGTERM])
            signal.raise_signal(signal.SIGTERM)
        raise
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)


class _Actors:
    """The Ray transport of :func:`~lipgl.batch.schedule.schedule`: actors, one task each.

    :meth:`start` connects to Ray (or starts a local one) and waits for every actor
    to be up; :meth:`close` kills the actors and ends what it started.
    """

    plural = "Ray actors"

    def __init__(
        self,
        ray,
        outdir: Path,
        workers: int | None,
        threads: int | None,
        address: str | None,
        backend: str | None,
    ) -> None:
        self.ray, self.outdir, self.address, self.backend = ray, outdir, address, backend
        self.cores = _cores()
        self.workers = self.cores if workers is None and not address else workers
        self.threads = threads
        self.actors: list = []
        self.running: dict = {}  # object ref -> actor
        self.local: _LocalRay | None = None
        self.started = False  # connected here, so shut down (or disconnected) here
        self.actor_class = None

    def start(self, jobs: int) -> list:
        ray = self.ray
        if not ray.is_initialized():
            self.local = None if self.address else _LocalRay()
            _start(ray, self.address, max(1, min(self.workers or 1, jobs)), self.local)
            self.started = True
        self.actor_class = ray.remote(num_cpus=1)(RayWorker)
        if self.workers is None:
            self.workers = int(ray.cluster_resources().get("CPU", 1))
        count = max(1, min(int(self.workers), jobs))
        if self.threads is None:
            self.threads = 1 if self.address else max(1, self.cores // count)
        for _ in range(count):
            self.add()
        ray.get([a.ping.remote() for a in self.actors])
        return list(self.actors)

    def add(self):
        actor = self.actor_class.remote(str(self.outdir), self.threads, self.backend)
        self.actors.append(actor)
        return actor

    def up(self) -> bool:
        return True  # start() waited for every actor

    def send(self, actor, job: Job) -> None:
        self.running[actor.run.remote(job)] = actor

    def wait(self) -> Iterator[Event]:
        ready, _ = self.ray.wait(list(self.running), num_returns=1)
        for ref in ready:
            actor = self.running.pop(ref)
            try:
                event = (actor, "result", self.ray.get(ref))
            except self.ray.exceptions.RayActorError as exc:
                # The actor's process died (it is not killed at the end).
                self.actors.remove(actor)
                why = f"the Ray actor died while rendering: {describe_error(exc)}"
                event = (actor, "died", why)
            except self.ray.exceptions.RayError as exc:
                event = (actor, "failed", describe_error(exc))
            yield event

    def finish(self) -> None:
        pass  # the actors are killed by close()

    def stop(self, busy: Sequence) -> list[tuple[object, JobResult]]:
        """Cancel the running jobs; the results of those that finished meanwhile.

        A cancelled job stops at its next frame and removes its temporary file; after
        the grace period the actors are killed (:meth:`close`).
        """
        ray, running = self.ray, self.running
        for ref in running:
            try:
                ray.cancel(ref)
            except Exception:  # noqa: BLE001 - best effort while stopping
                pass
        done = []
        if running:
            done, _ = ray.wait(list(running), num_returns=len(running), timeout=_STOP_GRACE)
        finished = []
        for ref in done:
            try:
                result = ray.get(ref)
            except Exception:  # noqa: BLE001 - cancelled before it started, or the actor died
                result = None
            if isinstance(result, JobResult):
                finished.append((running.pop(ref), result))
        return finished

    def close(self) -> None:
        try:
            for actor in self.actors:
                self.ray.kill(actor)
            if self.started:
                self.ray.shutdown()
        finally:
            if self.local is not None:
                self.local.close()


@_sigterm_interrupts()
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
        actors stopped. SIGTERM stops the run in the same way, then goes on to the
        handler that was in place (see :func:`_sigterm_interrupts`).
    """
    ray = _import_ray()
    outdir = Path(outdir)
    actors = _Actors(ray, outdir, workers, threads, address, backend)
    schedule(jobs, actors, outdir, on_result, on_ready)
