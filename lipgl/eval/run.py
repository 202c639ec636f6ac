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
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from lipgl import video as vid
from lipgl.drive.base import Motion
from lipgl.errors import FitError, InputError, LipglWarning
from lipgl.eval import baselines, metrics
from lipgl.eval.baselines import BaselineInputs
from lipgl.geometry import Similarity, warp_image
from lipgl.model.baseset import BaseSet
from lipgl.model.shape import ShapeModel
from lipgl.realface import landmarks as lm
from lipgl.realface.retarget import (
    FAR_FACE,
    MouthDriver,
    default_transfer,
    face_difference,
    transfer_driver,
)
from lipgl.settings import DEFAULTS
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


_SCORES = (
    "mouth_px",
    "mouth_iod",
    "face_px",
    "face_iod",
    "brow_px",
    "psnr_mouth",
    "psnr_frame",
    "ssim_mouth",
    "ssim_frame",
    "gmsd_mouth",
    "sharp_mouth",
    "dark_mouth",
)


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


def _scores(out_pts, real_pts, out_img, real_img, box, iod) -> dict[str, float]:
    mouth = list(lm.MOUTH)
    row = {}
    if out_pts is None:
        for key in ("mouth_px", "mouth_iod", "face_px", "face_iod", "brow_px"):
            row[key] = math.nan
    else:
        row["mouth_px"] = metrics.mean_point_error(out_pts, real_pts, indices=mouth)
        row["mouth_iod"] = row["mouth_px"] / iod
        row["face_px"] = metrics.mean_point_error(out_pts, real_pts)
        row["face_iod"] = row["face_px"] / iod
        row["brow_px"] = metrics.mean_point_error(out_pts, real_pts, indices=list(lm.BROWS))
    row["psnr_mouth"] = metrics.psnr(out_img, real_img, box=box)
    row["psnr_frame"] = metrics.psnr(out_img, real_img)
    row["ssim_mouth"] = metrics.ssim(out_img, real_img, box=box)
    row["ssim_frame"] = metrics.ssim(out_img, real_img)
    # Blur-aware scores on the mouth (PSNR rewards a blend's blur): gradient similarity
    # (lower is better), gradient energy relative to the real frame's (1 = as sharp),
    # and the grey-level error inside the real inner lip contour (NaN: mouth closed).
    row["gmsd_mouth"] = metrics.gmsd(out_img, real_img, box=box)
    row["sharp_mouth"] = metrics.sharpness_ratio(out_img, real_img, box=box)
    row["dark_mouth"] = metrics.darkness_error(out_img, real_img, real_pts[list(lm.INNER_LIP)])
    return row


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
    align: str | None = None,
    k: int | float | None = None,
    method: str = DEFAULTS.method,
    power: float = DEFAULTS.power,
    max_frames: int | None = None,
    sheet_frames: int = 4,
    mouth_pad: float = 0.25,
    progress: Callable[[int, int], None] | None = None,
    origin: str | Sequence[float] = "centroid",
    smooth: float = DEFAULTS.smooth,
    blend=None,
    brows: bool = True,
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
        Driver frames not to evaluate, besides the base frames: when the base set
        records that its bases came from ``video`` (``BaseSet.sources``, written
        by ``lipgl bases``), those frames are always left out, since scoring a
        base frame against itself measures nothing.
    align : {"similarity", "none"} or None
        None: "similarity" (``lipgl.settings.DEFAULTS.align``).
        ``"similarity"``: per frame, map the driver's points and image into the
        base frame by the similarity transform that takes the driver's STABLE
        points onto the base set's mean STABLE points; ``"none"``: use them as
        they are (the clip must have the bases' frame size).
    k, method : passed to ``ShapeModel.from_baseset``; the default is the
        tool's (``lipgl.settings.DEFAULTS``), the same as ``render``'s.
    power : float
        Exponent of the inverse-distance texture weights (the tool's default).
    max_frames : int or None
        Evaluate only the first frames of the clip.
    sheet_frames : int
        How many frames to keep for the contact sheet.
    mouth_pad : float
        Padding of the mouth box, as a fraction of the lips' extent.
    progress : callable(done, total) or None
    origin : "centroid", "corner" or (x, y)
        Where the "paper" model measures coordinates from (``ShapeModel``).
    smooth : float
        Temporal smoothing of the coefficients (sigma in frames), as ``render``'s.
    blend : lipgl.model.blend.Blend or None
        lipgl's texture-weight rule (``Synthesizer(blend=)``; the baselines keep
        the face weights).
    brows : bool
        Draw the tracked eyebrows, as ``render`` does (:class:`MouthDriver`; with
        the defaults only). Every method is drawn on the same shape.

    With the defaults (lip points, similarity alignment) the coefficients are
    those ``lipgl render`` fits to the clip's track (:class:`MouthDriver`: the
    default k, smoothing over the whole clip), so that ``eval`` scores what
    ``render`` makes; other ``fit_indices``, ``align="none"`` or another
    ``origin`` fit every frame on its own with all ``k`` components.

    Returns
    -------
    EvalResult
    """

    if align is None:
        align = "similarity" if DEFAULTS.align else "none"
    if align not in ("similarity", "none"):
        raise InputError(f"align must be 'similarity' or 'none', got {align!r}")
    bases = _load_baseset(baseset)
    _check_scheme_baseset(bases, "the base set")
    fit_idx = np.array(lm.MOUTH if fit_indices is None else fit_indices, dtype=np.int64)
    if fit_idx.size == 0 or fit_idx.min() < 0 or fit_idx.max() >= bases.n:
        raise InputError(f"fit indices {fit_idx.tolist()} out of range for {bases.n} points")
    tracked = lm.track_video(video, max_frames=max_frames)
    width, height = bases.size
    if align == "none" and tuple(tracked.image_size) != (width, height):
        raise InputError(
            f"{video} is {tracked.image_size[0]}x{tracked.image_size[1]} but the bases are "
            f"{width}x{height}: use align='similarity'"
        )
    reference = np.asarray(bases.points, dtype=np.float64).mean(axis=0)
    model = ShapeModel.from_baseset(bases, k=k, method=method, origin=origin)
    # The default (lip points, aligned): the frames lipgl render makes of this clip's track.
    as_render = fit_indices is None and align == "similarity" and origin == "centroid"
    own = base_frames_of(bases, video)
    excluded = set(int(f) for f in exclude_frames) | set(own)
    no_face = set(tracked.missing)
    skipped = {
        # the two are disjoint, so the counts a report shows add up
        "excluded": tuple(sorted((excluded - set(own)) & set(range(tracked.track.T)))),
        "base_frames": tuple(sorted(set(own) & set(range(tracked.track.T)))),
        "no_face": tuple(sorted(no_face - excluded)),
    }
    if not own:
        differs = face_difference(tracked.points, bases)
        if differs > FAR_FACE:
            warnings.warn(
                f"{video} looks like another person than the bases (face shape differs by "
                f"{differs:.1%} of the eye distance; the same person's clips differ by under "
                f"{FAR_FACE:.0%}): experiment A scores a re-synthesis of the same person, "
                "use transfer_motion for another person",
                LipglWarning,
                stacklevel=2,
            )
    todo = [t for t in range(tracked.track.T) if t not in excluded and t not in no_face]
    if not todo:
        raise InputError(f"no frame of {video} is left to evaluate (all excluded or without face)")
    picks = {todo[i] for i in _sheet_picks(len(todo), sheet_frames)}
    # One snapshot of the registry for the whole run, so every frame has the same columns.
    baseline_fns = dict(baselines.BASELINES)
    names = ("lipgl", *baseline_fns)
    per_frame = {name: {key: [] for key in _SCORES} for name in names}
    fitted_rows = {key: [] for key in ("mouth_px", "mouth_iod", "face_px", "face_iod")}
    opening = {name: [] for name in ("real", *names)}
    sheet = []
    mouth = list(lm.MOUTH)
    wanted = set(todo)
    # Map every evaluated frame into the base frame and fit it (Sec. 3, the fit is
    # tiny) before rendering, so that lipgl's frames come from the Synthesizer's one
    # loop, exactly as a track's would.
    transforms, drivers, coeffs, points = {}, {}, [], None
    for t in todo:
        to_base = _frame_transform(tracked.points[t], reference, align)
        transforms[t] = to_base
        drivers[t] = driver = to_base(tracked.points[t])
        if not as_render:
            try:
                coeffs.append(model.fit(driver[fit_idx], fit_idx))
            except FitError as exc:
                raise FitError(f"{video}, frame {t}: {exc}") from exc
    if as_render:
        # lipgl render's own driver of a scheme track (stable points aligned, lips fitted,
        # default k, smoothed), on the whole clip; the evaluated frames picked from it
        whole = MouthDriver(tracked.track, k=k, method=method, smooth=smooth, brows=brows)
        whole = whole.motion(bases)
        model, coeffs = whole.model, whole.coeffs[todo]
        points = None if whole.points is None else whole.points[todo]  # the drawn brows
    motion = Motion(model, np.stack(coeffs), float(tracked.track.fps), points=points)
    with Synthesizer(bases, k=k, method=method, power=power, blend=blend) as synth:
        renderer = synth.renderer
        gl_renderer = str(renderer.limits.get("GL_RENDERER", "?"))
        steps = synth.render_steps(motion)  # one step per frame of todo, in order
        for t, frame in enumerate(vid.read_frames(video)):
            if max_frames is not None and t >= max_frames:
                break
            if t not in wanted:
                continue
            to_base, driver = transforms[t], drivers[t]
            real = warp_image(frame, to_base, (width, height))
            step = next(steps)
            shape = step.shape
            inputs = BaselineInputs(bases, renderer, shape, step.weights)
            outputs = {"lipgl": step.frame}
            for name, baseline in baseline_fns.items():
                outputs[name] = baseline(inputs)
            real_pts = lm.detect_landmarks(real)
            if real_pts is None:  # the warp lost the face: fall back on the mapped track
                real_pts = driver
            iod = float(lm.inter_ocular(real_pts))
            box = metrics.points_box(real_pts[mouth], (width, height), pad=mouth_pad)
            opening["real"].append(float(lm.mouth_opening(real_pts)))
            for name, image in outputs.items():
                out_pts = lm.detect_landmarks(image)
                row = _scores(out_pts, real_pts, image, real, box, iod)
                for key, value in row.items():
                    per_frame[name][key].append(value)
                opening[name].append(
                    math.nan if out_pts is None else float(lm.mouth_opening(out_pts))
                )
            fitted_rows["mouth_px"].append(metrics.mean_point_error(shape, real_pts, indices=mouth))
            fitted_rows["face_px"].append(metrics.mean_point_error(shape, real_pts))
            fitted_rows["mouth_iod"].append(fitted_rows["mouth_px"][-1] / iod)
            fitted_rows["face_iod"].append(fitted_rows["face_px"][-1] / iod)
            if t in picks:
                sheet.append((t, {"real": real, **outputs}))
            if progress is not None:
                progress(len(opening["real"]), len(todo))
    scores = {}
    for name in names:
        rows = per_frame[name]
        scores[name] = {key: _nanmean(rows[key]) for key in _SCORES}
        scores[name]["no_face"] = int(np.sum(np.isnan(rows["mouth_px"])))
    fitted = {key: _nanmean(vals) for key, vals in fitted_rows.items()}
    settings = {
        "k": k,
        "method": method,
        "power": power,
        "align": align,
        "fit_indices": fit_idx.tolist(),
        "labels": list(bases.labels),
        "n_coeffs": int(model.n_coeffs),
        "mouth_pad": mouth_pad,
        "smooth": smooth if as_render else 0.0,
        "origin": origin if method == "paper" else None,
        "gl_renderer": gl_renderer,
    }
    return EvalResult(
        video=str(video),
        frames=tuple(todo),
        skipped=skipped,
        scores=scores,
        fitted=fitted,
        per_frame=per_frame,
        opening=opening,
        settings=settings,
        sheet=tuple(sheet),
    )


def _nanmean(values) -> float:
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan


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
    k: int | float | None = None,
    method: str = DEFAULTS.method,
    power: float = DEFAULTS.power,
    max_frames: int | None = None,
    out_video: str | Path | None = None,
    source=None,
    transfer: str | None = None,
    smooth: float = DEFAULTS.smooth,
    progress: Callable[[int, int], None] | None = None,
    blend=None,
) -> TransferResult:
    """Drive another person's base set with a clip; score how the mouth opening follows.

    The motion is carried over as ``lipgl render --transfer`` does
    (:func:`lipgl.realface.retarget.transfer_driver`): ``"retarget"`` (the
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
    k, method, power, smooth : shape model, texture-weight and fit settings.
    max_frames : int or None
    out_video : str, Path or None
        Where to write a side-by-side MP4 (driver | output), or None.
    source : BaseSet, folder or None
        The driver's own base set (needed by "match" and "labels").
    blend : lipgl.model.blend.Blend or None
        The texture-weight rule of the render (``Synthesizer(blend=)``).
    transfer : {"retarget", "match", "labels"} or None
        None: :func:`~lipgl.realface.retarget.default_transfer`'s choice ("labels"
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
    target, drive = transfer_driver(
        mode, tracked.track, bases, src, k=k, method=method, smooth=smooth
    )
    count = tracked.track.T
    drv_open = lm.mouth_opening(tracked.points) / lm.inter_ocular(tracked.points)
    out_open = np.full(count, math.nan)
    fps = float(tracked.track.fps)

    def frames():
        with Synthesizer(target, k=k, method=method, power=power, blend=blend) as synth:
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
