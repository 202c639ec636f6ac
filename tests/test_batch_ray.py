"""lipgl batch --engine ray, with a real local Ray: what it listens on, and what it leaves.

Each test runs ``lipgl batch ... --engine ray`` as a user does (``python -m lipgl``,
a session of its own) on a few demo clips, and samples, five times a second while it
runs, every process of the command (its descendants and its session: Ray's GCS,
raylet, agents, monitors and workers, and lipgl's watcher) and their listening
sockets (/proc/net/{tcp,tcp6,udp,udp6} by socket inode). Checked (issue #27):

- nothing the run started listens beyond loopback (a local batch run is not
  reachable from the network);
- no process of the run is alive 10 s after the command ended: after a normal end,
  after SIGTERM and SIGINT (exit 143 and 130, lipgl's lines only, no traceback and no
  stack dump of Ray's), and after the driver was killed outright (SIGKILL).

Ray's dashboard and runtime-env agents ignore SIGTERM and outlive a killed raylet:
these tests found them left running, listening, before lipgl ended them itself.
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from lipgl.demo import demo_dir
from lipgl.model.track import Track

pytest.importorskip("ray", reason="the Ray engine's tests need Ray: pip install '.[ray]'")
pytestmark = pytest.mark.skipif(
    not Path("/proc/net/tcp").is_file(), reason="reading processes and sockets needs Linux's /proc"
)

#: Seconds a process of the run may outlive the command (issue #27).
OUTLIVE = 10.0


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command name (state first); None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()


def _alive(pid: int, started: str) -> bool:
    """The process that started at ``started`` is still running (a zombie has ended)."""
    fields = _stat(pid)
    return fields is not None and fields[0] != "Z" and fields[19] == started


def _processes_of(root: int) -> dict[int, tuple[str, str]]:
    """Live processes in the session of ``root`` or below it: pid -> (start, command)."""
    table = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            fields = _stat(int(entry.name))
            if fields is not None and fields[0] != "Z":
                table[int(entry.name)] = fields
    ours = {pid for pid, f in table.items() if int(f[3]) == root} | {root}
    grown = True
    while grown:
        below = {pid for pid, f in table.items() if int(f[1]) in ours} - ours
        ours |= below
        grown = bool(below)
    found = {}
    for pid in ours & set(table):
        try:
            command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        found[pid] = (table[pid][19], command.decode(errors="replace").strip()[:120])
    return found


def _address(text: str, six: bool) -> str:
    """An address of /proc/net/* (hex, in the kernel's byte order) as text."""
    raw = bytes.fromhex(text)
    if six:
        raw = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
        return socket.inet_ntop(socket.AF_INET6, raw)
    return socket.inet_ntop(socket.AF_INET, raw[::-1])


def _listening_sockets() -> dict[int, tuple[str, str, int]]:
    """Every listening TCP and bound UDP socket: inode -> (protocol, address, port)."""
    found = {}
    for name in ("tcp", "tcp6", "udp", "udp6"):
        try:
            lines = Path(f"/proc/net/{name}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            # TCP: 0A is LISTEN; UDP: 07 (unconnected) is a socket that takes datagrams
            if cols[3] != ("0A" if name.startswith("tcp") else "07"):
                continue
            host, port = cols[1].split(":")
            found[int(cols[9])] = (name, _address(host, name.endswith("6")), int(port, 16))
    return found


def _sockets_of(pids) -> set[tuple[int, str, str, int]]:
    """(pid, protocol, address, port) of each listening socket the processes hold."""
    table = _listening_sockets()
    found = set()
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("socket:[") and int(target[8:-1]) in table:
                found.add((pid, *table[int(target[8:-1])]))
    return found


def _loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


@dataclass
class Run:
    """What a sampled ``lipgl batch`` did."""

    code: int
    stdout: str
    stderr: str
    out: Path
    processes: dict[int, tuple[str, str]] = field(default_factory=dict)  # pid -> start, cmd
    sockets: dict[tuple[int, str, str, int], str] = field(default_factory=dict)  # -> cmd
    ended: float = 0.0  # time.monotonic() when the command had ended

    def survivors(self) -> dict[int, str]:
        return {pid: cmd for pid, (t, cmd) in self.processes.items() if _alive(pid, t)}

    def wait_for_the_end(self) -> dict[int, str]:
        """The run's processes still alive OUTLIVE seconds after the command ended."""
        while self.survivors() and time.monotonic() < self.ended + OUTLIVE:
            time.sleep(0.2)
        left = self.survivors()
        for pid in left:  # this test's mess, not the next one's
            os.kill(pid, signal.SIGKILL)
        return left


def _manifest(folder: Path, count: int, frames: int) -> None:
    """``count`` face_a jobs of a ``frames``-frame track (the demo's, back and forth)."""
    track = Track.load(demo_dir() / "konnichiwa.track.json")
    points = np.concatenate([track.points, track.points[::-1]] * (1 + frames // track.T))
    Track(points[:frames], track.indices, track.fps, track.image_size).save(folder / "t.track.json")
    face = str(demo_dir() / "face_a")
    lines = [{"bases": face, "track": "t.track.json", "output": f"c{i}.mp4"} for i in range(count)]
    (folder / "m.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n")


def _batch(
    folder: Path, send: signal.Signals | None = None, group: bool = False, *more: str
) -> Run:
    """Run ``lipgl batch m.jsonl --engine ray --jobs 2 MORE`` in ``folder``, sampling it.

    ``send``: the signal the command gets half a second after its first result (with
    ``group``, its whole process group gets it, as from a terminal's Ctrl-C).
    """
    out = folder / "out"
    args = [sys.executable, "-m", "lipgl", "batch", "m.jsonl", "-o", str(out)]
    args += ["--engine", "ray", "--jobs", "2", "--preset", "ultrafast", *more]
    proc = subprocess.Popen(
        args, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    run = Run(0, "", "", out)
    results = out / "results.jsonl"
    first = None
    deadline = time.monotonic() + 240
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            found = _processes_of(proc.pid)
            run.processes.update(found)
            for s in _sockets_of(found):
                run.sockets.setdefault(s, found[s[0]][1])
            if send is not None and first is None and results.is_file() and results.read_text():
                first = time.monotonic()
            if send is not None and first is not None and time.monotonic() > first + 0.5:
                if group:
                    os.killpg(proc.pid, send)
                else:
                    proc.send_signal(send)  # to the command only, as kill(1) does
                send = None
            time.sleep(0.2)
        run.stdout, run.stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    run.ended = time.monotonic()
    run.code = proc.returncode
    return run


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Run:
    """A run of three short clips to its end."""
    folder = tmp_path_factory.mktemp("ray-run")
    _manifest(folder, 3, frames=8)
    run = _batch(folder)
    assert run.code == 0, run.stderr
    assert "3 done, 0 failed, 0 skipped" in run.stdout, run.stdout + run.stderr
    return run


def test_a_ray_run_listens_on_loopback_only(finished: Run) -> None:
    listening = {s[0] for s in finished.sockets}
    # The sampling saw the servers: the driver's own, and the GCS', raylet's, workers' ...
    assert finished.processes and len(listening) >= 4, finished.sockets
    outside = {s: cmd for s, cmd in finished.sockets.items() if not _loopback(s[2])}
    assert not outside, f"listening beyond loopback: {outside}"


def test_nothing_of_a_ray_run_outlives_it(finished: Run) -> None:
    assert len(finished.processes) >= 5, finished.processes  # GCS, raylet, agents, workers
    assert not finished.wait_for_the_end(), f"left running after {OUTLIVE:g} s"


@pytest.mark.parametrize(
    ("send", "group", "code", "line"),
    [
        (signal.SIGTERM, False, 143, "lipgl: terminated"),
        (signal.SIGINT, True, 130, "lipgl: interrupted"),  # a terminal's Ctrl-C
        (signal.SIGKILL, False, -9, None),  # the driver dies
    ],
    ids=["SIGTERM", "SIGINT", "SIGKILL"],
)
def test_a_stopped_ray_run_leaves_nothing_running(tmp_path, send, group, code, line) -> None:
    # Long clips, so that the signal lands while videos are being written.
    _manifest(tmp_path, 6, frames=200)
    run = _batch(tmp_path, send, group)
    left = run.wait_for_the_end()
    assert run.code == code, run.stderr
    if line is not None:
        lines = run.stderr.splitlines()
        # lipgl's lines only: no traceback, no Ray stack dump ("*** SIGTERM received")
        assert lines and lines[-1] == line, run.stderr
        assert all(text.startswith("lipgl") for text in lines), run.stderr
        assert not [p for p in run.out.rglob("*") if ".partial-" in p.name]
        done = [json.loads(x) for x in (run.out / "results.jsonl").read_text().splitlines()]
        assert 1 <= len(done) < 6 and {r["status"] for r in done} == {"done"}
    assert not left, f"left running {OUTLIVE:g} s after {send.name}: {left}"


def test_a_cluster_is_left_running_by_runs_on_it_and_beside_it(tmp_path) -> None:
    """``--address``: the run joins a Ray it did not start, and stops none of it.

    Without ``--address`` the run starts a Ray of its own even with that cluster
    there (``ray.init()`` alone would join the last one ``ray start`` named), and
    ends its own only.
    """
    import ray

    with socket.socket() as s:
        s.bind(("", 0))
        port = s.getsockname()[1]
    host = ray.util.get_node_ip_address()  # where `ray start` puts its GCS
    head = subprocess.Popen(
        [str(Path(sys.executable).with_name("ray")), "start", "--head", f"--port={port}",
         "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats", "--block"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        cluster: dict = {}
        while head.poll() is None and time.monotonic() < deadline:
            cluster = _processes_of(head.pid)
            if any(s[3] == port for s in _sockets_of(cluster)):
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"the Ray cluster did not start (exit status {head.poll()})")
        time.sleep(2)  # its agents too
        cluster = _processes_of(head.pid)
        _manifest(tmp_path, 3, frames=8)
        run = _batch(tmp_path, None, False, "--address", f"{host}:{port}")
        assert run.code == 0, run.stderr
        assert "3 done, 0 failed, 0 skipped" in run.stdout, run.stdout + run.stderr
        time.sleep(2)
        stopped = {pid: cmd for pid, (t, cmd) in cluster.items() if not _alive(pid, t)}
        assert not stopped, f"the run stopped processes of the cluster: {stopped}"
        # The driver alone was the command's: no Ray of its own, and no watcher.
        assert len(run.processes) == 1, run.processes
        beside = tmp_path / "beside"
        beside.mkdir()
        _manifest(beside, 2, frames=8)
        run = _batch(beside)
        assert run.code == 0, run.stderr
        assert "2 done, 0 failed, 0 skipped" in run.stdout, run.stdout + run.stderr
        assert len(run.processes) >= 5 and not set(run.processes) & set(cluster)
        assert not run.wait_for_the_end()
        stopped = {pid: cmd for pid, (t, cmd) in cluster.items() if not _alive(pid, t)}
        assert not stopped, f"the local run stopped processes of the cluster: {stopped}"
    finally:
        head.send_signal(signal.SIGTERM)  # `ray start --block` stops its node
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        time.sleep(1)
        for pid in _processes_of(head.pid):  # and what outlives it: its agents
            if pid != head.pid:
                os.kill(pid, signal.SIGKILL)
        # `ray start` names its cluster there for later ray.init() calls; `ray stop` would
        # remove it (and stop every Ray of this machine's user).
        current = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
        with contextlib.suppress(OSError):
            if current.read_text().strip() == f"{host}:{port}":
                current.unlink()
