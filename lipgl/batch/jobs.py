"""Running one job in a worker, with the worker's cache of Synthesizers; handing jobs out.

A worker (a local process or a Ray actor) keeps a :class:`JobRunner` for its
whole life: the Synthesizers it has made (a GL context, the base images uploaded
as a texture array, the shaders compiled) are reused by every later job on the
same base set and options, so a clip costs its frames, not the start-up.
:class:`JobQueue` hands each idle worker the next job of the base set it
already holds, so jobs stay grouped by base set across workers.

Every job's frames come from the same code whatever runs it (engine, worker
count, order): the track or the speech (:func:`lipgl.speech.inputs.speech_driver`,
as ``lipgl speak`` makes it) is rendered by :class:`~lipgl.synth.Synthesizer`
and encoded by :func:`~lipgl.video.write_video`, or dubbed into footage by
:func:`lipgl.dub.run.dub` as ``lipgl dub`` does, so the same manifest gives the
same frames.

Sound: ``options.audio`` when given; else a speech job's speech, and a track
job's recorded clip (``Track.clip``) where that file is still there and is the
clip the track records (a warning in the results otherwise); with
``options.mute`` none.
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from lipgl._temps import work_folder
from lipgl.batch.manifest import Job
from lipgl.drive.base import Resampled
from lipgl.drive.choose import (
    track_driver,
)
from lipgl.dub.run import check_scheme, dub, mouth_driver
from lipgl.errors import InputError, LipglError, LipglWarning, TrackError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.overlay import recorded_clip
from lipgl.settings import Settings
from lipgl.speech.cues import DAT_FPS
from lipgl.speech.driver import SpeechDriver
from lipgl.speech.inputs import speech_driver
from lipgl.speech.learn import visemes_for
from lipgl.speech.visemes import load_map
from lipgl.synth import Synthesizer
from lipgl.video import probe, write_video

__all__ = [
    "JobQueue",
    "JobResult",
    "JobRunner",
    "JobStopped",
    "describe_error",
    "remove_partials",
]


#: The options of a footage job that are lipgl.dub.run.dub's parameters of the same names.
_DUB_OPTIONS = ("loop", "power", "crf", "preset", "track_every", "force")


class JobStopped(BaseException):
    """A running job was asked to stop (the run is being interrupted); nothing was written.

    A BaseException, like KeyboardInterrupt: it passes every ``except Exception``
    and the video writer's clean-up removes the temporary file on the way out.
    """


@dataclass(frozen=True)
class JobResult:
    """What became of one job; one line of the results file (:meth:`record`).

    Attributes
    ----------
    id : str
        The job's id.
    line : int
        Its manifest line.
    status : {"done", "failed", "skipped"}
        ``skipped``: the output existed from an earlier run.
    output : str
        The video, relative to the output folder.
    frames : int
        Frames written (0 unless done).
    seconds : float
        Time the worker spent on the job (loading, fitting, rendering, encoding).
    error : str or None
        One line: why the job failed.
    warnings : tuple of str
        lipgl's warnings while the job ran (e.g. a lowered k), each once.
    """

    id: str
    line: int
    status: str
    output: str
    frames: int = 0
    seconds: float = 0.0
    error: str | None = None
    warnings: tuple[str, ...] = ()

    def record(self) -> dict[str, Any]:
        """The JSON object written to the results file."""
        out: dict[str, Any] = {
            "id": self.id,
            "line": self.line,
            "status": self.status,
            "output": self.output,
            "frames": self.frames,
            "seconds": round(self.seconds, 4),
            "error": self.error,
        }
        if self.warnings:
            out["warnings"] = list(self.warnings)
        out["finished"] = datetime.now(timezone.utc).replace(microsecond=0).isoformat()
        return out

    @classmethod
    def failed(cls, job: Job, error: str, seconds: float = 0.0) -> JobResult:
        """A failed result of ``job`` that no worker could report (a dead worker)."""
        return cls(job.id, job.line, "failed", job.output, seconds=seconds, error=error)


def describe_error(exc: BaseException) -> str:
    """One line for the results file: lipgl's and the OS's messages as they are, others typed."""
    text = " ".join(str(exc).split())
    if isinstance(exc, (LipglError, OSError)):
        return f"{type(exc).__name__}: {text}"
    return f"{type(exc).__name__}: {text} (an internal error)"


class JobRunner:
    """Run jobs one after another in one process, reusing Synthesizers.

    Parameters
    ----------
    outdir : path
        The folder the jobs' outputs are relative to.
    cache_size : int
        Synthesizers (one GL context each) kept alive; the least recently used is
        closed beyond that. A manifest usually has few base sets, and the queue
        keeps a worker on one base set as long as it has jobs.
    backend : str, optional
        moderngl backend for the renderers.
    stop : callable() -> bool, optional
        Asked before every frame; when it returns True the job raises
        :class:`JobStopped` (a Ray actor's task cannot be interrupted otherwise).
    """

    def __init__(
        self,
        outdir: str | os.PathLike,
        cache_size: int = 4,
        backend: str | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> None:
        self.outdir = Path(outdir)
        self._stop = stop
        self.cache_size = max(1, int(cache_size))
        self.backend = backend
        self._synths: OrderedDict[tuple, Synthesizer] = OrderedDict()
        self._loaded: OrderedDict[Path, BaseSet] = OrderedDict()
        self.contexts_made = 0  # how many Synthesizers were built (for tests and stats)

    def _synthesizer(self, job: Job, baseset: BaseSet | None = None) -> Synthesizer:
        """The Synthesizer that draws ``job``: one per base set drawn, size and power.

        ``baseset``: the base set to draw, where the job's driver chose it
        (relabelled for ``transfer: "match"``); default the job's own bases.
        """
        o = job.options
        key = (job.bases, o.transfer_from, o.transfer, o.size, o.power)
        synth = self._synths.get(key)
        if synth is not None:
            self._synths.move_to_end(key)
            return synth
        baseset = self._load(job.bases) if baseset is None else baseset
        synth = Synthesizer(
            baseset, settings=self._settings(job), size=o.size, backend=self.backend
        )
        self._synths[key] = synth
        self.contexts_made += 1
        while len(self._synths) > self.cache_size:
            _, old = self._synths.popitem(last=False)
            old.close()
        return synth

    @staticmethod
    def _settings(job: Job) -> Settings:
        """The job's synthesis settings; ``align`` unset is the tool's (stable points)."""
        o = job.options
        return Settings(
            method=o.method, power=o.power, align=o.align is not False, smooth=o.smooth, k=o.k
        )

    def _drop(self, job: Job) -> None:
        """Close the Synthesizers of ``job``'s base set: after a failure, start afresh."""
        for key in [k for k in self._synths if (k[0], k[1]) == job.group]:
            self._synths.pop(key).close()
        for folder in job.group:  # read afresh too (a base set mended on disk, say)
            if folder is not None:
                self._loaded.pop(Path(folder), None)

    def run(self, job: Job) -> JobResult:
        """Render ``job`` to its output; any ``Exception`` becomes a failed result.

        KeyboardInterrupt and SystemExit pass through (the video's temporary file
        is removed on the way: nothing half-written is left).
        """
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                frames = self._render(job)
            except Exception as exc:  # one failing job never stops the worker
                self._drop(job)
                error = describe_error(exc)
                status, frames = "failed", 0
            else:
                error, status = None, "done"
        notes = tuple(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
        return JobResult(
            job.id,
            job.line,
            status,
            job.output,
            frames=frames,
            seconds=time.perf_counter() - start,
            error=error,
            warnings=notes,
        )

    def _render(self, job: Job) -> int:
        if job.footage is not None:
            return self._dub(job)
        if job.track is None:
            return self._speak(job)
        o = job.options
        track = Track.load(job.track)
        baseset, source = self._bases(job)
        try:  # the same decision as lipgl render's: fitted, retargeted, or carried by label
            target, drive, _ = track_driver(
                track, baseset, source, o.transfer, self._settings(job), fit_align=o.align is True
            )
        except TrackError as exc:
            raise TrackError(f"{job.track}: {exc}") from None
        synth = self._synthesizer(job, target)
        output = self.outdir / job.output
        output.parent.mkdir(parents=True, exist_ok=True)
        fps = o.fps or track.fps
        if fps != track.fps:  # the same time, sampled at the job's fps (as lipgl render)
            drive = Resampled(drive, fps)
        sound = self._sound(job, self._clip_sound(job, track, output))
        motion = synth.motion(drive)
        frames = synth.frames(motion)
        if self._stop is not None:
            frames = self._stoppable(frames)
        write_video(output, frames, fps=fps, crf=o.crf, preset=o.preset, audio=sound)
        return motion.T

    def _bases(self, job: Job) -> tuple[BaseSet, BaseSet | None]:
        """The job's base set and the one its track was made on (None: none given)."""
        source = job.options.transfer_from
        return self._load(job.bases), None if source is None else self._load(source)

    def _load(self, folder) -> BaseSet:
        """A base set, read once while it is among the recently used (as the Synthesizers)."""
        folder = Path(folder)
        baseset = self._loaded.pop(folder, None)
        if baseset is None:
            baseset = BaseSet.load(folder)
        self._loaded[folder] = baseset
        while len(self._loaded) > 2 * self.cache_size:  # a job reads two: bases and source
            self._loaded.popitem(last=False)
        return baseset

    def _speak(self, job: Job) -> int:
        """A speech job, as ``lipgl speak`` renders it (its speech the sound)."""
        o = job.options
        synth = self._synthesizer(job)
        output = self.outdir / job.output
        with self._work(job) as work:
            driver = self._speech(job, work, fps=o.fps or 25.0)
            frames = synth.frames(driver)
            output.parent.mkdir(parents=True, exist_ok=True)
            if self._stop is not None:
                frames = self._stoppable(frames)
            write_video(
                output,
                frames,
                fps=driver.fps,
                crf=o.crf,
                preset=o.preset,
                audio=self._sound(job, driver.audio),
            )
        return driver.frame_count

    def _dub(self, job: Job) -> int:
        """A footage job, as ``lipgl dub`` makes it: only the mouth rendered, pasted."""
        o = job.options
        output = self.outdir / job.output
        baseset = BaseSet.load(job.bases)
        check_scheme(baseset)
        with self._work(job) as work:
            if job.track is not None:
                track = Track.load(job.track)
                driver = mouth_driver(track, baseset, retarget=o.retarget)
                sound = self._sound(job, self._clip_sound(job, track, output))
            else:
                # Bases made from this footage (B0..) have no visemes yet: the footage is
                # the same person (dub checks), so they are learnt from its own sound.
                mapping = load_map(o.map) if o.map is not None else None
                visemes = visemes_for(baseset, job.footage, mapping)
                extra = {} if visemes is None else {"visemes": visemes}
                driver = self._speech(job, work, mapping=mapping, **extra)
                sound = self._sound(job, driver.audio)
                driver.audio = sound  # dub() muxes the driver's own sound when given none
            output.parent.mkdir(parents=True, exist_ok=True)
            stop = None if self._stop is None else self._stop_check  # asked per frame encoded
            settings = {name: getattr(o, name) for name in _DUB_OPTIONS}
            result = dub(
                job.footage, baseset, driver, output, audio=sound, backend=self.backend,
                progress=stop, **settings,
            )  # fmt: skip
        for note in result.notes:
            warnings.warn(note, LipglWarning, stacklevel=2)
        if result.passed_through:
            warnings.warn(
                f"{result.passed_through} of {result.frames} frames of {job.footage} passed "
                f"through unchanged ({len(result.no_face)} without a face, "
                f"{len(result.bad_size)} with a face of unusable size)",
                LipglWarning,
                stacklevel=2,
            )
        return result.frames

    @staticmethod
    def _work(job: Job) -> contextlib.AbstractContextManager[Path | None]:
        """A work folder for the speech a text job makes (lasting until it is muxed)."""
        return work_folder("lipgl-batch-") if job.text is not None else contextlib.nullcontext()

    @staticmethod
    def _speech(job: Job, work: Path | None, **options) -> SpeechDriver:
        o = job.options
        options.setdefault("mapping", o.map)
        return speech_driver(
            text=job.text,
            lang=job.lang,
            audio=job.audio,
            transcript=job.transcript,
            cues=job.cues,
            dat_fps=o.dat_fps or DAT_FPS,
            work=work,
            **options,
        )

    @staticmethod
    def _sound(job: Job, own: Path | None) -> Path | None:
        """The sound to mux: options.audio, else none if muted, else the job's own."""
        o = job.options
        if o.audio is not None:
            return o.audio
        return None if o.mute else own

    @staticmethod
    def _clip_sound(job: Job, track: Track, output: Path) -> Path | None:
        """The sound of the clip ``track`` records, where it can be kept; None (and why) if not.

        Not looked for when options.audio or mute decide the sound. The clip must be
        the recorded one (name and size) and have sound; the output may not replace it.
        At another ``fps`` the motion keeps its time, so the sound still fits.
        """
        o = job.options
        if o.audio is not None or o.mute or track.clip is None:
            return None
        clip = track.clip
        path = recorded_clip(track, job.track)
        if path is not None and os.path.realpath(path) == os.path.realpath(output):
            raise InputError(
                f"output {str(output)!r} is the clip {str(path)!r} the track records, whose "
                "sound the video keeps: write it elsewhere"
            )
        if path is None:
            why = "is not there"
        elif not clip.matches(path):
            why = "is another file now (its size differs)"
        else:
            try:
                return path if probe(path).get("has_audio") else None
            except LipglError as exc:  # the default sound: a note, not a failed job
                why = f"cannot be read ({' '.join(str(exc).split())})"
        warnings.warn(
            f"{job.track}: the clip the track records ({clip.path or clip.name}) {why}; "
            "the video has no sound",
            LipglWarning,
            stacklevel=2,
        )
        return None

    def _stoppable(self, frames: Iterator[np.ndarray]) -> Iterator[np.ndarray]:
        for frame in frames:
            self._stop_check()
            yield frame

    def _stop_check(self, _done: int = 0) -> None:
        """Raise :class:`JobStopped` when the run asks this job to stop (a dub's progress)."""
        if self._stop is not None and self._stop():
            raise JobStopped

    def close(self) -> None:
        """Close every cached Synthesizer (and its GL context)."""
        while self._synths:
            _, synth = self._synths.popitem()
            synth.close()


class JobQueue:
    """The jobs still to run, handed out so that each worker keeps to one base set.

    A worker asking for work gets the next job of the base set it rendered last;
    when that set has none left, the first set in manifest order that no other
    worker is on, else the set with the most jobs left (helping another worker
    finish). So every worker builds few renderers, and the queue drains evenly.

    Parameters
    ----------
    jobs : iterable of Job
        In manifest order.
    """

    def __init__(self, jobs: Iterable[Job]) -> None:
        self._groups: dict[tuple, deque[Job]] = {}
        for job in jobs:
            self._groups.setdefault(job.group, deque()).append(job)

    def __len__(self) -> int:
        return sum(len(q) for q in self._groups.values())

    def take(self, last: tuple | None = None, busy: Iterable[tuple | None] = ()) -> Job | None:
        """The next job for a worker whose last group was ``last``; None when none are left.

        ``busy`` are the groups other workers are on.
        """
        if last in self._groups and self._groups[last]:
            return self._pop(last)
        busy = set(busy)
        free = [g for g, q in self._groups.items() if q and g not in busy]
        if free:
            return self._pop(free[0])
        left = [g for g, q in self._groups.items() if q]
        if not left:
            return None
        return self._pop(max(left, key=lambda g: len(self._groups[g])))

    def _pop(self, group: tuple) -> Job:
        queue = self._groups[group]
        job = queue.popleft()
        if not queue:
            del self._groups[group]
        return job

    def put_back(self, job: Job) -> None:
        """Return a job that could not be handed out; it is the next of its group."""
        self._groups.setdefault(job.group, deque()).appendleft(job)

    def drain(self) -> list[Job]:
        """Every job left, removed from the queue."""
        out = [job for q in self._groups.values() for job in q]
        self._groups.clear()
        return out


def remove_partials(output: Path) -> None:
    """Remove the temporary files of ``output`` left by a worker that was killed.

    A worker stopped by a signal removes its own temporary file (lipgl's atomic
    writer does); one killed outright (SIGKILL, a lost Ray node) cannot. The
    pattern is lipgl._io's temporary name, ``.NAME.partial-XXXXXXXX.SUFFIX``; only
    the outputs of jobs that were in flight in this run are looked at.
    """
    for temp in output.parent.glob(f".{output.name}.partial-*"):
        try:
            temp.unlink()
        except OSError:
            pass
