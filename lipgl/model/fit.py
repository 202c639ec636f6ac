"""Fitting a shape model to a subset of tracked points (the paper's Sec. 3).

A model ``z = mean + A c`` (see :mod:`lipgl.model.shape`) is fitted to p tracked
points by least squares on the 2p rows of ``A`` that belong to them, optionally
with a Gaussian prior on ``c`` (ridge), a clamp, and a similarity alignment of
the sample frame onto the model frame. These are plain functions of a
:class:`~lipgl.model.shape.ShapeModel`, and they are its methods of the same
names too (``ShapeModel.fit = fit`` and so on: ``model.fit(...)`` is
``fit(model, ...)``, the ``model`` parameter being ``self``).

The dependency runs one way: :mod:`lipgl.model.shape` imports this module, and
this module imports nothing from it. It reads a model only through the public
side that :class:`FitModel` lists (``basis``, ``mean_shape``, ``base_coeffs``,
``all_components``, ...), so any object with those serves; the prior of the
ridge and the clamp (the bases' own coefficients' mean and variance) is
computed here, from ``base_coeffs``.

Shapes are 2n-vectors ``[x_1 .. x_n, y_1 .. y_n]`` (:func:`to_vector`).
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy.ndimage import gaussian_filter1d

from lipgl.errors import FitError, InputError, TrackError
from lipgl.geometry import Similarity
from lipgl.settings import FIT_TRACK_SMOOTH

if TYPE_CHECKING:
    from lipgl.model.track import Track

__all__ = [
    "FitModel",
    "to_vector",
    "to_points",
    "max_fit_components",
    "default_fit_components",
    "fit_noise_gain",
    "fit",
    "fit_track",
    "smooth_frames",
]

#: rounds of the alternating alignment / fit before fit(align=True) gives up converging
_ALIGN_ROUNDS = 100


class FitModel(Protocol):
    """What the fitting functions read of a model ``z = mean + A c``: ShapeModel has it all.

    Arrays in :func:`to_vector`'s order; ``c`` is ``n_coeffs`` long.
    """

    @property
    def method(self) -> str: ...  # "paper" (x and y share the components) or "joint"

    @property
    def n(self) -> int: ...  # points per shape

    @property
    def k(self) -> int: ...  # components kept (per axis for "paper")

    @property
    def rank(self) -> int: ...  # components the bases support

    @property
    def n_coeffs(self) -> int: ...

    @property
    def basis(self) -> np.ndarray: ...  # (2n, n_coeffs) A, orthonormal columns

    @property
    def mean_shape(self) -> np.ndarray: ...  # (n, 2) the mean, as points

    @property
    def all_components(self) -> np.ndarray: ...  # (n, rank) "paper", (2n, rank) "joint"

    @property
    def base_points(self) -> np.ndarray: ...  # (m, n, 2)

    @property
    def base_coeffs(self) -> np.ndarray: ...  # (m, n_coeffs) each base's projection

    def with_k(self, k: int) -> FitModel: ...  # the same model with k components


def to_vector(points: np.ndarray) -> np.ndarray:
    """(..., n, 2) points -> (..., 2n) vectors ``[x_1 .. x_n, y_1 .. y_n]``."""
    return np.concatenate([points[..., 0], points[..., 1]], axis=-1)


def to_points(z: np.ndarray) -> np.ndarray:
    """(..., 2n) vectors -> (..., n, 2) points (the inverse of :func:`to_vector`)."""
    n = z.shape[-1] // 2
    return np.stack([z[..., :n], z[..., n:]], axis=-1)


def _check_indices(model: FitModel, indices, of_track: bool = False) -> np.ndarray:
    """(p,) int64 indices, checked; ``of_track``: they come from a Track (TrackError)."""
    idx = np.asarray(indices)
    if idx.ndim != 1 or idx.size == 0:
        raise FitError(f"indices must be a non-empty (p,) array, got shape {idx.shape}")
    if not np.issubdtype(idx.dtype, np.integer):
        raise FitError(f"indices must be integers (point numbers), got dtype {idx.dtype}")
    idx = idx.astype(np.int64)
    bad = np.flatnonzero((idx < 0) | (idx >= model.n))
    if bad.size:
        column, point = int(bad[0]), int(idx[bad[0]])
        if of_track:  # a whole track out of range: most likely made for other bases
            raise TrackError(
                f"track column {column} is point index {point}, but the model has points "
                f"0..{model.n - 1}; the track was made for another base set"
            )
        raise FitError(
            f"tracked column {column} is point index {point}, out of "
            f"range 0..{model.n - 1} for a model of {model.n} points"
        )
    uniq, counts = np.unique(idx, return_counts=True)
    if (counts > 1).any():
        dup = int(uniq[counts > 1][0])
        cols = np.flatnonzero(idx == dup).tolist()
        raise FitError(
            f"point index {dup} is tracked twice (columns {cols}); indices must be unique"
        )
    return idx


def _prior(model: FitModel) -> tuple[np.ndarray, np.ndarray]:
    """(n_coeffs,) mean and variance of the bases' own coefficients: the prior per component.

    The variance is the sample one (``ddof=1``), floored at 1e-12 of the largest
    (and above 0), so that every component has a finite weight.
    """
    coeffs = model.base_coeffs
    var = coeffs.var(axis=0, ddof=1)
    return coeffs.mean(axis=0), np.maximum(var, 1e-12 * max(float(var.max()), 1e-300))


def _check_options(ridge, clamp) -> tuple[float, float | None]:
    ridge = float(ridge)
    if not (np.isfinite(ridge) and ridge >= 0.0):
        raise InputError(f"ridge must be a finite number >= 0, got {ridge}")
    if clamp is not None:
        clamp = float(clamp)
        if not (np.isfinite(clamp) and clamp > 0.0):
            raise InputError(f"clamp must be a positive number of sigmas or None, got {clamp}")
    return ridge, clamp


def _underdetermined(model: FitModel, idx: np.ndarray) -> str:
    p, k = len(idx), model.k
    best = max_fit_components(model, idx)
    if model.method == "paper" and p < k:
        return (
            f"{p} tracked points give {p} equations per axis, fewer than the model's "
            f"k={k} components per axis (method='paper' shares P^j between x and y); "
            f"use k <= {best} (ShapeModel.max_fit_components), method='joint', or ridge > 0"
        )
    if model.method == "joint" and 2 * p < k:
        return (
            f"{p} tracked points give {2 * p} equations, fewer than the model's "
            f"k={k} components; use k <= {best}, or ridge > 0"
        )
    return (
        f"the tracked points {idx.tolist()} do not determine all {k} components "
        f"(they barely move in some of them); use k <= {best} "
        "(ShapeModel.max_fit_components), track other points, or ridge > 0"
    )


def _solver(
    model: FitModel, idx: np.ndarray, ridge: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear solver for the tracked rows: ``c = M @ (b - mean[rows]) + offset``.

    Returns
    -------
    rows : (2p,) int64
    M : (n_coeffs, 2p) float64
    offset : (n_coeffs,) float64
    """
    rows = np.concatenate([idx, idx + model.n])
    a = model.basis[rows]  # (2p, c)
    c = model.n_coeffs
    if ridge == 0.0:
        s = np.linalg.svd(a, compute_uv=False)
        if len(rows) < c or s[-1] <= 1e-9 * max(s[0], 1e-300):
            raise FitError(_underdetermined(model, idx))
        return rows, np.linalg.pinv(a), np.zeros(c)
    # Tikhonov: minimise |a c - b|^2 + ridge * sum((c - prior_mean)^2 / prior_var),
    # i.e. least squares on the stacked system [a; sqrt(ridge) W] c = [b; sqrt(ridge) W mu].
    prior_mean, prior_var = _prior(model)
    w = np.sqrt(ridge / prior_var)
    stacked = np.concatenate([a, np.diag(w)], axis=0)
    pinv = np.linalg.pinv(stacked)
    return rows, pinv[:, : len(rows)], pinv[:, len(rows) :] @ (w * prior_mean)


def _solve(
    model: FitModel,
    sample: np.ndarray,
    rows: np.ndarray,
    solver: np.ndarray,
    offset: np.ndarray,
    align: bool,
    clamp: float | None,
) -> np.ndarray:
    """Coefficients (n_coeffs,) of one checked sample (p, 2) with a prepared solver."""
    mean = to_vector(model.mean_shape)[rows]
    if align:
        # Procrustes: align the sample onto the current estimate of its points, refit,
        # repeat; the estimate starts at the mean base shape
        target = to_points(to_vector(model.base_points.mean(axis=0))[rows])
        coeffs = None
        for _ in range(_ALIGN_ROUNDS):
            try:
                similarity = Similarity.from_points(sample, target)
            except InputError as e:
                raise FitError(
                    f"cannot align sample_points onto the model (align=True): {e}"
                ) from None
            coeffs = solver @ (to_vector(similarity(sample)) - mean) + offset
            new = to_points(mean + model.basis[rows] @ coeffs)
            if np.abs(new - target).max() < 1e-9 * (1.0 + np.abs(target).max()):
                break
            target = new
    else:
        coeffs = solver @ (to_vector(sample) - mean) + offset
    if clamp is not None:
        prior_mean, prior_var = _prior(model)
        half = clamp * np.sqrt(prior_var)
        coeffs = np.clip(coeffs, prior_mean - half, prior_mean + half)
    return coeffs


def max_fit_components(model: FitModel, tracked: int | Sequence[int] | np.ndarray) -> int:
    """The largest ``k`` that points tracked at ``tracked`` can determine.

    Parameters
    ----------
    model : ShapeModel or FitModel
        ``self`` as a method.
    tracked : int or (p,) int
        A number of tracked points p (an upper bound: p per axis for "paper",
        2p for "joint", at most ``model.rank``), or their indices (then the
        exact value for these points: the largest k whose leading components
        are linearly independent on them).

    Returns
    -------
    int
        A ``k`` for ``ShapeModel(points, k=..., method=model.method)`` (or
        ``model.with_k``); 0 if not even one component is determined.
    """
    if isinstance(tracked, numbers.Integral) and not isinstance(tracked, bool):
        p = int(tracked)
        return max(0, min(p if model.method == "paper" else 2 * p, model.rank))
    idx = _check_indices(model, tracked)
    comp = model.all_components
    rows = idx if model.method == "paper" else np.concatenate([idx, idx + model.n])
    for k in range(min(model.rank, len(rows)), 0, -1):
        s = np.linalg.svd(comp[rows, :k], compute_uv=False)
        if s[-1] > 1e-9 * max(s[0], 1.0):
            return k
    return 0


def default_fit_components(
    model: FitModel, indices: Sequence[int] | np.ndarray, max_gain: float = 2.0
) -> int:
    """The ``k`` lipgl uses when none is given: determined, and stable under noise.

    The largest k that the points at ``indices`` determine
    (:func:`max_fit_components`) fits the tracked points exactly but can turn a
    pixel of tracking noise into tens of pixels of error on the untracked points
    (notably for "paper", whose uncentred components must extrapolate). So take
    the largest k whose :func:`fit_noise_gain` is at most ``max_gain`` pixels per
    pixel of noise, and at least 1.

    Parameters
    ----------
    model : ShapeModel or FitModel
        ``self`` as a method; only its bases and method count, not its own k.
    indices : (p,) int
        The tracked points.
    max_gain : float
        Largest acceptable noise gain (RMS px of shape error per px of noise).

    Returns
    -------
    int
        0 only when not even one component is determined.
    """
    best = max_fit_components(model, indices)
    for k in range(best, 1, -1):
        if fit_noise_gain(model.with_k(k), indices) <= max_gain:
            return k
    return min(best, 1)


def fit_noise_gain(
    model: FitModel, indices: Sequence[int] | np.ndarray, ridge: float = 0.0
) -> float:
    """How much tracking noise on ``indices`` moves the fitted full shape.

    With independent noise of standard deviation sigma (px) on each tracked
    coordinate, the fitted shape's error has root-mean-square point distance
    ``sigma * gain`` over all n points (in expectation of the squared error). As
    the basis is orthonormal, ``gain = |M|_F / sqrt(n)`` with M the
    (n_coeffs, 2p) least-squares solver of :func:`fit`. Use it to choose k: the
    largest k the points determine (:func:`max_fit_components`) can amplify
    noise badly, notably for "paper" whose uncentred components must
    extrapolate untracked points.

    Parameters
    ----------
    model : ShapeModel or FitModel
        ``self`` as a method.
    indices : (p,) int
    ridge : float
        As in :func:`fit`.

    Returns
    -------
    float
        Pixels of RMS shape error per pixel of tracking noise.

    Raises
    ------
    FitError
        As :func:`fit`, when the points cannot determine the coefficients.
    """
    idx = _check_indices(model, indices)
    ridge, _ = _check_options(ridge, None)
    _, solver, _ = _solver(model, idx, ridge)
    return float(np.linalg.norm(solver) / np.sqrt(model.n))


def fit(
    model: FitModel,
    sample_points: np.ndarray,
    indices: Sequence[int] | np.ndarray,
    align: bool = False,
    ridge: float = 0.0,
    clamp: float | None = None,
) -> np.ndarray:
    """Coefficients from a subset of tracked points (Sec. 3), by least squares.

    Only the rows of the tracked points enter: for "paper" the x and y equations
    ``P[indices] C^x = x_sample``, ``P[indices] C^y = y_sample`` are solved
    separately (they share no unknowns); for "joint" the 2p rows together. With
    the defaults this is exactly the paper's method.

    Parameters
    ----------
    model : ShapeModel or FitModel
        ``self`` as a method.
    sample_points : (p, 2) float
        Tracked positions, in base-image pixels unless ``align``.
    indices : (p,) int
        Which of the n base points each tracked point is (unique).
    align : bool
        The sample was filmed at another position, size or in-plane angle:
        estimate a :class:`~lipgl.geometry.Similarity` from the sample frame to
        the model frame, Procrustes-style, between the sample points and the
        model's current estimate of those points (starting from the mean base
        shape), refit, and repeat until the estimate stops moving (at most 100
        rounds). Similarity-like motion of the tracked points (the whole mouth
        growing, say) is then absorbed by the transform, not by the
        coefficients. For "paper" the uncentred components hold the mean shape,
        so the model can itself scale the shape: transform and coefficients
        share the scale and the alignment is exact only up to that (a fraction
        of a pixel on face-like data); "joint" has no such overlap.
    ridge : float
        Tikhonov regularisation: minimise ``|A c - b|^2 + ridge * sum_i
        (c_i - mu_i)^2 / s_i^2`` where ``mu_i`` and ``s_i^2`` are the mean and
        variance of the bases' own coefficients (the prior per component; for
        "joint" ``s_i^2`` are exactly the eigenvalues). This is the MAP estimate
        under a Gaussian prior when the tracking noise has variance ``ridge``
        px^2. With ``ridge > 0`` too few points are no error.
    clamp : float or None
        After solving, limit each coefficient to ``mu_i +- clamp * s_i`` (e.g. 3
        for +-3 sigma), keeping the shape near the bases' range.

    Returns
    -------
    (n_coeffs,) float64

    Raises
    ------
    FitError
        Bad or repeated indices, a point count that does not match, NaN/inf in
        the sample, points that cannot determine the coefficients (the message
        says which k would work), or with ``align`` fewer than 2 points or all
        at one place.
    """
    idx = _check_indices(model, indices)
    sample = np.asarray(sample_points, dtype=np.float64)
    if sample.shape != (len(idx), 2):
        raise FitError(
            f"sample_points have shape {sample.shape}; expected ({len(idx)}, 2) to match "
            f"the {len(idx)} indices"
        )
    bad = np.flatnonzero(~np.isfinite(sample).all(axis=1))
    if bad.size:
        raise FitError(f"sample point {int(bad[0])} (base point {int(idx[bad[0]])}) is NaN or inf")
    ridge, clamp = _check_options(ridge, clamp)
    rows, solver, offset = _solver(model, idx, ridge)
    return _solve(model, sample, rows, solver, offset, bool(align), clamp)


def fit_track(
    model: FitModel,
    track: Track,
    smooth: float = FIT_TRACK_SMOOTH,
    align: bool = False,
    ridge: float = 0.0,
    clamp: float | None = None,
) -> np.ndarray:
    """Coefficients for every frame of a :class:`lipgl.Track`.

    Each frame is fitted by :func:`fit` (same options), then the coefficient
    sequences are smoothed over time by a Gaussian filter of standard deviation
    ``smooth`` frames (``scipy.ndimage.gaussian_filter1d``, truncated at 4
    sigma, edges padded with the end frames). The kernel is symmetric, so the
    filter is zero-phase: it does not delay the motion. ``smooth=0`` turns it
    off. A clamp stays honoured, as the filter averages with positive weights.

    Parameters
    ----------
    model : ShapeModel or FitModel
        ``self`` as a method.
    track : Track
        ``track.points`` (T, p, 2), ``track.indices`` (p,).
    smooth : float
        Standard deviation of the temporal filter in frames, >= 0.
    align, ridge, clamp
        As in :func:`fit`.

    Returns
    -------
    (T, n_coeffs) float64

    Raises
    ------
    TrackError
        A track index the model does not have (column and index named).
    FitError
        As :func:`fit`, with the frame named.
    """
    idx = _check_indices(model, track.indices, of_track=True)
    smooth = float(smooth)
    if not (np.isfinite(smooth) and smooth >= 0.0):
        raise InputError(f"smooth must be a number of frames >= 0, got {smooth}")
    ridge, clamp = _check_options(ridge, clamp)
    rows, solver, offset = _solver(model, idx, ridge)
    frames = np.asarray(track.points, dtype=np.float64)
    coeffs = np.empty((len(frames), model.n_coeffs))
    for t, sample in enumerate(frames):
        try:
            coeffs[t] = _solve(model, sample, rows, solver, offset, bool(align), clamp)
        except FitError as e:
            raise FitError(f"frame {t}: {e}") from None
    return smooth_frames(coeffs, smooth)


def smooth_frames(values: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing over the first axis (frames), ``sigma`` in frames (0: as given).

    Parameters
    ----------
    values : (T, ...) float
    sigma : float >= 0

    Returns
    -------
    (T, ...) float64, the ends held (``mode="nearest"``)
    """
    values = np.asarray(values, dtype=np.float64)
    if sigma > MAX_SMOOTH:  # the kernel has 8 sigma + 1 taps: 1e12 would need 58 TiB
        raise InputError(
            f"smooth (sigma in frames) must be at most {MAX_SMOOTH:g}, got {sigma:g}: "
            "a sigma longer than the clip already holds the motion still"
        )
    if sigma > 0.0 and len(values) > 1:
        return gaussian_filter1d(values, sigma, axis=0, mode="nearest")
    return values


#: The largest temporal smoothing sigma (frames) :func:`smooth_frames` takes.
MAX_SMOOTH = 1e5
