"""``dub``: a driver's lip motion rendered into real footage, streamed frame by frame.

Four threads and three bounded queues, so memory stays flat whatever the length
and the stages run side by side on the two cores (each spends most of its time
in C code that releases the GIL):

1. the decoder (:func:`lipgl.dub.footage.footage_frames`);
2. the tracker (:func:`lipgl.dub.footage.run_ahead`): the face (mediapipe,
   tracking mode), the similarity and the region's vertices and texture weights;
3. the calling thread: the mouth region rendered (``Renderer.render_region``,
   one GL pass over the region's triangles, feather alpha as a vertex
   attribute; a Renderer belongs to the thread that made it), colour-matched
   and pasted (:mod:`lipgl.dub.composite`);
4. the encoder thread of :func:`lipgl.video.write_video`.

Per frame ``t`` of the driver's motion: the footage frame at the same time (looped
or cut, :func:`~lipgl.dub.footage.footage_indices`). Speech (a
:class:`~lipgl.speech.driver.SpeechDriver`, timed in seconds) is sampled at the
footage's own frame rate, one output frame per footage frame; a track or any other
driver keeps its frame rate and the footage frame at each of its frame times is
taken. Then the similarity from the
driver's head to the footage's on the STABLE points (eye corners, nose bridge;
:func:`head_similarity`);
the region's vertices at the mapped shape, its outer ring at the footage's own
face (so where alpha reaches 0 the geometry is the footage's). A frame without a
usable face is passed through unchanged and counted.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from lipgl import video
from lipgl._checks import check_power
from lipgl.drive.base import Driver
from lipgl.drive.choose import track_driver
from lipgl.drive.likeness import check_same_person, clip_faces
from lipgl.dub.composite import colour_offset, composite
from lipgl.dub.footage import (
    LOOPS,
    FaceTracker,
    footage_frames,
    footage_indices,
    footage_rate,
    frame_faces,
    run_ahead,
)
from lipgl.dub.region import mouth_region
from lipgl.errors import InputError, VideoError
from lipgl.geometry import Similarity
from lipgl.gl.renderer import Renderer
from lipgl.model.track import Track
from lipgl.realface import landmarks as lm
from lipgl.settings import DEFAULTS, X264_PRESET, Settings
from lipgl.speech.driver import SpeechDriver
from lipgl.synth import motion_steps

__all__ = [
    "DubFrame",
    "DubResult",
    "DubStats",
    "check_scheme",
    "dub",
    "dub_frames",
    "head_similarity",
    "mouth_driver",
    "region_renderer",
]

_TRACK_QUEUE = 3  # frames tracked ahead of the render
_MAX_SCALE = 8.0  # footage face up to 8x the bases' (or 1/8): beyond, the texture cannot carry it


@dataclass(frozen=True, eq=False)
class DubFrame:
    """One output frame of :func:`dub_frames`.

    Attributes
    ----------
    index : int
        Output frame (the driver's frame).
    footage_index : int
        The footage frame it was made from.
    frame : (H, W, 3) uint8
        The dubbed frame (the footage frame itself where ``box`` is None).
    box : (x0, y0, x1, y1) or None
        The rendered region's box; None for a passed-through frame.
    face : (48, 2) float64 or None
        The footage's landmarks, None where no face was found.
    alpha : (h, w) uint8 or None
        The feather alpha over ``box`` (0 where the footage was kept as it was).
    shape : (48, 2) float64 or None
        The driver's shape as drawn, in footage pixels (its lips are the new
        mouth); None for a passed-through frame.
    """

    index: int
    footage_index: int
    frame: np.ndarray
    box: tuple[int, int, int, int] | None
    face: np.ndarray | None
    alpha: np.ndarray | None = None
    shape: np.ndarray | None = None


@dataclass
class DubStats:
    """What :func:`dub_frames` did, filled in as frames are taken.

    ``fps`` is the frames' rate, known once :func:`dub_frames` returns (before any
    frame is taken): the footage's for speech, the driver's otherwise.
    """

    frames: int = 0
    fps: float = 0.0
    no_face: list[int] = field(default_factory=list)
    bad_size: list[int] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def passed_through(self) -> int:
        """Frames left unchanged (no face, or a face of unusable size)."""
        return len(self.no_face) + len(self.bad_size)


@dataclass(frozen=True)
class DubResult:
    """The summary of :func:`dub` (``fps``: the MP4's frame rate)."""

    path: Path
    frames: int
    fps: float
    passed_through: int
    no_face: tuple[int, ...]
    bad_size: tuple[int, ...]
    notes: tuple[str, ...]
    seconds: float


def check_scheme(baseset) -> None:
    """Refuse a base set not in the 48-point lipgl (mediapipe) landmark scheme.

    Raises
    ------
    InputError
        Naming the base set's file and its point count or names.
    """
    where = getattr(baseset, "source", None) or "the base set"
    names = getattr(baseset, "point_names", None)
    scheme = getattr(baseset, "scheme", None)
    if baseset.n != lm.SCHEME.n or (names is not None and tuple(names) != lm.SCHEME.names):
        raise InputError(
            f"{where}: dubbing needs bases in lipgl's {lm.SCHEME.n}-point mediapipe landmark "
            f"scheme (made by `lipgl bases`), this one has {baseset.n} points"
            + (f" (scheme {scheme!r})" if scheme else "")
        )


def mouth_driver(
    track: Track, baseset, settings: Settings = DEFAULTS, retarget: bool = False
) -> Driver:
    """The driver of a scheme track's lip motion, head pose removed, for dubbing.

    The footage supplies the head pose, the track only the lips: the track is
    driven as ``lipgl render`` drives it (:func:`lipgl.drive.choose.track_driver`:
    every frame similarity-aligned on its STABLE points onto the bases' mean shape
    and only the MOUTH points fitted, :class:`~lipgl.drive.mouth.MouthDriver`),
    after the base set's scheme is checked for dubbing.

    Parameters
    ----------
    track : Track
        Scheme points per frame, ``indices`` = 0..47 (``lipgl track``).
    baseset : BaseSet
        The bases to drive (48-point scheme).
    settings : Settings
        The fit's ``k``, ``method`` and ``smooth``.
    retarget : bool
        The track is another person's: carry its lip *displacements* from its most
        closed mouth onto the bases' most closed mouth, not its lip shapes (where
        the track's own clip is at hand and shows another person, that is chosen
        without asking, with a note, as ``lipgl render`` does).

    Returns
    -------
    Driver
    """
    check_scheme(baseset)
    indices = np.asarray(track.indices)
    if track.points.shape[1] != lm.SCHEME.n or not np.array_equal(indices, np.arange(lm.SCHEME.n)):
        raise InputError(
            f"the track must hold all {lm.SCHEME.n} scheme points (`lipgl track`), it has "
            f"{track.points.shape[1]}"
        )
    settings = replace(settings, align=True)  # the footage's head, the track's lips
    transfer = "retarget" if retarget else None
    return track_driver(track, baseset, transfer=transfer, settings=settings)[1]


def _at_footage_rate(driver, footage, fps: float, notes: list[str]):
    """``driver`` sampled at the footage's frame rate where it is speech; the rate used.

    Speech is timed in seconds, so its motion can be sampled at any rate: at the
    footage's, each output frame is a footage frame, none dropped or shown twice. A
    track, a keyframe driver or a motion keeps its own frames (``fps`` is then only
    where its frame times fall in the footage). The caller's driver is not changed.

    Returns
    -------
    (driver, float or None)
        The driver to use, and the footage's rate (None when the file gives none).
    """
    rate, standard = footage_rate(fps)
    if not isinstance(driver, SpeechDriver):
        return driver, rate
    if rate is None:
        notes.append(
            f"{footage} gives no frame rate: its frames are taken as the speech's "
            f"{driver.fps:g} fps"
        )
        return driver, rate
    if not standard:
        notes.append(
            f"{footage}: {rate:.6g} fps is no standard frame rate (the average of a "
            "variable one, as a phone records?): the speech is sampled at it, one frame "
            "per footage frame, and runs ahead of or behind the pictures where the rate varies"
        )
    if driver.fps != rate:
        driver = copy.copy(driver)  # the same phones, sampled at the footage's frame times
        driver.fps = rate
    return driver, rate


def _motion(driver, baseset):
    if isinstance(driver, Track):  # driven as lipgl render drives it
        driver = track_driver(driver, baseset)[1]
    if not isinstance(driver, Driver):
        raise InputError(
            f"driver must be a lipgl Driver, a Motion or a Track, got {type(driver).__name__}"
        )
    return driver.motion(baseset)


def dub_frames(
    footage: str | Path,
    baseset,
    driver,
    *,
    loop: str = "pingpong",
    power: float = DEFAULTS.power,
    pad: float = 0.15,
    backend: str | None = None,
    stats: DubStats | None = None,
    max_buffer_bytes: int = 1 << 30,
    faces: Callable[[int, np.ndarray], np.ndarray | None] | None = None,
    track_every: int = 1,
    force: bool = False,
) -> Iterator[DubFrame]:
    """The dubbed frames, one at a time, before encoding.

    Parameters
    ----------
    footage : str or Path
        The video to dub.
    baseset : BaseSet
        Bases in the 48-point scheme (``lipgl bases``), of this person or another.
    driver : Driver, Motion or Track
        Any lipgl driver of ``baseset`` (a Track is fitted by a TrackDriver). A
        SpeechDriver is sampled at the footage's frame rate, whatever its own
        ``fps``: one frame per footage frame. Any other driver keeps its frame
        rate, and each of its frames shows the footage frame at its time.
    loop : {"pingpong", "repeat", "none"}
        A footage shorter than the driver: back and forth, from the start again,
        or cut the output at the footage's end.
    power : float
        Texture-weight exponent (3 is lipgl's best on real clips).
    pad : float
        The feather's width, in inter-ocular distances beyond the region's border.
    backend : str, optional
        moderngl backend.
    stats : DubStats, optional
        Filled in with the frame rate, frame count, passed-through frames and notes.
    max_buffer_bytes : int
        Memory a back-and-forth loop may keep (one pass of decoded frames); a
        longer footage repeats from the start instead (noted in ``stats``).
    faces : callable(footage_index, frame) -> (48, 2) or None, optional
        Where the face is in a footage frame; default mediapipe FaceMesh in
        tracking mode (:class:`~lipgl.dub.footage.FaceTracker`). Tests and
        experiments pass known points. Called in the tracking thread.
    track_every : int
        Find the face on every ``track_every``-th footage frame only, the points
        between interpolated linearly (:func:`~lipgl.dub.footage.frame_faces`):
        an approximation for speed, 1 (every frame) by default; docs/dub.md
        gives its accuracy cost.
    force : bool
        Dub footage of another person than the bases' (refused otherwise: the
        bases' mouth would be pasted onto another face;
        :func:`lipgl.drive.likeness.check_same_person`).

    Returns
    -------
    iterator of DubFrame

    Raises
    ------
    VideoError
        ``footage`` is missing or has no video stream.
    InputError
        A base set in another landmark scheme, a bad ``loop``, a driver that is not
        one, footage of another person than the bases' (unless ``force``).
    """
    stats = DubStats() if stats is None else stats
    power = check_power(power)
    if loop not in LOOPS:
        raise InputError(f"loop must be one of {', '.join(LOOPS)}, got {loop!r}")
    whole = isinstance(track_every, (int, np.integer)) and not isinstance(track_every, bool)
    if not whole or track_every < 1:
        raise InputError(f"track_every must be a whole number >= 1, got {track_every!r}")
    check_scheme(baseset)
    info = video.probe(footage)  # VideoError naming the file when it has no video
    if not force:
        check_same_person(
            baseset,
            *clip_faces(footage, find=faces if faces is not None else lm.find_face),
            f"the footage {footage}",
            "make bases from this footage (lipgl bases) to dub it",
        )
    driver, ffps = _at_footage_rate(driver, footage, info.get("fps"), stats.notes)
    motion = _motion(driver, baseset)
    stats.fps = motion.fps
    frames = int(info.get("frames") or 0)
    if frames < 1:
        frames = sum(1 for _ in video.read_frames(footage))
        if frames < 1:
            raise VideoError(f"{footage} has no video frames")
    size = (int(info["width"]), int(info["height"]))
    ffps = ffps or motion.fps
    times = _footage_times(motion, ffps, frames, size, loop, max_buffer_bytes, stats.notes)
    region = mouth_region(np.asarray(baseset.points, dtype=np.float64).mean(axis=0), pad=pad)
    job = (footage, baseset, region, motion, times, size, power, backend, stats, faces)
    return _generate(*job, track_every)


def _footage_times(motion, ffps, frames, size, loop, max_buffer_bytes, notes) -> np.ndarray:
    """The footage frame of each driver frame: at its time, then looped or cut.

    ``(T,)`` int64 footage indices (fewer than the driver's T for ``loop="none"``);
    what was changed on the way (a pingpong too long to buffer, a cut) goes in ``notes``.
    """
    times = np.floor(np.arange(motion.T) * ffps / motion.fps + 1e-6).astype(np.int64)
    if loop == "pingpong" and frames * size[0] * size[1] * 3 > max_buffer_bytes:
        notes.append(
            f"the footage ({frames} frames) is too long to play backwards within "
            f"max_buffer_bytes={max_buffer_bytes}: looped from the start instead"
        )
        loop = "repeat"
    if loop == "none":
        times = times[times < frames]
    else:
        times = footage_indices(int(times.max()) + 1, frames, loop)[times]
    if loop == "none" and len(times) < motion.T:
        notes.append(f"the driver has {motion.T} frames, the footage {frames}: cut at {len(times)}")
    return times


def head_similarity(anchor: np.ndarray, face: np.ndarray) -> Similarity:
    """The map from a driver's shapes to a footage frame: the bases' head onto the footage's.

    The anchor is where the driver's head is (:attr:`lipgl.drive.base.Motion.head`).
    A shape that carries its head (a base's, or a whole shape projected on the
    model) is mapped by its own STABLE points (eye corners, nose bridge): the
    bases' heads may sit apart (up to 5 px on CREMA-D 1001's). A tracked mouth
    (:class:`~lipgl.drive.mouth.MouthDriver`) has its lips fitted alone, in
    the frame of the bases' mean face; the fit leaves the reconstructed shape's
    own STABLE points free, and they drift with the lip coefficients (up to 2.4 px
    on GRID s2's bases), so it is mapped by the mean face's: mapped by the shape's
    own, the lips of s2 ``pwij3p`` on its own bases landed 2.39 % of the
    inter-ocular distance from the tracked lips, by the mean face's 1.07 %.

    Parameters
    ----------
    anchor : (len(STABLE), 2) float
        The head's STABLE points in base-image pixels: the shape's own, or the
        bases' mean face's.
    face : (48, 2) float
        The footage frame's landmarks (footage pixels).

    Returns
    -------
    Similarity
        Base-image pixels -> footage pixels.
    """
    return Similarity.from_points(anchor, np.asarray(face)[list(lm.STABLE)])


def region_renderer(baseset, region, size: tuple[int, int], backend: str | None = None):
    """A Renderer of ``baseset`` over the region's mesh (48 points + ring), at ``size``.

    Returns
    -------
    (Renderer, RenderRegion)
        Positions given to it are in base-image pixels: multiply footage pixels
        by ``baseset.size / size``.
    """
    points = np.asarray(baseset.points, dtype=np.float64)
    bases = SimpleNamespace(
        images=baseset.images,
        points=np.stack([region.vertices(p) for p in points]),
        labels=baseset.labels,
        source=getattr(baseset, "source", None),
        triangles=None,
    )
    renderer = Renderer(bases, size=size, backend=backend, mesh=region.mesh)
    try:
        return renderer, renderer.region(region.mesh.triangles, region.alpha)
    except BaseException:
        renderer.close()
        raise


def _faces_ahead(footage, times, faces, every, region, motion, to_base, power, mean):
    """Per output frame: the footage frame, its face and the region's vertices and weights.

    ``mean``: the bases' mean face's STABLE points, the head of a ``head="mean"``
    motion (:func:`head_similarity`); other motions' shapes carry their own.

    Runs in the tracking thread (:func:`~lipgl.dub.footage.run_ahead`), which also
    makes and closes the FaceTracker: mediapipe's set-up overlaps the GL set-up,
    and its work and this numpy work overlap the render and the composite of the
    frames before.
    """
    stable = list(lm.STABLE)
    remember = len(np.unique(times)) < len(times)  # a looped footage: each frame found once
    tracker = FaceTracker(cache=False) if faces is None else None  # frame_faces remembers
    # the shapes and weights of the synthesis loop (its non-drawing half), frame by frame
    steps = motion_steps(motion, power, motion.blend)
    try:
        find = tracker.find if tracker is not None else faces
        found = frame_faces(footage_frames(footage, times), find, every, remember=remember)
        for t, (fi, frame, face) in enumerate(found):
            _, _, shape, weights, mouth, _ = next(steps)
            job = None  # (vertices in base pixels, face and mouth weights, shape), or why not
            if face is None:
                job = "no_face"
            else:
                sim = head_similarity(mean if motion.head == "mean" else shape[stable], face)
                if not (1.0 / _MAX_SCALE <= sim.scale <= _MAX_SCALE):
                    job = "bad_size"
                else:
                    placed = sim(shape)
                    verts = region.vertices(placed, ring_from=face) * to_base
                    job = (verts, weights, mouth, placed)
            yield t, fi, frame, face, job
    finally:
        if tracker is not None:
            tracker.close()


def _generate(footage, baseset, region, motion, times, size, power, backend, stats, faces, every):
    # Three stages beside the encoder's: decoding (its own thread), the face and the
    # geometry (the tracking thread), the GL render and the paste (this thread, where
    # everything GL is made: a Renderer belongs to the thread that made it).
    to_base = np.array(baseset.size, dtype=np.float64) / np.array(size, dtype=np.float64)
    mean = np.asarray(baseset.points, dtype=np.float64).mean(axis=0)[list(lm.STABLE)]
    ahead = partial(
        _faces_ahead, footage, times, faces, every, region, motion, to_base, power, mean
    )
    jobs = run_ahead(ahead, _TRACK_QUEUE, "lipgl-dub-tracker")
    offset = None
    try:
        renderer, rr = region_renderer(baseset, region, size, backend)
        with renderer:
            if motion.blend is not None:
                renderer.set_mouth(motion.blend.mouth)
            for t, fi, frame, face, job in jobs:
                box = alpha = shape = None
                if isinstance(job, str):  # passed through: why
                    getattr(stats, job).append(t)
                else:
                    verts, weights, mouth, shape = job
                    rgba, box = renderer.render_region(verts, weights, rr, mouth)
                    x0, y0, x1, y1 = box
                    now = colour_offset(rgba, frame[y0:y1, x0:x1])
                    # Smoothed over time: a per-frame offset would flicker.
                    offset = now if offset is None else 0.7 * offset + 0.3 * now
                    composite(frame, rgba, box, offset)
                    alpha = rgba[..., 3]
                stats.frames += 1
                yield DubFrame(t, fi, frame, box, face, alpha, shape)
    finally:
        jobs.close()  # stops the tracking and decoding threads and waits for them


def dub(
    footage: str | Path,
    baseset,
    driver,
    output: str | Path,
    *,
    audio: str | Path | None = None,
    loop: str = "pingpong",
    power: float = DEFAULTS.power,
    pad: float = 0.15,
    crf: float = 18,
    preset: str = X264_PRESET,
    backend: str | None = None,
    progress: Callable[[int], None] | None = None,
    faces: Callable[[int, np.ndarray], np.ndarray | None] | None = None,
    track_every: int = 1,
    force: bool = False,
) -> DubResult:
    """Dub ``footage`` with ``driver``'s lip motion and write an MP4.

    The MP4's frame rate is the footage's for speech (29.97 fps footage gives
    exactly 30000/1001), the driver's for any other driver (:func:`dub_frames`).

    Parameters
    ----------
    footage, baseset, driver, loop, power, pad, backend, faces, track_every, force :
        As for :func:`dub_frames`.
    output : str or Path
        The MP4 to write (atomically: complete or not at all).
    audio : str or Path, optional
        Sound to mux in; default the driver's own ``audio`` attribute, if it has
        one (a speech driver), else none (a track has no sound).
    crf, preset :
        x264 settings.
    progress : callable(int), optional
        Called with the number of frames encoded.

    Returns
    -------
    DubResult
    """
    start = time.perf_counter()
    stats = DubStats()
    if audio is None:
        audio = getattr(driver, "audio", None)
    frames = dub_frames(  # fits the driver and probes the footage before it returns
        footage,
        baseset,
        driver,
        loop=loop,
        power=power,
        pad=pad,
        backend=backend,
        stats=stats,
        faces=faces,
        track_every=track_every,
        force=force,
    )
    path = video.write_video(
        output,
        (f.frame for f in frames),
        fps=stats.fps,
        crf=crf,
        preset=preset,
        audio=audio,
        progress=progress,
    )
    return DubResult(
        path=Path(path),
        frames=stats.frames,
        fps=stats.fps,
        passed_through=stats.passed_through,
        no_face=tuple(stats.no_face),
        bad_size=tuple(stats.bad_size),
        notes=tuple(stats.notes),
        seconds=time.perf_counter() - start,
    )
