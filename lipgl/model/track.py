"""Sample points per frame: the tracked subset of the base points (Sec. 3).

A :class:`Track` holds T frames of p tracked points, which of the base set's n
points each tracked column is, and the frame rate. JSON format
(``Track.save`` / ``Track.load``)::

    {
      "format": "lipgl-track",
      "version": 1,
      "fps": 25.0,
      "indices": [i_1, ..., i_p],
      "frames": [[[x, y], ... p ...], ... T ...],
      "image_size": [W, H],         # optional: the frame size the points were measured in
      "scheme": {"name": "lipgl-mediapipe-48", "version": 1},  # optional, or "custom"
      "clip": {"name": "s2.mpg", "path": "/data/s2.mpg", "bytes": 123456}  # optional
    }

``scheme`` and ``clip`` are provenance (:mod:`lipgl.model.provenance`): which
points the columns are, and which video they were tracked on.

Coordinates follow lipgl's pixel convention (x right, y down, origin at the
top-left corner, pixel (r, c) centred at (c + 0.5, r + 0.5)).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lipgl._checks import check_fps, json_int, json_numbers, json_size
from lipgl._io import atomic_write_text, read_text_file
from lipgl.errors import InputError, TrackError
from lipgl.model.provenance import Clip, Scheme

__all__ = ["Track", "FORMAT", "VERSION"]

FORMAT = "lipgl-track"
VERSION = 1


@dataclass(frozen=True, eq=False)
class Track:
    """Tracked points per frame.

    Parameters
    ----------
    points : (T, p, 2) float
        Positions (x, y) in pixels, T >= 1 frames, p >= 1 points, all finite.
    indices : (p,) int
        Which of the n base points each column is; unique, >= 0.
    fps : float
        Frames per second, > 0.
    image_size : (W, H) or None
        Frame size the points were measured in, if known.
    scheme : Scheme, str or None
        The landmark scheme of the points (None: unknown or hand-marked).
    clip : Clip or None
        The video the points were tracked on, if known.

    Raises
    ------
    TrackError
        The message names the frame and point (column) at fault.
    """

    points: np.ndarray
    indices: np.ndarray
    fps: float
    image_size: tuple[int, int] | None = None
    scheme: Scheme | None = None
    clip: Clip | None = None

    def __post_init__(self) -> None:
        try:
            pts = np.array(self.points, dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as e:
            raise TrackError(f"track points are not an array of numbers ({e})") from None
        if pts.ndim != 3 or pts.shape[2] != 2 or pts.shape[0] < 1 or pts.shape[1] < 1:
            raise TrackError(
                f"track points have shape {pts.shape}; expected (T, p, 2) with T >= 1 frames "
                "and p >= 1 points"
            )
        bad = np.argwhere(~np.isfinite(pts).all(axis=2))
        if bad.size:
            t, i = (int(v) for v in bad[0])
            raise TrackError(
                f"frame {t}, point {i}: coordinates {tuple(pts[t, i])} are not finite "
                f"(NaN or inf; {len(bad)} such value(s)); fill or drop lost frames first"
            )
        try:
            idx = np.array(self.indices)
        except (TypeError, ValueError, OverflowError) as e:
            raise TrackError(f"indices are not a list of point numbers ({e})") from None
        if idx.dtype == np.bool_:
            raise TrackError(f"indices must be integer point numbers, got {idx.tolist()}")
        if idx.ndim != 1 or len(idx) != pts.shape[1]:
            raise TrackError(
                f"indices have shape {idx.shape}; expected ({pts.shape[1]},), one per tracked point"
            )
        if not np.issubdtype(idx.dtype, np.integer):
            if not np.issubdtype(idx.dtype, np.floating) or not np.all(idx == np.round(idx)):
                raise TrackError(f"indices must be integer point numbers, got {idx.tolist()}")
        if idx.size and np.abs(idx).max() >= 2**62:  # beyond int64 once cast: a wrong file
            raise TrackError(f"point index {idx[np.argmax(np.abs(idx))].item()!r} is out of range")
        idx = idx.astype(np.int64)
        neg = np.flatnonzero(idx < 0)
        if neg.size:
            raise TrackError(f"column {int(neg[0])}: point index {int(idx[neg[0]])} is negative")
        uniq, counts = np.unique(idx, return_counts=True)
        if (counts > 1).any():
            dup = int(uniq[counts > 1][0])
            raise TrackError(
                f"point index {dup} appears in columns {np.flatnonzero(idx == dup).tolist()}; "
                "each base point may be tracked once"
            )
        fps = check_fps(self.fps, "fps", TrackError)
        size = self.image_size
        if size is not None:
            size = json_size(
                list(size) if isinstance(size, tuple) else size, "image_size", TrackError
            )
        pts.setflags(write=False)
        idx.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "indices", idx)
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "image_size", size)
        try:
            object.__setattr__(self, "scheme", Scheme.coerce(self.scheme))
        except InputError as exc:
            raise TrackError(str(exc)) from None
        if self.clip is not None and not isinstance(self.clip, Clip):
            raise TrackError(f"clip must be a Clip or None, got {self.clip!r}")

    @property
    def T(self) -> int:  # noqa: N802  (the paper's and the contract's name)
        """Number of frames."""
        return self.points.shape[0]

    @property
    def p(self) -> int:
        """Number of tracked points per frame."""
        return self.points.shape[1]

    @property
    def duration(self) -> float:
        """Length in seconds, T / fps."""
        return self.T / self.fps

    def __len__(self) -> int:
        return self.T

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Track):
            return NotImplemented
        return (
            self.fps == other.fps
            and self.image_size == other.image_size
            and np.array_equal(self.indices, other.indices)
            and np.array_equal(self.points, other.points)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Track(T={self.T}, p={self.p}, fps={self.fps:g}, image_size={self.image_size})"

    @classmethod
    def from_shapes(
        cls,
        shapes: np.ndarray,
        indices: Sequence[int] | np.ndarray,
        fps: float,
        image_size: tuple[int, int] | None = None,
    ) -> Track:
        """A track that follows ``indices`` of full shapes.

        Parameters
        ----------
        shapes : (T, n, 2) float
        indices : (p,) int
        fps : float
        """
        try:
            shapes = np.asarray(shapes, dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as e:
            raise TrackError(f"shapes are not an array of numbers ({e})") from None
        idx = np.asarray(indices)
        if shapes.ndim != 3 or shapes.shape[2] != 2:
            raise TrackError(f"shapes have shape {shapes.shape}; expected (T, n, 2)")
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
            raise TrackError(f"indices must be a (p,) integer array, got {idx!r}")
        bad = np.flatnonzero((idx < 0) | (idx >= shapes.shape[1]))
        if bad.size:
            raise TrackError(
                f"column {int(bad[0])}: point index {int(idx[bad[0]])} is out of range "
                f"0..{shapes.shape[1] - 1}"
            )
        return cls(shapes[:, idx], idx, fps, image_size)

    def check_baseset(self, baseset, allow_other_size: bool = False) -> None:
        """Check that this track can drive ``baseset``.

        Parameters
        ----------
        baseset : lipgl.BaseSet
        allow_other_size : bool
            Accept a track measured in a frame of another size (fit with
            ``align=True`` then).

        Raises
        ------
        TrackError
            An index not below the base set's n (column named), or an
            ``image_size`` that differs from the base images' size.
        TrackError
            Points of another landmark scheme than the base set's (both known).
        """
        theirs = getattr(baseset, "scheme", None)
        if self.scheme is not None and theirs is not None and self.scheme != theirs:
            raise TrackError(
                f"the track's points follow the landmark scheme {self.scheme}, the base "
                f"set's {theirs}: track the clip again with lipgl track, or make the bases "
                "with lipgl bases"
            )
        bad = np.flatnonzero(self.indices >= baseset.n)
        if bad.size:
            raise TrackError(
                f"column {int(bad[0])} tracks point {int(self.indices[bad[0]])}, but the base "
                f"set has points 0..{baseset.n - 1}; the track was made for another base set"
            )
        if self.image_size is not None and not allow_other_size:
            if tuple(self.image_size) != tuple(baseset.size):
                w, h = self.image_size
                raise TrackError(
                    f"the track was measured in {w}x{h} frames but the base images are "
                    f"{baseset.width}x{baseset.height}; fit with align=True to map "
                    "the sample frame onto the base frame"
                )

    @classmethod
    def load(cls, path: str | os.PathLike) -> Track:
        """Read a track JSON file (format in the module docstring).

        Raises
        ------
        TrackError
            Missing file, bad JSON, wrong format or version, invalid data; the
            message starts with the file's path.
        """
        path = Path(path)
        try:
            doc = json.loads(read_text_file(path))
        except FileNotFoundError:
            raise TrackError(f"{path}: no such track file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
            raise TrackError(f"{path}: cannot read it as JSON ({e})") from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise TrackError(f'{path}: not a lipgl track (expected "format": "{FORMAT}")')
        if type(doc.get("version")) is not int or doc["version"] != VERSION:
            raise TrackError(
                f"{path}: unsupported version {doc.get('version')!r}; this lipgl reads "
                f"version {VERSION}"
            )
        missing = [key for key in ("fps", "indices", "frames") if key not in doc]
        if missing:
            raise TrackError(f"{path}: missing {', '.join(missing)}")
        try:
            frames = json_numbers(doc["frames"], '"frames"', TrackError)
            indices = [json_int(i, '"indices"', TrackError) for i in _json_list(doc["indices"])]
            size = doc.get("image_size")
            size = None if size is None else json_size(size, '"image_size"', TrackError)
            scheme = Scheme.from_json(doc.get("scheme"), "track", TrackError)
            clip = doc.get("clip")
            clip = None if clip is None else Clip.from_json(clip, '"clip"', TrackError)
            return cls(frames, np.array(indices, dtype=np.int64), doc["fps"], size, scheme, clip)
        except TrackError as e:
            raise TrackError(f"{path}: {e}") from None

    def save(self, path: str | os.PathLike) -> Path:
        """Write the track as JSON, atomically (temporary file, then rename).

        Returns
        -------
        Path
        """
        path = Path(path)
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "fps": self.fps,
            "indices": self.indices.tolist(),
            "frames": self.points.tolist(),
        }
        if self.image_size is not None:
            doc["image_size"] = list(self.image_size)
        doc["scheme"] = "custom" if self.scheme is None else self.scheme.to_json()
        if self.clip is not None:
            doc["clip"] = self.clip.to_json()
        return atomic_write_text(path, json.dumps(doc) + "\n")


def _json_list(value: object) -> list:
    if not isinstance(value, list):
        raise TrackError(f'"indices" must be a list of point numbers, got {type(value).__name__}')
    return value
