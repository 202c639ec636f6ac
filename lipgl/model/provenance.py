"""Where base images and tracks came from: the clip, the frame, the landmark scheme.

A base set made from a video records, per base, the clip and the frame it was
cut from; a track records the clip it was tracked on; both record the landmark
scheme of their points. lipgl uses this to leave the base frames out of an
evaluation of their own clip, to refuse points of another scheme, and to warn
when a track comes from another clip than the bases.

JSON forms (inside ``baseset.json`` and ``*.track.json``)::

    "scheme": {"name": "lipgl-mediapipe-48", "version": 1}    # or "custom"
    "source": {"clip": {"name": "s2.mpg", "path": "/data/s2.mpg", "bytes": 123456},
               "frame": 20, "time": 0.8}                       # per base
    "clip": {"name": "s2.mpg", "path": "/data/s2.mpg", "bytes": 123456}  # a track

A clip is identified by its file name and its size in bytes (the path is kept
as a hint for finding the file again, since base sets and tracks travel
between machines).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from lipgl.errors import InputError

__all__ = ["Scheme", "Clip", "FrameSource", "CUSTOM"]

CUSTOM = "custom"
"""The JSON value of the scheme of hand-marked points (no known scheme)."""


@dataclass(frozen=True)
class Scheme:
    """A named, versioned landmark scheme (which point is which).

    Attributes
    ----------
    name : str
        e.g. ``"lipgl-mediapipe-48"``.
    version : int
        Bumped whenever the points' meaning or order changes.
    """

    name: str
    version: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or self.name == CUSTOM:
            raise InputError(f"a scheme name must be a non-empty string, got {self.name!r}")
        if type(self.version) is not int or self.version < 1:
            raise InputError(f"a scheme version must be an int >= 1, got {self.version!r}")

    def __str__(self) -> str:
        return f"{self.name} v{self.version}"

    @classmethod
    def coerce(cls, value) -> Scheme | None:
        """A Scheme from a Scheme, a name (version 1), ``"custom"`` or None (-> None)."""
        if value is None or isinstance(value, Scheme):
            return value
        if value == CUSTOM:
            return None
        if isinstance(value, str):
            return cls(value)
        raise InputError(f"scheme must be a Scheme, a name or None, got {value!r}")

    def to_json(self) -> dict:
        return {"name": self.name, "version": self.version}

    @classmethod
    def from_json(cls, value, where: str, error: type[Exception]) -> Scheme | None:
        """Parse the JSON form; a bare name string (files of older lipgl) is version 1."""
        if value is None or value == CUSTOM:
            return None
        if isinstance(value, str) and value:
            return cls(value)
        if isinstance(value, dict) and set(value) <= {"name", "version"} and "name" in value:
            try:
                return cls(value["name"], value.get("version", 1))
            except InputError as exc:
                raise error(f'{where}: "scheme": {exc}') from None
        raise error(f'{where}: "scheme" must be {{"name": ..., "version": ...}} or "custom"')


@dataclass(frozen=True)
class Clip:
    """A video (or photo) file, identified by its name and size.

    Attributes
    ----------
    name : str
        The file name, without folders.
    path : str or None
        The absolute path it had when it was read (a hint; may not exist here).
    bytes : int or None
        Its size in bytes when it was read.
    """

    name: str
    path: str | None = None
    bytes: int | None = None

    @classmethod
    def of(cls, path: str | os.PathLike) -> Clip:
        """The Clip of an existing file."""
        p = Path(path)
        return cls(p.name, str(p.resolve()), p.stat().st_size)

    def matches(self, path: str | os.PathLike) -> bool:
        """Whether ``path`` is this clip: the same file name and size (the folder may differ)."""
        p = Path(path)
        try:
            size = p.stat().st_size
        except OSError:
            return False
        return p.name == self.name and (self.bytes is None or size == self.bytes)

    def same_as(self, other: Clip | None) -> bool:
        """Whether two records name the same file (name and size, when both know it)."""
        if other is None:
            return False
        sizes = self.bytes is None or other.bytes is None or self.bytes == other.bytes
        return self.name == other.name and sizes

    def to_json(self) -> dict:
        return {"name": self.name, "path": self.path, "bytes": self.bytes}

    @classmethod
    def from_json(cls, value, where: str, error: type[Exception]) -> Clip:
        if not isinstance(value, dict) or not isinstance(value.get("name"), str):
            raise error(f'{where}: a clip must be {{"name": ..., "path": ..., "bytes": ...}}')
        path, size = value.get("path"), value.get("bytes")
        if path is not None and not isinstance(path, str):
            raise error(f'{where}: clip "path" must be a string or null, got {path!r}')
        if size is not None and (type(size) is not int or size < 0):
            raise error(f'{where}: clip "bytes" must be an int >= 0 or null, got {size!r}')
        return cls(value["name"], path, size)


@dataclass(frozen=True)
class FrameSource:
    """Where one base image came from: a clip and, for a video, its frame.

    Attributes
    ----------
    clip : Clip
    frame : int or None
        Frame index in the clip (None for a photo).
    time : float or None
        Seconds from the clip's start to that frame (frame / fps).
    """

    clip: Clip
    frame: int | None = None
    time: float | None = None

    def __str__(self) -> str:
        if self.frame is None:
            return self.clip.name
        when = "" if self.time is None else f" ({self.time:.2f} s)"
        return f"{self.clip.name} frame {self.frame}{when}"

    def to_json(self) -> dict:
        return {"clip": self.clip.to_json(), "frame": self.frame, "time": self.time}

    @classmethod
    def from_json(cls, value, where: str, error: type[Exception]) -> FrameSource:
        if not isinstance(value, dict) or "clip" not in value:
            raise error(f'{where}: "source" must be {{"clip": ..., "frame": ..., "time": ...}}')
        clip = Clip.from_json(value["clip"], where, error)
        frame, time = value.get("frame"), value.get("time")
        if frame is not None and (type(frame) is not int or frame < 0):
            raise error(f'{where}: source "frame" must be an int >= 0 or null, got {frame!r}')
        if time is not None and (
            isinstance(time, bool) or not isinstance(time, int | float) or not math.isfinite(time)
        ):
            raise error(f'{where}: source "time" must be a number or null, got {time!r}')
        return cls(clip, frame, None if time is None else float(time))
