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

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from lipgl import landmarks as lm
from lipgl.errors import InputError, LandmarkError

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

    baseset: object
    frames: np.ndarray
    track: object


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
):
    """Base set from a clip (see :func:`select_bases`, which also says which frames).

    Returns
    -------
    lipgl.baseset.BaseSet
    """
    return select_bases(path, m=m, at=at, labels=labels).baseset
