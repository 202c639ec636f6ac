"""Helpers shared by the benchmark scripts: machine description, JSON output, tables."""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from lipgl._io import atomic_write_text

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, else platform.processor()."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def package_versions(names: Sequence[str]) -> dict[str, str]:
    """Installed versions of ``names`` (``"missing"`` for those not installed)."""
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def loadavg() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (how busy the machine was)."""
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def machine_info(gl_info: dict | None = None, loadavg_at_start: list | None = None) -> dict:
    """What the numbers were measured on.

    Parameters
    ----------
    gl_info : dict, optional
        ``ctx.info`` of a moderngl context; its renderer / vendor / version strings
        are recorded.
    loadavg_at_start : list, optional
        :func:`loadavg` taken when the measurements began; the end is taken now.
    """
    info = {
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "platform": platform.platform(),
        "loadavg_at_start": loadavg_at_start,
        "loadavg_at_end": loadavg(),
        # llvmpipe's rasteriser threads (default: one per CPU).
        "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
        "versions": package_versions(
            [
                "lipgl",
                "numpy",
                "moderngl",
                "glcontext",
                "opencv-python-headless",
                "scikit-image",
                "av",
            ]
        ),
    }
    if gl_info is not None:
        for key in ("GL_RENDERER", "GL_VENDOR", "GL_VERSION"):
            info[key] = gl_info.get(key, "?")
    return info


def now_iso() -> str:
    return datetime.now(timezone.utc).replace(microsecond=0).isoformat()


def write_json_atomic(path: Path, data: dict) -> Path:
    """Write ``data`` as JSON to ``path``, all-or-nothing (lipgl's one writer)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def summary(times_s: Sequence[float]) -> dict:
    """Median, min, max and count of per-frame times, in milliseconds and fps."""
    med = statistics.median(times_s)
    return {
        "frames": len(times_s),
        "median_ms": med * 1e3,
        "min_ms": min(times_s) * 1e3,
        "max_ms": max(times_s) * 1e3,
        "fps": 1.0 / med if med > 0 else float("inf"),
    }


def timed(fn: Callable[[], object]) -> float:
    """Seconds one call of ``fn`` takes (perf_counter)."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def table(
    headers: Sequence[str], rows: Sequence[Sequence[object]], align_left: bool = False
) -> str:
    """A GitHub-markdown table (also readable on a terminal); numbers right-aligned."""
    cells = [[str(h) for h in headers]] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["| " + " | ".join(c.ljust(w) for c, w in zip(cells[0], widths, strict=True)) + " |"]
    lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in cells[1:]:
        cells_row = (
            c.ljust(w) if align_left else c.rjust(w) for c, w in zip(r, widths, strict=True)
        )
        lines.append("| " + " | ".join(cells_row) + " |")
    return "\n".join(lines)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        if value != value:  # NaN
            return "-"
        if abs(value) >= 100:
            return f"{value:.0f}"
        if abs(value) >= 10:
            return f"{value:.1f}"
        return f"{value:.2f}"
    if value is None:
        return "-"
    return str(value)


def command_line() -> str:
    """The command that ran this script, as a user would type it."""
    script = Path(sys.argv[0])
    try:
        script = script.resolve().relative_to(Path.cwd())
    except ValueError:
        pass
    return " ".join(["python", str(script), *sys.argv[1:]])
