"""Tracking many clips at once: a folder of clips to a folder of tracks (``lipgl track``).

A data set (lip-reading clips, a speaker's sessions) is tracked in one call: each
clip becomes ``OUTDIR/STEM.track.json``. The names are settled and checked before
any clip is tracked (two clips of one stem, an output that is an input), and a
clip that fails is reported with its reason while the others go on.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lipgl._io import check_output
from lipgl.errors import InputError, LipglError
from lipgl.realface.landmarks import track_video

__all__ = ["CLIP_SUFFIXES", "TrackedClip", "clips_in", "track_clips", "track_names"]

#: Suffixes taken as clips when a folder is given (others, such as .json, are left).
CLIP_SUFFIXES = (".mp4", ".m4v", ".mov", ".mkv", ".avi", ".mpg", ".mpeg", ".flv", ".webm")


@dataclass(frozen=True)
class TrackedClip:
    """How one clip of :func:`track_clips` ended.

    Attributes
    ----------
    clip, output : Path
        The clip and its track file.
    frames : int
        Frames in the track (0 when it failed).
    missing : tuple of int
        Frames without a face, interpolated.
    error : str or None
        Why it failed (None: written).
    """

    clip: Path
    output: Path
    frames: int = 0
    missing: tuple[int, ...] = ()
    error: str | None = None


def clips_in(paths: Sequence[str | os.PathLike]) -> list[Path]:
    """The clips named: files as given, a folder as its clips (sorted, not recursive).

    Raises
    ------
    InputError
        A path that does not exist, or a folder without clips.
    """
    clips: list[Path] = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix.lower() in CLIP_SUFFIXES)
            if not found:
                raise InputError(
                    f"{str(path)!r} holds no clips (files ending in {' '.join(CLIP_SUFFIXES)})"
                )
            clips += [p for p in found if p.is_file()]
        elif path.is_file():
            clips.append(path)
        else:
            raise InputError(f"{str(path)!r}: no such clip or folder")
    return clips


def track_names(clips: Sequence[Path], outdir: str | os.PathLike) -> list[Path]:
    """Each clip's track file, ``OUTDIR/STEM.track.json``, checked before any tracking.

    Raises
    ------
    InputError
        Two clips of one stem (their tracks would collide), a clip named twice, or
        a track file that would replace a clip.
    """
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{str(outdir)!r} is a file; tracks of several clips go into a folder")
    seen: dict[str, Path] = {}
    outputs = []
    for clip in clips:
        if clip.stem in seen:
            raise InputError(
                f"{str(seen[clip.stem])!r} and {str(clip)!r} would both be tracked to "
                f"{clip.stem}.track.json: rename one, or track them into two folders"
            )
        seen[clip.stem] = clip
        outputs.append(check_output(outdir / f"{clip.stem}.track.json", inputs=clips))
    return outputs


def track_clips(
    clips: Sequence[str | os.PathLike],
    outdir: str | os.PathLike,
    *,
    max_gap: int = 5,
    step: int = 1,
    max_frames: int | None = None,
    progress: Callable[[Path], Callable[[int, int], None] | None] | None = None,
    on_clip: Callable[[TrackedClip], None] | None = None,
) -> list[TrackedClip]:
    """Track every clip into ``outdir`` (made if missing), one track file each.

    Parameters
    ----------
    clips : sequence of path
        Clips (see :func:`clips_in` for folders).
    outdir : path
        Where ``STEM.track.json`` goes for each clip; existing tracks are replaced.
    max_gap, step, max_frames :
        As for :func:`~lipgl.realface.landmarks.track_video`.
    progress : callable(clip) -> progress callable, optional
        Gives each clip's ``track_video`` progress callback.
    on_clip : callable(TrackedClip), optional
        Called as each clip ends (written or failed).

    Returns
    -------
    list of TrackedClip
        In the order of ``clips``. A clip that fails (no face, unreadable) is
        reported with its error; the others are still tracked.
    """
    clips = [Path(c) for c in clips]
    outputs = track_names(clips, outdir)
    Path(outdir).mkdir(parents=True, exist_ok=True)
    done = []
    for clip, output in zip(clips, outputs, strict=True):
        try:
            result = track_video(
                clip,
                max_gap=max_gap,
                step=step,
                max_frames=max_frames,
                progress=progress(clip) if progress else None,
            )
            result.track.save(output)
        except LipglError as exc:
            ended = TrackedClip(clip, output, error=str(exc))
        else:
            ended = TrackedClip(clip, output, result.track.T, tuple(result.missing))
        done.append(ended)
        if on_clip is not None:
            on_clip(ended)
    return done
