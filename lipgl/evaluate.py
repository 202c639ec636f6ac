"""Base sets from real video, and the objective evaluation of lipgl against baselines.

Base selection (the paper's second method in Sec. 4.1)
------------------------------------------------------
:func:`select_base_frames` runs a PCA over the mouth points of every frame of a
clip (after a similarity alignment on the stable points, so that head motion
does not count as lip shape) and picks m frames that span the lip-shape space:
it starts from the most closed mouth (the paper's "N") and then adds, one at a
time, the frame farthest (in the top principal components) from all frames
chosen so far (farthest-point sampling). Farthest-point sampling reaches the
extremes of each component first, so the bases bracket the shapes of the clip
and the fit interpolates rather than extrapolates.

Evaluation
----------
:func:`evaluate` tracks a driving clip, maps each frame into the base set's
frame (a similarity transform estimated on the stable points: the head may sit
differently in another clip), fits the shape model to a subset of the points
(default: the lip points, like the paper's 10 tracked points), renders lipgl's
frame and the three baselines of :mod:`lipgl.baselines`, and compares each
with the real frame warped by the same transform: landmark errors measured by
re-detecting landmarks on every output with the same tracker, PSNR and SSIM on
the mouth region and the whole frame.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from lipgl import landmarks as lm
from lipgl import metrics
from lipgl.baselines import BASELINES, cross_dissolve, nearest_unwarped, nearest_warped
from lipgl.errors import FitError, InputError, LandmarkError

if TYPE_CHECKING:  # imported lazily: building a base set needs no GL, tracking no renderer
    from lipgl.baseset import BaseSet

# ---------------------------------------------------------------------------
# Similarity alignment (Procrustes)
# ---------------------------------------------------------------------------


def similarity_fit(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares similarity transform (scale, rotation, translation) taking src to dst.

    Parameters
    ----------
    src, dst : (p, 2) float
        Corresponding points, p >= 2.

    Returns
    -------
    (2, 3) float64 matrix ``M`` with ``dst ~= src @ M[:, :2].T + M[:, 2]``.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2 or src.shape[0] < 2:
        raise InputError(
            f"similarity_fit needs two (p, 2) arrays of the same shape, p >= 2; got "
            f"{src.shape} and {dst.shape}"
        )
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    s, d = src - ms, dst - md
    var = float((s**2).sum())
    if var == 0.0:
        raise InputError("similarity_fit: the source points all coincide")
    # complex-number form of the 2D similarity: d = z * s with z = a + ib
    a = float((s[:, 0] * d[:, 0] + s[:, 1] * d[:, 1]).sum()) / var
    b = float((s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]).sum()) / var
    rot = np.array([[a, -b], [b, a]])
    return np.hstack([rot, (md - rot @ ms)[:, None]])


def apply_similarity(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (2, 3) transform to points (..., 2) -> (..., 2)."""
    points = np.asarray(points, dtype=np.float64)
    return points @ matrix[:, :2].T + matrix[:, 2]


def warp_image(image: np.ndarray, matrix: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resample an image by a (2, 3) pixel-coordinate transform (bilinear, edge clamp).

    Parameters
    ----------
    image : (H, W, 3) uint8
        Source image; ``matrix`` maps its pixel coordinates to the output's.
    matrix : (2, 3) float
    size : (W_out, H_out)

    Returns
    -------
    (H_out, W_out, 3) uint8
    """
    lin = np.vstack([matrix, [0.0, 0.0, 1.0]])
    inv = np.linalg.inv(lin)
    # lipgl's pixel centres are at +0.5; ndimage samples at integer (row, col), so shift
    # both sides; ndimage wants the output->input map in (row, col) order
    a = inv[:2, :2]
    t = inv[:2, 2]
    # output (x, y) = (c + .5, r + .5) -> input x' = a @ (x, y) + t; input col = x' - .5
    rc_mat = np.array([[a[1, 1], a[1, 0]], [a[0, 1], a[0, 0]]])
    off_xy = a @ np.array([0.5, 0.5]) + t - 0.5
    rc_off = np.array([off_xy[1], off_xy[0]])
    width, height = int(size[0]), int(size[1])
    out = np.empty((height, width, image.shape[2]), dtype=np.uint8)
    for ch in range(image.shape[2]):
        res = ndimage.affine_transform(
            image[..., ch].astype(np.float64),
            rc_mat,
            offset=rc_off,
            output_shape=(height, width),
            order=1,
            mode="nearest",
        )
        out[..., ch] = np.clip(np.rint(res), 0, 255).astype(np.uint8)
    return out


# ---------------------------------------------------------------------------
# Base selection
# ---------------------------------------------------------------------------


def _default_indices(n: int) -> np.ndarray:
    if n == lm.SCHEME.n:
        return np.array(lm.MOUTH, dtype=np.int64)
    return np.arange(n, dtype=np.int64)


def align_to_stable(points: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Similarity-align every frame's scheme points on the STABLE points.

    Parameters
    ----------
    points : (T, N, 2) float
        Scheme points per frame.
    reference : (N, 2) float or None
        Target shape; default: the mean over frames.

    Returns
    -------
    (T, N, 2) float64 aligned points.
    """
    points = np.asarray(points, dtype=np.float64)
    stable = list(lm.STABLE)
    ref = points.mean(axis=0) if reference is None else np.asarray(reference, dtype=np.float64)
    out = np.empty_like(points)
    for t in range(points.shape[0]):
        matrix = similarity_fit(points[t, stable], ref[stable])
        out[t] = apply_similarity(matrix, points[t])
    return out


def select_base_frames(
    points: np.ndarray,
    m: int = 6,
    indices: Sequence[int] | None = None,
    exclude: Sequence[int] = (),
    variance: float = 0.95,
) -> np.ndarray:
    """Pick m frames whose lip shapes span the clip's lip-shape space.

    Method: (1) with the lipgl scheme (N = 48 points), align every frame on the
    STABLE points; (2) PCA over the selected points (default: the mouth) of all
    frames; keep the top components explaining ``variance`` of the variance
    (at most m - 1, at least 1); (3) seed with the most closed mouth (smallest
    vertical extent of the selected points, or the inner-lip opening with the
    scheme); (4) farthest-point sampling in the kept PC space.

    Parameters
    ----------
    points : (T, n, 2) float
        Points per frame.
    m : int
        Number of frames to pick, 1 <= m <= T - len(exclude).
    indices : sequence of int or None
        Points that describe the lip shape; default: ``MOUTH`` for the lipgl
        scheme, all points otherwise.
    exclude : sequence of int
        Frames that may not be picked (e.g. frames where no face was found).
    variance : float
        Fraction of the variance the kept components must explain.

    Returns
    -------
    (m,) int64 frame indices, in the order picked (the closed mouth first).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[2] != 2:
        raise InputError(f"points must be (T, n, 2), got shape {points.shape}")
    count, n = points.shape[:2]
    allowed = np.setdiff1d(np.arange(count), np.asarray(exclude, dtype=np.int64))
    if not 1 <= m <= allowed.size:
        raise InputError(
            f"cannot pick {m} base frames from {allowed.size} usable frames "
            f"({count} in the clip, {count - allowed.size} excluded); choose 1 <= m <= "
            f"{allowed.size}"
        )
    idx = _default_indices(n) if indices is None else np.asarray(indices, dtype=np.int64)
    scheme = n == lm.SCHEME.n
    aligned = align_to_stable(points) if scheme else points
    shapes = aligned[:, idx, :]
    if not scheme:  # no stable points: remove translation only
        shapes = shapes - shapes.mean(axis=1, keepdims=True)
    flat = shapes.reshape(count, -1)
    centred = flat - flat[allowed].mean(axis=0)
    _, sing, vt = np.linalg.svd(centred[allowed], full_matrices=False)
    eig = sing**2
    total = float(eig.sum())
    if total == 0.0:
        k = 1
    else:
        cumulative = np.cumsum(eig) / total
        k = int(np.searchsorted(cumulative, variance) + 1)
    k = max(1, min(k, max(m - 1, 1), vt.shape[0]))
    coords = centred @ vt[:k].T  # (T, k)

    if scheme:
        opening = lm.mouth_opening(aligned)
    else:
        opening = shapes[..., 1].max(axis=1) - shapes[..., 1].min(axis=1)
    chosen = [int(allowed[np.argmin(opening[allowed])])]
    dist = np.linalg.norm(coords - coords[chosen[0]], axis=1)
    mask = np.full(count, False)
    mask[allowed] = True
    while len(chosen) < m:
        cand = np.where(mask, dist, -np.inf)
        cand[chosen] = -np.inf
        nxt = int(np.argmax(cand))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(coords - coords[nxt], axis=1))
    return np.array(chosen, dtype=np.int64)


_AT_ITEM = re.compile(r"^([^=,\s]+)=([0-9]*\.?[0-9]+)s?$")


def parse_at(text: str) -> dict[str, float]:
    """Parse ``"A=1.04s,I=2.0s"`` into ``{"A": 1.04, "I": 2.0}`` (label -> seconds).

    The unit suffix ``s`` is optional; labels must be unique.

    Raises
    ------
    InputError
        An item is not ``LABEL=SECONDS``, or a label repeats.
    """
    out: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip().replace(" ", "")
        if not item:
            continue
        match = _AT_ITEM.match(item)
        if match is None:
            raise InputError(
                f"cannot read {item!r} in --at {text!r}: write LABEL=SECONDS, e.g. A=1.04s,I=2.0s"
            )
        label, seconds = match.group(1), float(match.group(2))
        if label in out:
            raise InputError(f"label {label!r} appears twice in --at {text!r}")
        out[label] = seconds
    if not out:
        raise InputError(f"--at {text!r} names no frames: write LABEL=SECONDS, e.g. A=1.04s")
    return out


def parse_points(text: str) -> tuple[int, ...]:
    """Parse ``--fit-points``: scheme group names and/or point indices, comma separated.

    ``"MOUTH"``, ``"OUTER_LIP,JAW"``, ``"0,3,6,9"`` or a mix; groups are those of
    :data:`lipgl.landmarks.SCHEME` (OUTER_LIP, INNER_LIP, MOUTH, JAW, NOSE, EYES,
    STABLE, EYE_OUTER). Returns the unique indices in the order given.
    """
    out: list[int] = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        if item.upper() in lm.SCHEME.groups:
            out.extend(lm.SCHEME.groups[item.upper()])
        elif item.isdigit() and int(item) < lm.SCHEME.n:
            out.append(int(item))
        else:
            raise InputError(
                f"cannot read {item!r} in --fit-points {text!r}: give point indices "
                f"0..{lm.SCHEME.n - 1} or groups {', '.join(lm.SCHEME.groups)}"
            )
    if not out:
        raise InputError(f"--fit-points {text!r} names no points")
    return tuple(dict.fromkeys(out))


@dataclass(frozen=True)
class BaseSelection:
    """A base set made from a clip, with where its frames came from.

    Attributes
    ----------
    baseset : lipgl.baseset.BaseSet
        m frames of the clip and their scheme points; triangles automatic.
    frames : (m,) int64
        Frame number of each base in the clip, in label order.
    track : lipgl.landmarks.TrackResult
        The landmarks of the whole clip (missing frames reported there).
    """

    baseset: BaseSet
    frames: np.ndarray
    track: lm.TrackResult


def select_bases(
    path: str | Path,
    m: int = 6,
    at: str | dict[str, float] | None = None,
    labels: Sequence[str] | None = None,
    max_gap: int = 5,
) -> BaseSelection:
    """Build a base set from a clip: automatic PCA selection, or frames named by time.

    Parameters
    ----------
    path : str or Path
        The clip.
    m : int
        Number of bases for the automatic selection (ignored with ``at``).
    at : str, dict of label -> seconds, or None
        Frames by time, e.g. ``"A=1.04s,I=2.0s"`` (see :func:`parse_at`); the
        frame nearest to each time is taken.
    labels : sequence of str or None
        Labels for the automatic selection; default ``"B0".."B{m-1}"``.
    max_gap : int
        Passed to :func:`lipgl.landmarks.track_video`.

    Returns
    -------
    BaseSelection
    """
    from lipgl import video
    from lipgl.baseset import BaseSet

    path = Path(path)
    tracked = lm.track_video(path, max_gap=max_gap)
    points = tracked.points
    count = points.shape[0]
    fps = float(tracked.track.fps)
    missing = set(tracked.missing)
    if at is not None:
        wanted = parse_at(at) if isinstance(at, str) else dict(at)
        if labels is not None:
            raise InputError("give either --at (which names the labels) or --labels, not both")
        names = list(wanted)
        frames = []
        for label, seconds in wanted.items():
            frame = int(round(seconds * fps))
            if not 0 <= frame < count:
                raise InputError(
                    f"--at {label}={seconds}s is frame {frame}, outside {path} "
                    f"({count} frames at {fps:g} fps, {count / fps:.2f} s)"
                )
            if frame in missing:
                raise LandmarkError(
                    f"--at {label}={seconds}s is frame {frame} of {path}, where no face was "
                    "found; pick another time"
                )
            frames.append(frame)
        if len(set(frames)) != len(frames):
            raise InputError(f"--at names the same frame twice in {path}: frames {frames}")
    else:
        frames = [int(f) for f in select_base_frames(points, m=m, exclude=sorted(missing))]
        # keep the clip's order so labels B0.. follow time
        frames.sort()
        names = [f"B{j}" for j in range(m)] if labels is None else [str(x) for x in labels]
        if len(names) != m:
            raise InputError(f"{len(names)} labels given for m = {m} bases: give exactly m labels")
    want = set(frames)
    images = {}
    for i, frame in enumerate(video.read_frames(path)):
        if i in want:
            images[i] = frame
        if len(images) == len(want):
            break
    if len(images) != len(want):
        raise InputError(f"{path}: frames {sorted(want - set(images))} could not be read")
    baseset = BaseSet(
        images=np.stack([images[f] for f in frames]),
        points=np.stack([points[f] for f in frames]),
        labels=tuple(names),
    )
    return BaseSelection(baseset=baseset, frames=np.array(frames, dtype=np.int64), track=tracked)


def bases_from_video(
    path: str | Path,
    m: int = 6,
    at: str | dict[str, float] | None = None,
    labels: Sequence[str] | None = None,
    max_gap: int = 5,
):
    """Base set from a clip (see :func:`select_bases`, which also says which frames).

    Returns
    -------
    lipgl.baseset.BaseSet
    """
    return select_bases(path, m=m, at=at, labels=labels, max_gap=max_gap).baseset


# ---------------------------------------------------------------------------
# Evaluation against the real frames
# ---------------------------------------------------------------------------

#: Methods in table order: lipgl, then the baselines of :mod:`lipgl.baselines`.
METHODS = ("lipgl", *BASELINES)

_SCORES = (
    "mouth_px",
    "mouth_iod",
    "face_px",
    "face_iod",
    "psnr_mouth",
    "psnr_frame",
    "ssim_mouth",
    "ssim_frame",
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
        Frames left out and why: ``"excluded"`` (asked, e.g. the base frames) and
        ``"no_face"`` (no face in the driver: interpolated by the tracker, no ground
        truth).
    scores : dict of method -> dict of score -> float
        Means over the evaluated frames. ``mouth_px``/``face_px``: mean point
        error (px) between the landmarks re-detected on the output and those
        detected on the real frame, on the lip points / all scheme points;
        ``*_iod``: the same divided by the real frame's inter-ocular distance;
        ``psnr_*`` (dB) and ``ssim_*`` on the mouth box (around the real lip
        landmarks, padded) and the whole frame; ``no_face``: frames where the
        tracker found no face on the output (left out of the landmark means).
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


def _load_baseset(baseset):
    from lipgl.baseset import BaseSet

    if isinstance(baseset, (str, Path)):
        return BaseSet.load(baseset)
    return baseset


def _check_scheme_baseset(baseset, what: str) -> None:
    if baseset.n != lm.SCHEME.n:
        raise InputError(
            f"{what} has {baseset.n} points per base, but the evaluation needs the "
            f"{lm.SCHEME.n}-point lipgl landmark scheme: build it with `lipgl bases VIDEO`"
        )


def _frame_transform(driver_points, reference, align: str) -> np.ndarray:
    if align == "similarity":
        stable = list(lm.STABLE)
        return similarity_fit(driver_points[stable], reference[stable])
    return np.eye(2, 3)


def _scores(out_pts, real_pts, out_img, real_img, box, iod) -> dict[str, float]:
    mouth = list(lm.MOUTH)
    row = {}
    if out_pts is None:
        for key in ("mouth_px", "mouth_iod", "face_px", "face_iod"):
            row[key] = math.nan
    else:
        row["mouth_px"] = metrics.mean_point_error(out_pts, real_pts, indices=mouth)
        row["mouth_iod"] = row["mouth_px"] / iod
        row["face_px"] = metrics.mean_point_error(out_pts, real_pts)
        row["face_iod"] = row["face_px"] / iod
    row["psnr_mouth"] = metrics.psnr(out_img, real_img, box=box)
    row["psnr_frame"] = metrics.psnr(out_img, real_img)
    row["ssim_mouth"] = metrics.ssim(out_img, real_img, box=box)
    row["ssim_frame"] = metrics.ssim(out_img, real_img)
    return row


def _sheet_picks(count: int, wanted: int) -> set[int]:
    if wanted <= 0 or count == 0:
        return set()
    return {int(round(x)) for x in np.linspace(0, count - 1, min(wanted, count))}


def evaluate(
    baseset,
    video: str | Path,
    fit_indices: Sequence[int] | None = None,
    exclude_frames: Sequence[int] = (),
    align: str = "similarity",
    k: int | float | None = None,
    method: str = "joint",
    power: float = 3.0,
    max_frames: int | None = None,
    sheet_frames: int = 4,
    mouth_pad: float = 0.25,
    progress: Callable[[int, int], None] | None = None,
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
        Driver frames not to evaluate (the base frames, for a within-clip drive).
    align : {"similarity", "none"}
        ``"similarity"``: per frame, map the driver's points and image into the
        base frame by the similarity transform that takes the driver's STABLE
        points onto the base set's mean STABLE points; ``"none"``: use them as
        they are (the clip must have the bases' frame size).
    k, method : passed to ``ShapeModel.from_baseset``. The default "joint" is
        the centred model: on real tracks the paper's uncentred model loses to
        the warped-nearest-base baseline (docs/results.md, settings table).
    power : float
        Exponent of the inverse-distance texture weights; default 3, the best
        landmark margin on the GRID clips (docs/results.md).
    max_frames : int or None
        Evaluate only the first frames of the clip.
    sheet_frames : int
        How many frames to keep for the contact sheet.
    mouth_pad : float
        Padding of the mouth box, as a fraction of the lips' extent.
    progress : callable(done, total) or None

    Returns
    -------
    EvalResult
    """
    from lipgl import video as vid
    from lipgl.render import Renderer
    from lipgl.shape import ShapeModel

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
    model = ShapeModel.from_baseset(bases, k=k, method=method)
    excluded = set(int(f) for f in exclude_frames)
    no_face = set(tracked.missing)
    skipped = {
        "excluded": tuple(sorted(excluded & set(range(tracked.track.T)))),
        "no_face": tuple(sorted(no_face - excluded)),
    }
    todo = [t for t in range(tracked.track.T) if t not in excluded and t not in no_face]
    if not todo:
        raise InputError(f"no frame of {video} is left to evaluate (all excluded or without face)")
    picks = {todo[i] for i in _sheet_picks(len(todo), sheet_frames)}
    per_frame = {name: {key: [] for key in _SCORES} for name in METHODS}
    fitted_rows = {key: [] for key in ("mouth_px", "mouth_iod", "face_px", "face_iod")}
    opening = {name: [] for name in ("real", *METHODS)}
    sheet = []
    mouth = list(lm.MOUTH)
    wanted = set(todo)
    with Renderer(bases) as renderer:
        gl_renderer = str(renderer.limits.get("GL_RENDERER", "?"))
        for t, frame in enumerate(vid.read_frames(video)):
            if max_frames is not None and t >= max_frames:
                break
            if t not in wanted:
                continue
            matrix = _frame_transform(tracked.points[t], reference, align)
            driver = apply_similarity(matrix, tracked.points[t])
            real = warp_image(frame, matrix, (width, height))
            try:
                coeffs = model.fit(driver[fit_idx], fit_idx)
            except FitError as exc:
                raise FitError(f"{video}, frame {t}: {exc}") from exc
            shape = model.reconstruct(coeffs)
            weights = model.texture_weights(coeffs, power=power)
            outputs = {
                "lipgl": renderer.render(shape, weights),
                "nearest": nearest_unwarped(bases, weights),
                "nearest_warped": nearest_warped(renderer, shape, weights),
                "dissolve": cross_dissolve(bases, weights),
            }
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
    for name in METHODS:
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


# ---------------------------------------------------------------------------
# Output: table, JSON, contact sheet
# ---------------------------------------------------------------------------

_COLUMNS = (
    ("mouth_px", "mouth px", "{:.2f}"),
    ("mouth_iod", "mouth/IOD", "{:.4f}"),
    ("face_px", "face px", "{:.2f}"),
    ("face_iod", "face/IOD", "{:.4f}"),
    ("psnr_mouth", "PSNR mouth", "{:.2f}"),
    ("psnr_frame", "PSNR frame", "{:.2f}"),
    ("ssim_mouth", "SSIM mouth", "{:.4f}"),
    ("ssim_frame", "SSIM frame", "{:.4f}"),
    ("no_face", "no face", "{:d}"),
)


def format_table(result: EvalResult, markdown: bool = False) -> str:
    """The scores as a plain-text (or Markdown) table, one row per method.

    Landmark errors: lower is better; PSNR (dB) and SSIM: higher is better.
    """
    head = ["method"] + [title for _, title, _ in _COLUMNS]
    rows = []
    for name in METHODS:
        s = result.scores[name]
        rows.append([name] + [fmt.format(s[key]) for key, _, fmt in _COLUMNS])
    fit = result.fitted
    rows.append(
        ["lipgl fitted shape", f"{fit['mouth_px']:.2f}", f"{fit['mouth_iod']:.4f}"]
        + [f"{fit['face_px']:.2f}", f"{fit['face_iod']:.4f}"]
        + ["-"] * (len(_COLUMNS) - 4)
    )
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = []
    for r in [head, *rows]:
        cells = [r[0].ljust(widths[0])] + [
            c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True)
        ]
        lines.append("  ".join(cells))
    lines.insert(1, "-" * len(lines[0]))
    skipped = ", ".join(f"{why}: {len(frames)}" for why, frames in result.skipped.items())
    lines.append(
        f"{len(result.frames)} frames of {result.video} evaluated ({skipped} left out); "
        "landmark errors re-detected on each output, lower is better; PSNR/SSIM higher is better"
    )
    if result.skipped.get("no_face"):
        frames = ", ".join(str(t) for t in result.skipped["no_face"])
        lines.append(f"no face found in driver frames {frames}: not scored (no ground truth)")
    for name in METHODS:
        failed = [
            t
            for t, v in zip(result.frames, result.per_frame[name]["mouth_px"], strict=True)
            if math.isnan(v)
        ]
        if failed:
            lines.append(
                f"{name}: no face re-detected on output frames {', '.join(map(str, failed))}"
            )
    return "\n".join(lines)


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return value


def to_json(result: EvalResult) -> dict:
    """The result as plain JSON data (NaN -> null, inf -> "inf"; no images)."""
    return _jsonable(
        {
            "format": "lipgl-eval",
            "version": 1,
            "video": result.video,
            "frames": list(result.frames),
            "skipped": result.skipped,
            "scores": result.scores,
            "fitted": result.fitted,
            "settings": result.settings,
            "per_frame": result.per_frame,
            "opening": result.opening,
        }
    )


def _atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".partial-", dir=path.parent, suffix=path.suffix)
    os.close(fd)
    try:
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; an output file should be readable as usual
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(result: EvalResult, path: str | Path) -> Path:
    """Write :func:`to_json` to a file (atomically)."""
    text = json.dumps(to_json(result), indent=1)
    return _atomic_write(Path(path), lambda p: p.write_text(text + "\n", encoding="utf-8"))


def contact_sheet(
    rows: Sequence[tuple[str, dict[str, np.ndarray]]],
    columns: Sequence[str] = ("real", *METHODS),
    crop: tuple[int, int, int, int] | None = None,
    cell_height: int = 150,
) -> np.ndarray:
    """Grid of images: one row per frame, one column per method, titled.

    Parameters
    ----------
    rows : sequence of (row title, {column name: (H, W, 3) uint8})
    columns : column names, in order
    crop : (x0, y0, x1, y1) or None
        Region of each image to show (e.g. the face).
    cell_height : int
        Height of each cell in pixels (aspect kept).

    Returns
    -------
    (H_sheet, W_sheet, 3) uint8
    """
    from PIL import Image, ImageDraw

    if not rows:
        raise InputError("contact sheet needs at least one row")
    title_h, label_w = 16, 70
    first = next(iter(rows[0][1].values()))
    x0, y0, x1, y1 = crop if crop is not None else (0, 0, first.shape[1], first.shape[0])
    cell_w = max(1, int(round(cell_height * (x1 - x0) / (y1 - y0))))
    sheet = Image.new("RGB", (label_w + cell_w * len(columns), title_h + cell_height * len(rows)))
    draw = ImageDraw.Draw(sheet)
    for c, name in enumerate(columns):
        draw.text((label_w + c * cell_w + 3, 2), name, fill=(255, 255, 255))
    for r, (title, images) in enumerate(rows):
        top = title_h + r * cell_height
        draw.text((3, top + cell_height // 2 - 6), title, fill=(255, 255, 255))
        for c, name in enumerate(columns):
            tile = Image.fromarray(np.ascontiguousarray(images[name][y0:y1, x0:x1]))
            tile = tile.resize((cell_w, cell_height), Image.Resampling.LANCZOS)
            sheet.paste(tile, (label_w + c * cell_w, top))
    return np.asarray(sheet)


def face_crop(result: EvalResult, size: tuple[int, int], pad: float = 0.1, region: str = "face"):
    """A box around the face (or the mouth) in the sheet's real frames, for :func:`contact_sheet`.

    ``region``: ``"face"`` (all scheme points) or ``"mouth"`` (the lip points, padded
    by 60 % of their extent so that chin and nose stay in view).
    """
    if region not in ("face", "mouth"):
        raise InputError(f"region must be 'face' or 'mouth', got {region!r}")
    boxes = []
    for _, images in result.sheet:
        pts = lm.detect_landmarks(images["real"])
        if pts is not None:
            if region == "mouth":
                boxes.append(metrics.points_box(pts[list(lm.MOUTH)], size, pad=0.6))
            else:
                boxes.append(metrics.points_box(pts, size, pad=pad))
    if not boxes:
        return None
    arr = np.array(boxes)
    return (int(arr[:, 0].min()), int(arr[:, 1].min()), int(arr[:, 2].max()), int(arr[:, 3].max()))


def write_sheet(
    result: EvalResult,
    path: str | Path,
    cell_height: int = 150,
    colors: int | None = None,
    region: str = "face",
) -> Path:
    """Write the contact sheet of an EvalResult (real | lipgl | baselines) as PNG, atomically.

    ``region``: crop every cell to the ``"face"`` or the ``"mouth"`` (see :func:`face_crop`).
    ``colors``: quantise to a palette of that many colours (a much smaller file, for
    sheets committed to the docs); None keeps full RGB.
    """
    from PIL import Image

    if not result.sheet:
        raise InputError("the result holds no frames for a contact sheet (sheet_frames=0)")
    first = result.sheet[0][1]["real"]
    crop = face_crop(result, (first.shape[1], first.shape[0]), region=region)
    rows = [(f"frame {t}", images) for t, images in result.sheet]
    picture = Image.fromarray(contact_sheet(rows, crop=crop, cell_height=cell_height))
    if colors is not None:
        picture = picture.quantize(colors=int(colors), dither=Image.Dither.NONE)
    return _atomic_write(Path(path), lambda p: picture.save(p, format="PNG", optimize=True))


# ---------------------------------------------------------------------------
# Experiment B: another person's motion, no ground truth
# ---------------------------------------------------------------------------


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
    """

    video: str
    frames: tuple[int, ...]
    missing: tuple[int, ...]
    driver_opening: np.ndarray
    output_opening: np.ndarray
    correlation: float
    no_face: int


def retarget_mouth(
    driver: np.ndarray, target_reference: np.ndarray, target_neutral: np.ndarray
) -> np.ndarray:
    """Carry a driver's lip motion onto another face (displacement retargeting).

    Every driver frame is similarity-aligned (STABLE points) onto the target's
    mean face, so that head pose and face size are removed; the lip points'
    displacement from the driver's most closed mouth is then added to the
    target's most closed mouth.

    Parameters
    ----------
    driver : (T, N, 2) float
        Driver scheme points per frame.
    target_reference : (N, 2) float
        The target's mean shape (e.g. the mean of its bases).
    target_neutral : (N, 2) float
        The target's closed-mouth shape (its base with the smallest opening).

    Returns
    -------
    (T, p, 2) float64: target lip points (``landmarks.MOUTH``) per frame.
    """
    aligned = align_to_stable(driver, reference=target_reference)
    mouth = list(lm.MOUTH)
    neutral = aligned[int(np.argmin(lm.mouth_opening(aligned)))]
    return target_neutral[mouth] + (aligned[:, mouth] - neutral[mouth])


def lip_motion(points: np.ndarray) -> np.ndarray:
    """Lip displacement from the most closed mouth, head pose and face size removed.

    Parameters
    ----------
    points : (T, N, 2) float
        Scheme points per frame of one clip.

    Returns
    -------
    (T, p, 2) float64: lip points (``MOUTH``), aligned on the STABLE points,
    minus those of the clip's most closed mouth, in a canonical frame where the
    mean face's outer eye corners are at (0, 0) and (1, 0) (so in units of the
    inter-ocular distance, and the same for two clips whatever their head roll).
    """
    aligned = align_to_stable(points)
    mean = aligned.mean(axis=0)
    eyes = list(lm.EYE_OUTER)
    canonical = similarity_fit(mean[eyes], np.array([[0.0, 0.0], [1.0, 0.0]]))
    aligned = apply_similarity(canonical, aligned)
    mouth = aligned[:, list(lm.MOUTH)]
    neutral = mouth[int(np.argmin(lm.mouth_opening(aligned)))]
    return mouth - neutral


def match_bases(path: str | Path, source: BaseSelection, max_gap: int = 5) -> BaseSelection:
    """Bases from another person's clip whose lip shapes match the source's bases.

    For the paper's experiment B the two base sets must hold the same lip
    shapes under the same labels (A I U E O N in the paper). For automatically
    chosen bases this picks, for each source base in turn, the target frame
    whose :func:`lip_motion` is nearest to that base's (each frame once), and
    gives it the source base's label.

    Parameters
    ----------
    path : str or Path
        The target person's clip.
    source : BaseSelection
        The driver's bases (from :func:`select_bases`, which keeps the track).

    Returns
    -------
    BaseSelection with the source's labels.
    """
    from lipgl import video
    from lipgl.baseset import BaseSet

    tracked = lm.track_video(path, max_gap=max_gap)
    wanted = lip_motion(source.track.points)[source.frames]
    motion = lip_motion(tracked.points)
    free = np.ones(len(motion), dtype=bool)
    free[list(tracked.missing)] = False
    frames = []
    for j in range(len(wanted)):
        cost = np.linalg.norm((motion - wanted[j]).reshape(len(motion), -1), axis=1)
        cost[~free] = np.inf
        best = int(np.argmin(cost))
        if not np.isfinite(cost[best]):
            raise InputError(f"{path} has too few frames with a face to match {len(wanted)} bases")
        frames.append(best)
        free[best] = False
    want = set(frames)
    images = {i: f for i, f in enumerate(video.read_frames(path)) if i in want}
    baseset = BaseSet(
        images=np.stack([images[f] for f in frames]),
        points=np.stack([tracked.points[f] for f in frames]),
        labels=tuple(source.baseset.labels),
    )
    return BaseSelection(baseset=baseset, frames=np.array(frames, dtype=np.int64), track=tracked)


def _side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    from PIL import Image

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
    method: str = "paper",
    power: float = 1.0,
    max_frames: int | None = None,
    out_video: str | Path | None = None,
    source=None,
) -> TransferResult:
    """Drive another person's base set with a clip; score how the mouth opening follows.

    Without ``source`` ("retarget"): the lip points of the driver are
    retargeted onto the target face with :func:`retarget_mouth`, the target's
    shape model is fitted to them (the paper's Sec. 3 least squares on the lip
    points) and lipgl renders the frame. With ``source`` (the paper's
    experiment B, "same coefficients"): the driver is fitted on the source
    person's base set (similarity-aligned like :func:`evaluate`), and the
    coefficients are carried to the target's bases of the same labels with
    ``ShapeModel.transfer`` (label-matched bases: :func:`match_bases`).
    There is no ground truth, so the score is the correlation over time
    between the driver's mouth opening and the opening re-detected on the output.

    Parameters
    ----------
    baseset : BaseSet or folder
        The target person's bases (lipgl landmark scheme).
    video : str or Path
        The driving clip (another person).
    k, method, power : shape model and texture-weight settings.
    max_frames : int or None
    out_video : str, Path or None
        Where to write a side-by-side MP4 (driver | output), or None.
    source : BaseSet, folder or None
        The driver's own base set, with the target's labels.

    Returns
    -------
    TransferResult
    """
    from lipgl import video as vid
    from lipgl.render import Renderer
    from lipgl.shape import ShapeModel

    bases = _load_baseset(baseset)
    _check_scheme_baseset(bases, "the target base set")
    tracked = lm.track_video(video, max_frames=max_frames)
    points = np.asarray(bases.points, dtype=np.float64)
    neutral = points[int(np.argmin(lm.mouth_opening(points)))]
    targets = retarget_mouth(tracked.points, points.mean(axis=0), neutral)
    model = ShapeModel.from_baseset(bases, k=k, method=method)
    mouth = np.array(lm.MOUTH, dtype=np.int64)
    drv_open = lm.mouth_opening(tracked.points) / lm.inter_ocular(tracked.points)
    out_open = np.full(tracked.track.T, math.nan)
    fps = float(tracked.track.fps)

    if source is not None:
        src = _load_baseset(source)
        _check_scheme_baseset(src, "the source base set")
        src_model = ShapeModel.from_baseset(src, k=k, method=method)
        model = ShapeModel.from_baseset(bases, k=k, method=method)  # with labels for transfer
        src_ref = np.asarray(src.points, dtype=np.float64).mean(axis=0)

    def coefficients(t):
        if source is None:
            return model.fit(targets[t], mouth)
        matrix = _frame_transform(tracked.points[t], src_ref, "similarity")
        driver = apply_similarity(matrix, tracked.points[t])
        return src_model.transfer(src_model.fit(driver[mouth], mouth), model)

    def frames():
        with Renderer(bases) as renderer:
            for t, frame in enumerate(vid.read_frames(video)):
                if t >= tracked.track.T:
                    break
                coeffs = coefficients(t)
                weights = model.texture_weights(coeffs, power=power)
                image = renderer.render(model.reconstruct(coeffs), weights)
                found = lm.detect_landmarks(image)
                if found is not None:
                    out_open[t] = lm.mouth_opening(found) / lm.inter_ocular(found)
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
        frames=tuple(range(tracked.track.T)),
        missing=tuple(tracked.missing),
        driver_opening=drv_open,
        output_opening=out_open,
        correlation=float(corr),
        no_face=int((~ok).sum()),
    )
