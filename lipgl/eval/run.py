"""The objective evaluation of lipgl against baselines, and experiment B's transfer run.

:func:`evaluate` tracks a driving clip, maps each frame into the base set's
frame (a similarity transform estimated on the stable points: the head may sit
differently in another clip), fits the shape model to a subset of the points
(default: the lip points, like the paper's 10 tracked points), renders lipgl's
frame through the Synthesizer's one loop and the baselines registered in
:data:`lipgl.eval.baselines.BASELINES`, and compares each
with the real frame warped by the same transform: landmark errors measured by
re-detecting landmarks on every output with the same tracker, PSNR and SSIM on
the mouth region and the whole frame.

:func:`transfer_motion` drives another person's base set with a clip (experiment
B) and scores how the output's mouth opening follows the driver's.

With the defaults (lip points, similarity alignment) :func:`evaluate`'s
coefficients are those ``lipgl render`` fits to the clip's track
(:func:`lipgl.drive.choose.track_driver`: a
:class:`~lipgl.drive.mouth.MouthDriver`, the default k, smoothing over the whole
clip), so that ``eval`` scores what ``render`` makes; other ``fit_indices``,
an unaligned clip or another ``origin`` fit every frame on its own with all ``k``
components.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from lipgl import video as vid
from lipgl._checks import check_count
from lipgl.drive.base import Motion
from lipgl.drive.choose import default_transfer, track_driver
from lipgl.drive.likeness import check_same_person, clip_faces
from lipgl.errors import FitError, InputError
from lipgl.eval import baselines, metrics
from lipgl.eval.baselines import BaselineInputs
from lipgl.eval.scoring import Tally
from lipgl.geometry import Similarity, warp_image
from lipgl.model.baseset import BaseSet
from lipgl.model.shape import ShapeModel
from lipgl.realface import landmarks as lm
from lipgl.settings import DEFAULTS, Settings
from lipgl.synth import Synthesizer

__all__ = [
    "EvalResult",
    "TransferResult",
    "base_frames_of",
    "evaluate",
    "methods",
    "transfer_motion",
]


def methods() -> tuple[str, ...]:
    """The evaluated methods in table order: ``"lipgl"``, then the registered baselines.

    Read from :data:`lipgl.eval.baselines.BASELINES` at call time, so a baseline
    registered after import is evaluated, tabulated and drawn like the others.
    """
    return ("lipgl", *baselines.baseline_names())


@dataclass(frozen=True)
class EvalResult:
    """Scores of lipgl and the baselines on one driving clip.

    Attributes
    ----------
    video : str
        The driving clip.
    frames : tuple of int
        The clip frames that were evaluated.
    skipped : dict of str -> tuple of int
        Frames left out and why, each frame under one reason: ``"base_frames"``
        (the bases were cut from them: recorded in the base set, always left out),
        ``"excluded"`` (asked with ``exclude_frames``) and ``"no_face"`` (no face in
        the driver: interpolated by the tracker, no ground truth).
    scores : dict of method -> dict of score -> float
        Means over the evaluated frames. ``mouth_px``/``face_px``: mean point
        error (px) between the landmarks re-detected on the output and those
        detected on the real frame, on the lip points / all scheme points;
        ``*_iod``: the same divided by the real frame's inter-ocular distance;
        ``brow_px``: the same on the eyebrow points (``landmarks.BROWS``);
        ``psnr_*`` (dB) and ``ssim_*`` on the mouth box (around the real lip
        landmarks, padded) and the whole frame; on the mouth box also
        ``gmsd_mouth`` (gradient-magnitude similarity deviation, lower is better;
        blur and misplaced edges both raise it), ``sharp_mouth`` (gradient energy
        over the real frame's, 1 = as sharp) and ``dark_mouth`` (grey-level error
        inside the real inner-lip contour, NaN with the mouth closed);
        ``no_face``: frames where the tracker found no face on the output (left
        out of the landmark means).
    fitted : dict of score -> float
        lipgl's fitted shape against the real landmarks, without re-detection:
        ``mouth_px``, ``mouth_iod``, ``face_px``, ``face_iod``.
    per_frame : dict of method -> dict of score -> list of float
        The per-frame values behind ``scores`` (NaN where undefined).
    opening : dict of str -> list of float
        Mouth opening (px) per evaluated frame: ``"real"`` and each method (re-detected).
    settings : dict
        k, method, power, align, fit indices, base labels.
    sheet : tuple of (int, dict of str -> (H, W, 3) uint8)
        A few frames' images (``"real"`` and each method) for the contact sheet.
    """

    video: str
    frames: tuple[int, ...]
    skipped: dict
    scores: dict
    fitted: dict
    per_frame: dict
    opening: dict
    settings: dict
    sheet: tuple = field(default=(), repr=False)

    @property
    def methods(self) -> tuple[str, ...]:
        """The methods this result scored, in table order (``"lipgl"`` first)."""
        return tuple(self.scores)


def _load_baseset(baseset):

    if isinstance(baseset, (str, Path)):
        return BaseSet.load(baseset)
    return baseset


def _check_scheme_baseset(baseset, what: str) -> None:
    if baseset.n != lm.SCHEME.n:
        raise InputError(
            f"{what} has {baseset.n} points per base, but the evaluation needs the "
            f"{lm.SCHEME.n}-point lipgl landmark scheme: build it with `lipgl bases VIDEO`"
        )


def _frame_transform(driver_points, reference, align: str) -> Similarity:
    if align == "similarity":
        stable = list(lm.STABLE)
        return Similarity.from_points(driver_points[stable], reference[stable])
    return Similarity.identity()


def base_frames_of(baseset, video: str | Path) -> tuple[int, ...]:
    """The frames of ``video`` that ``baseset``'s bases were cut from (recorded provenance).

    Returns
    -------
    tuple of int
        Empty when the base set records no source, or another clip.
    """
    frames = []
    for source in baseset.sources or ():
        if source is not None and source.frame is not None and source.clip.matches(video):
            frames.append(int(source.frame))
    return tuple(sorted(frames))


def _sheet_picks(count: int, wanted: int) -> set[int]:
    if wanted <= 0 or count == 0:
        return set()
    return {int(round(x)) for x in np.linspace(0, count - 1, min(wanted, count))}


def evaluate(
    baseset,
    video: str | Path,
    fit_indices: Sequence[int] | None = None,
    exclude_frames: Sequence[int] = (),
    settings: Settings = DEFAULTS,
    max_frames: int | None = None,
    sheet_frames: int = 4,
    mouth_pad: float = 0.25,
    progress: Callable[[int, int], None] | None = None,
    origin: str | Sequence[float] = "centroid",
    brows: bool = True,
    force: bool = False,
) -> EvalResult:
    """Re-synthesise a clip of the base set's person and score it against the real frames.

    Parameters
    ----------
    baseset : BaseSet or path of a base-set folder
        Bases with the lipgl landmark scheme's points (from :func:`bases_from_video`).
    video : str or Path
        Driving clip of the same person.
    fit_indices : sequence of int or None
        Scheme points the coefficients are fitted to; default the lip points
        (``landmarks.MOUTH``).
    exclude_frames : sequence of int
        Driver frames not to evaluate, besides the base frames (those the base set
        records it was cut from, ``BaseSet.sources``: always left out, since a base
        frame scored against itself measures nothing).
    settings : Settings
        ``render``'s by default (``DEFAULTS``): the shape model (``k``, ``method``),
        the texture rule (``power``, ``blend``: the baselines keep the face weights),
        the smoothing, and ``align``: per frame, the driver's points and image mapped
        into the base frame by the similarity of its STABLE points onto the bases'
        mean (False: as they are, the clip in the bases' frame size).
    max_frames : int or None
        Evaluate only the first frames of the clip.
    sheet_frames : int
        How many frames to keep for the contact sheet.
    mouth_pad : float
        Padding of the mouth box, as a fraction of the lips' extent.
    progress : callable(done, total) or None
    origin : "centroid", "corner" or (x, y)
        Where the "paper" model measures coordinates from (``ShapeModel``).
    brows : bool
        Draw the tracked eyebrows, as ``render`` does (with the defaults only).
        Every method is drawn on the same shape.
    force : bool
        Score a clip of another person than the bases' (refused otherwise:
        :func:`lipgl.drive.likeness.check_same_person`; another person's
        motion is :func:`transfer_motion`'s experiment).

    Returns
    -------
    EvalResult
    """

    align, bases, fit_idx = _checked_inputs(baseset, fit_indices, settings)
    k, method, power, smooth = settings.k, settings.method, settings.power, settings.smooth
    _check_counts(max_frames, mouth_pad)
    tracked = _tracked_clip(video, bases, align, max_frames)
    reference = np.asarray(bases.points, dtype=np.float64).mean(axis=0)
    model = ShapeModel.from_baseset(bases, k=k, method=method, origin=origin)
    # The default (lip points, aligned): the frames lipgl render makes of this clip's track.
    as_render = fit_indices is None and align == "similarity" and origin == "centroid"
    fit_each = not as_render  # else track_driver fits the whole track, as render does
    todo, skipped = _frames_to_score(tracked, bases, exclude_frames, video, force)
    picks = {todo[i] for i in _sheet_picks(len(todo), sheet_frames)}
    # One snapshot of the registry for the whole run, so every frame has the same columns.
    baseline_fns = dict(baselines.BASELINES)
    # Every frame mapped into the base frame (and fitted) first: then drawn by the one loop.
    mapped, coeffs = _map_and_fit(tracked, todo, reference, align, model, fit_idx, video, fit_each)
    if fit_each:
        motion = Motion(model, np.stack(coeffs), float(tracked.track.fps))
    else:
        motion = _render_motion(tracked.track, bases, todo, settings, brows)
    tally = Tally(("lipgl", *baseline_fns), bases.size, mouth_pad)
    with Synthesizer(bases, settings=settings) as synth:
        gl_renderer = str(synth.renderer.limits.get("GL_RENDERER", "?"))
        reals = _real_frames(video, mapped, bases.size, max_frames)
        sheet = _draw_and_score(synth, motion, reals, baseline_fns, tally, picks, progress)
    used = {"k": k, "method": method, "power": power, "align": align}
    used.update(fit_indices=fit_idx.tolist(), labels=list(bases.labels), mouth_pad=mouth_pad)
    used.update(n_coeffs=int(motion.model.n_coeffs), smooth=smooth if as_render else 0.0)
    used.update(origin=origin if method == "paper" else None, gl_renderer=gl_renderer)
    return EvalResult(
        video=str(video), frames=tuple(todo), skipped=skipped, scores=tally.scores(),
        fitted=tally.fitted_means(), per_frame=tally.per_frame, opening=tally.opening,
        settings=used, sheet=tuple(sheet),
    )  # fmt: skip


def _check_counts(max_frames, mouth_pad) -> None:
    """A frame count of at least one (or None) and a finite, non-negative padding."""
    if max_frames is not None:
        check_count(max_frames, "max_frames")
    if not (isinstance(mouth_pad, (int, float)) and 0 <= mouth_pad <= 10):  # NaN fails
        raise InputError(
            f"mouth_pad={mouth_pad!r} is no padding: give a number from 0 to 10 (of the lips' "
            "extent)"
        )


def _checked_inputs(baseset, fit_indices, settings) -> tuple[str, BaseSet, np.ndarray]:
    """evaluate's alignment ("similarity" or "none", as results name it), base set and fit
    indices, checked."""
    if not isinstance(settings, Settings):
        raise InputError(f"settings must be a lipgl.settings.Settings, got {settings!r}")
    align = "similarity" if settings.align else "none"
    bases = _load_baseset(baseset)
    _check_scheme_baseset(bases, "the base set")
    fit_idx = np.array(lm.MOUTH if fit_indices is None else fit_indices, dtype=np.int64)
    if fit_idx.size == 0 or fit_idx.min() < 0 or fit_idx.max() >= bases.n:
        raise InputError(f"fit indices {fit_idx.tolist()} out of range for {bases.n} points")
    return align, bases, fit_idx


def _tracked_clip(video, bases: BaseSet, align: str, max_frames: int | None):
    """The clip's landmarks, tracked; without alignment it must have the bases' size."""
    tracked = lm.track_video(video, max_frames=max_frames)
    width, height = bases.size
    if align == "none" and tuple(tracked.image_size) != (width, height):
        raise InputError(
            f"{video} is {tracked.image_size[0]}x{tracked.image_size[1]} but the bases are "
            f"{width}x{height}: use align='similarity'"
        )
    return tracked


def _refuse_another_person(tracked, bases: BaseSet, video) -> None:
    """Refuse a clip whose face is not the bases' person (experiment A is the same person's)."""
    points = tracked.points

    def tracked_face(index: int, frame: np.ndarray) -> np.ndarray | None:
        return points[index] if index < len(points) else None

    check_same_person(
        bases,
        *clip_faces(video, find=tracked_face),
        str(video),
        "experiment A scores the same person's re-synthesis; score another person's motion "
        "with experiment B (lipgl transfer)",
    )


def _frames_to_score(tracked, bases, exclude_frames, video, force) -> tuple[list[int], dict]:
    """The frames to evaluate, and those left out by reason (``EvalResult.skipped``).

    A clip the bases were not cut from is first compared with them by look (another
    person's is refused, unless ``force``).
    """
    own = base_frames_of(bases, video)
    if not own and not force:
        _refuse_another_person(tracked, bases, video)
    excluded = set(int(f) for f in exclude_frames) | set(own)
    no_face = set(tracked.missing)
    skipped = {
        # the two are disjoint, so the counts a report shows add up
        "excluded": tuple(sorted((excluded - set(own)) & set(range(tracked.track.T)))),
        "base_frames": tuple(sorted(set(own) & set(range(tracked.track.T)))),
        "no_face": tuple(sorted(no_face - excluded)),
    }
    todo = [t for t in range(tracked.track.T) if t not in excluded and t not in no_face]
    if not todo:
        raise InputError(f"no frame of {video} is left to evaluate (all excluded or without face)")
    return todo, skipped


def _map_and_fit(tracked, todo, reference, align, model, fit_idx, video, fit: bool):
    """Each frame's transform into the base frame and mapped points; with ``fit``, its fit.

    Returns ``{t: (transform, points)}`` in ``todo``'s order and the coefficients, one
    (n_coeffs,) per frame (none without ``fit``). A FitError names the clip and frame.
    """
    mapped, coeffs = {}, []
    for t in todo:
        to_base = _frame_transform(tracked.points[t], reference, align)
        driver = to_base(tracked.points[t])
        mapped[t] = (to_base, driver)
        if fit:
            try:
                coeffs.append(model.fit(driver[fit_idx], fit_idx))
            except FitError as exc:
                raise FitError(f"{video}, frame {t}: {exc}") from exc
    return mapped, coeffs


def _render_motion(track, bases: BaseSet, todo, fit: Settings, brows: bool) -> Motion:
    """lipgl render's motion of the clip, at the evaluated frames.

    render's own driver of a scheme track (stable points aligned, lips fitted,
    default k, smoothed) on the whole clip; the evaluated frames picked from it.
    """
    # the clip was compared with the bases by look already (or --force): the same person's
    _, drive, _ = track_driver(track, bases, settings=fit, brows=brows, same_person=True)
    whole = drive.motion(bases)
    points = None if whole.points is None else whole.points[todo]  # the drawn brows
    return Motion(whole.model, np.stack(whole.coeffs[todo]), float(track.fps), points=points)


def _draw_and_score(synth, motion, reals, baseline_fns, tally, picks, progress) -> list:
    """Draw each evaluated frame by lipgl and every baseline, and score it into ``tally``.

    lipgl's frames come from the Synthesizer's one loop (``render_steps``); the
    baselines get the same shape and weights. Returns the contact sheet's frames,
    ``(t, {"real": ..., method: ...})`` for the frames in ``picks``.
    """
    sheet = []
    steps = synth.render_steps(motion)  # one step per evaluated frame, in order
    for (t, real, driver), step in zip(reals, steps, strict=False):
        inputs = BaselineInputs(synth.baseset, synth.renderer, step.shape, step.weights)
        outputs = {"lipgl": step.frame}
        for name, baseline in baseline_fns.items():
            outputs[name] = baseline(inputs)
        real_pts = lm.detect_landmarks(real)
        if real_pts is None:  # the warp lost the face: fall back on the mapped track
            real_pts = driver
        tally.add(real, real_pts, outputs, step.shape)
        if t in picks:
            sheet.append((t, {"real": real, **outputs}))
        if progress is not None:
            progress(tally.count, motion.T)
    return sheet


def _real_frames(video, mapped, size, max_frames):
    """``(t, real frame in the base frame, mapped points)`` of each evaluated frame.

    The clip is decoded once, in order; ``mapped`` is :func:`_map_and_fit`'s.
    """
    for t, frame in enumerate(vid.read_frames(video)):
        if max_frames is not None and t >= max_frames:
            break
        if t in mapped:
            to_base, driver = mapped[t]
            yield t, warp_image(frame, to_base, size), driver


@dataclass(frozen=True)
class TransferResult:
    """One person's motion carried onto another person's base set.

    Attributes
    ----------
    video : str
        The driving clip.
    frames : tuple of int
        Driver frames rendered (frames without a face in the driver are included,
        with the tracker's interpolated points, and listed in ``missing``).
    missing : tuple of int
        Driver frames where no face was found.
    driver_opening, output_opening : (T,) float
        Mouth opening (px) of the driver (tracked) and of the output (re-detected;
        NaN where no face was found on the output), each divided by its own
        inter-ocular distance so that people of different sizes compare.
    correlation : float
        Pearson correlation over time of the two openings (frames where the
        output has no detected face left out).
    no_face : int
        Output frames where the tracker found no face.
    labels : tuple of str
        The target's labels as rendered (for "match": paired with the source's).
    transfer : str
        The mode used (``default_transfer``'s choice when none was given).
    """

    video: str
    frames: tuple[int, ...]
    missing: tuple[int, ...]
    driver_opening: np.ndarray
    output_opening: np.ndarray
    correlation: float
    no_face: int
    labels: tuple[str, ...] = ()
    transfer: str = "retarget"


def _side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:

    height = right.shape[0]
    width = int(round(left.shape[1] * height / left.shape[0]))
    resized = np.asarray(Image.fromarray(left).resize((width, height), Image.Resampling.BILINEAR))
    both = np.concatenate([resized, right], axis=1)
    even_w = both.shape[1] - both.shape[1] % 2  # H.264 4:2:0 wants even sizes
    even_h = both.shape[0] - both.shape[0] % 2
    return np.ascontiguousarray(both[:even_h, :even_w])


def transfer_motion(
    baseset,
    video: str | Path,
    settings: Settings = DEFAULTS,
    max_frames: int | None = None,
    out_video: str | Path | None = None,
    source=None,
    transfer: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TransferResult:
    """Drive another person's base set with a clip; score how the mouth opening follows.

    The motion is carried over as ``lipgl render --transfer`` does
    (:func:`lipgl.drive.choose.transfer_driver`): ``"retarget"`` (the
    default) adds the driver's lip displacement from its most closed mouth to
    the target's closed mouth and fits the target's model to it; ``"match"``
    pairs the labels of ``source`` (the driver's own bases) and the target's by
    lip shape, fits the driver on ``source`` and carries the coefficients by
    label (the paper's experiment B, "same coefficients"); ``"labels"`` carries
    them by the labels as they are. There is no ground truth, so the score is
    the correlation over time between the driver's mouth opening and the
    opening re-detected on the output.

    Parameters
    ----------
    baseset : BaseSet or folder
        The target person's bases (lipgl landmark scheme).
    video : str or Path
        The driving clip (another person).
    settings : Settings
        The shape model, fit and texture rule (``render``'s by default).
    max_frames : int or None
    out_video : str, Path or None
        Where to write a side-by-side MP4 (driver | output), or None.
    source : BaseSet, folder or None
        The driver's own base set (needed by "match" and "labels").
    transfer : {"retarget", "match", "labels"} or None
        None: :func:`~lipgl.drive.choose.default_transfer`'s choice ("labels"
        for bases named alike, else "retarget").
    progress : callable(done, total) or None

    Returns
    -------
    TransferResult
    """

    bases = _load_baseset(baseset)
    _check_scheme_baseset(bases, "the target base set")
    src = None
    if source is not None:
        src = _load_baseset(source)
        _check_scheme_baseset(src, "the source base set")
    tracked = lm.track_video(video, max_frames=max_frames)
    mode = transfer or default_transfer(bases, src)
    target, drive, _ = track_driver(tracked.track, bases, src, mode, settings)
    count = tracked.track.T
    drv_open = lm.mouth_opening(tracked.points) / lm.inter_ocular(tracked.points)
    out_open = np.full(count, math.nan)
    fps = float(tracked.track.fps)

    def frames():
        with Synthesizer(target, settings=settings) as synth:
            rendered = synth.frames(drive)
            # zip stops at the shorter: the track's T frames, or a clip that decodes fewer
            for t, (frame, image) in enumerate(zip(vid.read_frames(video), rendered, strict=False)):
                found = lm.detect_landmarks(image)
                if found is not None:
                    out_open[t] = lm.mouth_opening(found) / lm.inter_ocular(found)
                if progress is not None:
                    progress(t + 1, count)
                yield _side_by_side(frame, image)

    if out_video is not None:
        vid.write_video(out_video, frames(), fps=fps)
    else:
        for _ in frames():
            pass
    ok = ~np.isnan(out_open)
    corr = metrics.correlation(drv_open[ok], out_open[ok]) if ok.sum() >= 2 else math.nan
    return TransferResult(
        video=str(video),
        frames=tuple(range(count)),
        missing=tuple(tracked.missing),
        driver_opening=drv_open,
        output_opening=out_open,
        correlation=float(corr),
        no_face=int((~ok).sum()),
        labels=tuple(target.labels),
        transfer=mode,
    )
