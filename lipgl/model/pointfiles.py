"""Readers of the point files a base set can be imported from: iBUG ``.pts`` and CSV."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from lipgl.errors import BaseSetError

__all__ = ["read_pts", "read_points_csv"]


def read_pts(path: Path) -> np.ndarray:
    """Points of an iBUG ``.pts`` file as (n, 2), still in the file's 1-based pixels."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise BaseSetError(f"{path}: cannot read the .pts file ({e})") from e
    count = None
    body = None
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if text.startswith("n_points:"):
            try:
                count = int(text.split(":", 1)[1])
            except ValueError:
                raise BaseSetError(f"{path}, line {number}: bad n_points {text!r}") from None
        elif text == "{":
            body = number
            break
    if count is None or body is None:
        raise BaseSetError(f"{path}: not an iBUG .pts file (needs 'n_points: N' and '{{')")
    points = []
    for number in range(body + 1, len(lines) + 1):
        text = lines[number - 1].strip()
        if text == "}":
            break
        parts = text.split()
        try:
            if len(parts) != 2:
                raise ValueError
            points.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise BaseSetError(f"{path}, line {number}: expected 'x y', got {text!r}") from None
    else:
        raise BaseSetError(f"{path}: missing the closing '}}'")
    if len(points) != count:
        raise BaseSetError(f"{path}: n_points says {count} but {len(points)} points are listed")
    return np.array(points, dtype=np.float64).reshape(-1, 2)


def read_points_csv(path: Path, labels: list) -> list[np.ndarray]:
    """Points per label from a CSV with header ``label,point,x,y``: m arrays of (n, 2)."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
            header = rows and list(rows[0].keys())
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise BaseSetError(f"{path}: cannot read the CSV file ({e})") from e
    if not rows:
        raise BaseSetError(f"{path}: no data rows (expected a header label,point,x,y)")
    missing = {"label", "point", "x", "y"} - set(header)
    if missing:
        raise BaseSetError(
            f"{path}: missing column(s) {', '.join(sorted(missing))}; the header must "
            "include label,point,x,y"
        )
    table: dict[str, dict[int, tuple[float, float]]] = {label: {} for label in labels}
    for line, row in enumerate(rows, start=2):
        label = row["label"]
        if label not in table:
            raise BaseSetError(
                f"{path}, line {line}: label {label!r} is not one of {', '.join(labels)}"
            )
        try:
            i = int(row["point"])
            x, y = float(row["x"]), float(row["y"])
        except (TypeError, ValueError):
            raise BaseSetError(
                f"{path}, line {line}: point must be an integer and x, y numbers, got "
                f"{row['point']!r}, {row['x']!r}, {row['y']!r}"
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise BaseSetError(f"{path}, line {line}: base {label!r}, point {i} is not finite")
        if i in table[label]:
            raise BaseSetError(f"{path}, line {line}: base {label!r}, point {i} is listed twice")
        if i < 0:
            raise BaseSetError(f"{path}, line {line}: point index {i} is negative")
        table[label][i] = (x, y)
    points = []
    for label in labels:
        entries = table[label]
        if not entries:
            raise BaseSetError(f"{path}: no rows for base {label!r}")
        n = max(entries) + 1
        gaps = sorted(set(range(n)) - set(entries))
        if gaps:
            raise BaseSetError(
                f"{path}: base {label!r} lacks point {gaps[0]} (points 0..{n - 1} must all "
                "be listed)"
            )
        points.append(np.array([entries[i] for i in range(n)], dtype=np.float64))
    return points
