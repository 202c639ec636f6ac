"""The paper's shape model: PCA of the base shapes (Eq. 1-3), fitting from a
subset of tracked points (Sec. 3), texture weights (Fig. 1) and transfer of a
motion onto another person's base set (experiment B).

Every shape is handled internally as a 2n-vector ``z = [x_1 .. x_n, y_1 .. y_n]``
(all x, then all y) and every model as ``z = mean + A c`` with an orthonormal
basis ``A`` (2n, c) and a coefficient vector ``c`` (c,):

- ``method="paper"``: ``mean = 0`` and ``A = [[P, 0], [0, P]]``, with P (n, k) the
  top k principal components shared by both axes and ``c = [C^x, C^y]`` (2k,);
- ``method="joint"``: ``mean`` the mean shape and ``A`` the top k centred
  principal components of the 2n-vectors, ``c`` (k,).

So projection is ``A^T (z - mean)``, reconstruction ``mean + A c``, and fitting a
subset of points is least squares on the matching rows of ``A``.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d

from lipgl.errors import FitError, InputError, TrackError

METHODS = ("paper", "joint")


def _flatten(points: np.ndarray) -> np.ndarray:
    """(..., n, 2) -> (..., 2n) as [x_1 .. x_n, y_1 .. y_n]."""
    return np.concatenate([points[..., 0], points[..., 1]], axis=-1)


def _unflatten(z: np.ndarray) -> np.ndarray:
    """(..., 2n) -> (..., n, 2)."""
    n = z.shape[-1] // 2
    return np.stack([z[..., :n], z[..., n:]], axis=-1)


def _fix_signs(components: np.ndarray) -> np.ndarray:
    """Make each column's largest-magnitude entry positive (SVD signs are arbitrary)."""
    idx = np.argmax(np.abs(components), axis=0)
    signs = np.sign(components[idx, np.arange(components.shape[1])])
    signs[signs == 0] = 1.0
    return components * signs


def similarity_transform(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity (scale, rotation, translation) mapping ``src`` onto ``dst``.

    Umeyama's closed form: minimises ``sum |s R src_i + t - dst_i|^2`` over
    ``s > 0``, a proper rotation ``R`` (no reflection) and ``t``.

    Parameters
    ----------
    src, dst : (p, 2) float

    Returns
    -------
    scale : float
    rotation : (2, 2) float64
    translation : (2,) float64
        Apply as ``scale * src @ rotation.T + translation``.

    Raises
    ------
    FitError
        Fewer than 2 points, or all ``src`` points at the same place.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if len(src) < 2:
        raise FitError(f"a similarity alignment needs at least 2 points, got {len(src)}")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, yd = src - mu_s, dst - mu_d
    var_s = float((xs**2).sum()) / len(src)
    if var_s <= 1e-24 * (1.0 + float(np.abs(src).max()) ** 2):
        raise FitError("cannot align the sample: all its points are at the same place")
    cov = yd.T @ xs / len(src)
    u, s, vt = np.linalg.svd(cov)
    d = np.array([1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    rotation = u @ np.diag(d) @ vt
    scale = float((s * d).sum()) / var_s
    translation = mu_d - scale * rotation @ mu_s
    return scale, rotation, translation


class ShapeModel:
    """PCA shape model of m base shapes with n points.

    Parameters
    ----------
    points : (m, n, 2) float
        Base shapes (x, y) in pixels, m >= 2.
    k : int, float or None
        Number of principal components kept: an int ``1 <= k <= r``; a float in
        ``(0, 1]``, the smallest k whose cumulative proportion of the eigenvalues
        reaches it; None for all ``r`` components (``r`` the numerical rank of the
        data: ``<= min(2m, n)`` for "paper", ``<= m - 1`` for "joint").
    method : {"paper", "joint"}
        ``"paper"`` is Eq. 3 read literally. Eq. 3 writes
        ``x = sum_j C^x_j P^j`` and ``y = sum_j C^y_j P^j``: one set of
        components P^j (n-vectors) for both axes, no mean term, and the text says
        the PCA is performed "on the coordinate vectors x^1..x^m and
        y^1..y^m". So the 2m n-vectors are pooled into one data set and
        analysed *uncentred* (the second-moment matrix ``D^T D / (2m)`` with D the
        (2m, n) matrix of those vectors): centring would need a mean term that
        Eq. 3 does not have, and a mean over pooled x and y vectors mixes the two
        axes. The first uncentred component therefore carries (mostly) the mean
        shape itself and the largest eigenvalue; the lip motion lies in the
        following ones. The coefficient vector is ``[C^x, C^y]`` (2k,).
        ``"joint"`` is the standard point-distribution model (Cootes et al.):
        centred PCA of the 2n-vectors ``[x, y]``, sample covariance ``/(m - 1)``,
        coefficients (k,).
    labels : sequence of m str or None
        Base labels, needed by :meth:`transfer` (set by :meth:`from_baseset`).

    Raises
    ------
    InputError
        Bad shapes, NaN/inf, identical bases, bad k, method or labels.

    Examples
    --------
    >>> import numpy as np
    >>> pts = np.array([[[0, 0], [4, 0], [2, 3]], [[0, 0], [4, 0], [2, 5]],
    ...                 [[1, 0], [4, 1], [2, 4]]], dtype=float)
    >>> model = ShapeModel(pts, method="joint")
    >>> c = model.project(pts[1])
    >>> bool(np.allclose(model.reconstruct(c), pts[1]))
    True
    """

    def __init__(
        self,
        points: np.ndarray,
        k: int | float | None = None,
        method: str = "paper",
        labels: Sequence[str] | None = None,
    ) -> None:
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 3 or pts.shape[2] != 2 or pts.shape[0] < 2 or pts.shape[1] < 1:
            raise InputError(
                f"base shapes have shape {pts.shape}; expected (m, n, 2) with m >= 2 bases"
            )
        bad = np.argwhere(~np.isfinite(pts).all(axis=2))
        if bad.size:
            j, i = (int(v) for v in bad[0])
            raise InputError(f"base {j}, point {i}: coordinates are NaN or inf")
        if method not in METHODS:
            raise InputError(f"method must be 'paper' or 'joint', got {method!r}")
        m, n, _ = pts.shape
        if labels is not None:
            if isinstance(labels, str):
                raise InputError(f"labels must be a sequence of strings, got {labels!r}")
            labels = tuple(labels)
            if len(labels) != m or len(set(labels)) != m:
                raise InputError(f"need {m} unique labels (one per base), got {labels}")
        if np.ptp(pts, axis=0).max() <= 1e-12 * (1.0 + np.abs(pts).max()):
            raise InputError("all base shapes are identical: there is no motion to model")
        self._method = method
        self._labels = labels
        self._points = pts.copy()
        self._points.setflags(write=False)
        z = _flatten(pts)  # (m, 2n)
        if method == "paper":
            data = np.concatenate([pts[:, :, 0], pts[:, :, 1]], axis=0)  # (2m, n)
            _, s, vt = np.linalg.svd(data, full_matrices=False)
            eig = s**2 / data.shape[0]
            self._mean = np.zeros(2 * n)
        else:
            self._mean = z.mean(axis=0)
            _, s, vt = np.linalg.svd(z - self._mean, full_matrices=False)
            eig = s**2 / (m - 1)
            data = z
        # Round-off scales with the coordinates themselves (not with their spread,
        # which centring leaves): tolerance from the uncentred data's norm.
        tol = 10.0 * max(data.shape) * np.finfo(np.float64).eps * float(np.linalg.norm(data))
        rank = int((s > tol).sum())
        if method == "joint":
            rank = min(rank, m - 1)  # centring removes one dimension; the rest is round-off
        self._all_components = _fix_signs(vt[:rank].T)  # (n, r) or (2n, r)
        self._eigenvalues = eig[:rank].copy()
        self._eigenvalues.setflags(write=False)
        self._k = self._resolve_k(k)
        comp = self._all_components[:, : self._k]
        if method == "paper":
            zero = np.zeros_like(comp)
            self._basis = np.block([[comp, zero], [zero, comp]])  # (2n, 2k)
        else:
            self._basis = comp  # (2n, k)
        self._base_coeffs = (z - self._mean) @ self._basis
        self._base_coeffs.setflags(write=False)
        spread = self._base_coeffs - self._base_coeffs.mean(axis=0)
        self._scale = float(np.sqrt((spread**2).sum(axis=1).mean()))
        var = self._base_coeffs.var(axis=0, ddof=1)
        self._prior_mean = self._base_coeffs.mean(axis=0)
        self._prior_var = np.maximum(var, 1e-12 * max(float(var.max()), 1e-300))

    def _resolve_k(self, k) -> int:
        r = len(self._eigenvalues)
        if k is None:
            return r
        if isinstance(k, bool):
            raise InputError(f"k must be an int, a fraction in (0, 1] or None, got {k!r}")
        if isinstance(k, numbers.Integral):
            if not 1 <= int(k) <= r:
                raise InputError(
                    f"k={int(k)} is out of range: the base shapes support 1..{r} components "
                    f"for method={self._method!r}"
                )
            return int(k)
        if isinstance(k, numbers.Real) and 0.0 < float(k) <= 1.0:
            cumulative = np.cumsum(self._eigenvalues) / self._eigenvalues.sum()
            return int(min(np.searchsorted(cumulative, float(k) - 1e-12) + 1, r))
        raise InputError(f"k must be an int, a fraction in (0, 1] or None, got {k!r}")

    @classmethod
    def from_baseset(cls, baseset, k: int | float | None = None, method: str = "paper"):
        """Model of a :class:`lipgl.BaseSet`'s points, carrying its labels."""
        return cls(baseset.points, k=k, method=method, labels=baseset.labels)

    def with_k(self, k: int | float | None) -> ShapeModel:
        """The same model with another number of components."""
        return ShapeModel(self._points, k=k, method=self._method, labels=self._labels)

    # ------------------------------------------------------------ properties
    @property
    def method(self) -> str:
        return self._method

    @property
    def labels(self) -> tuple[str, ...] | None:
        return self._labels

    @property
    def m(self) -> int:
        return self._points.shape[0]

    @property
    def n(self) -> int:
        return self._points.shape[1]

    @property
    def k(self) -> int:
        """Components kept (per axis for "paper")."""
        return self._k

    @property
    def rank(self) -> int:
        """Number of components the base shapes support (the most ``k`` can be)."""
        return len(self._eigenvalues)

    @property
    def n_coeffs(self) -> int:
        """Length of a coefficient vector: 2k for "paper", k for "joint"."""
        return self._basis.shape[1]

    @property
    def eigenvalues(self) -> np.ndarray:
        """(rank,) all eigenvalues, descending."""
        return self._eigenvalues

    @property
    def components(self) -> np.ndarray:
        """(k, n) for "paper" (the P^j), (k, 2n) for "joint"; orthonormal rows."""
        return self._all_components[:, : self._k].T.copy()

    @property
    def mean_shape(self) -> np.ndarray:
        """(n, 2) the model's origin: zeros for "paper", the mean base shape for "joint"."""
        return _unflatten(self._mean)

    @property
    def base_points(self) -> np.ndarray:
        """(m, n, 2) the base shapes."""
        return self._points

    @property
    def base_coeffs(self) -> np.ndarray:
        """(m, n_coeffs) each base's own projection."""
        return self._base_coeffs

    def __repr__(self) -> str:
        return (
            f"ShapeModel(method={self._method!r}, m={self.m}, n={self.n}, k={self._k}, "
            f"rank={self.rank})"
        )

    def variance_table(self) -> list[tuple[int, float, float, float]]:
        """Rows ``(component, eigenvalue, proportion, cumulative)`` like the paper's Table 1.

        One row per component the data supports (not only the k kept);
        component numbers start at 1; proportions are fractions of the sum of
        all eigenvalues (so they sum to 1). For "paper" the first (uncentred)
        component carries the mean shape and so most of the total.
        """
        total = float(self._eigenvalues.sum())
        cumulative = np.cumsum(self._eigenvalues) / total
        return [
            (j + 1, float(e), float(e) / total, float(c))
            for j, (e, c) in enumerate(zip(self._eigenvalues, cumulative, strict=True))
        ]

    # --------------------------------------------------- project/reconstruct
    def _check_shape(self, points, what: str = "points") -> np.ndarray:
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[-2:] != (self.n, 2):
            raise InputError(
                f"{what} have shape {pts.shape}; this model expects (..., {self.n}, 2)"
            )
        if not np.isfinite(pts).all():
            i = np.argwhere(~np.isfinite(pts).all(axis=-1))[0]
            raise InputError(f"{what}: point {tuple(int(v) for v in i)} is NaN or inf")
        return pts

    def _check_coeffs(self, coeffs) -> np.ndarray:
        c = np.asarray(coeffs, dtype=np.float64)
        if c.ndim not in (1, 2) or c.shape[-1] != self.n_coeffs:
            raise InputError(
                f"coefficients have shape {c.shape}; this model expects ({self.n_coeffs},) "
                f"or (T, {self.n_coeffs})"
            )
        if not np.isfinite(c).all():
            raise InputError("coefficients contain NaN or inf")
        return c

    def project(self, points: np.ndarray) -> np.ndarray:
        """Coefficients of the shape(s) closest to ``points`` in the model.

        Parameters
        ----------
        points : (n, 2) or (T, n, 2) float

        Returns
        -------
        (n_coeffs,) or (T, n_coeffs) float64
        """
        pts = self._check_shape(points)
        return (_flatten(pts) - self._mean) @ self._basis

    def reconstruct(self, coeffs: np.ndarray) -> np.ndarray:
        """Shape(s) of coefficient vector(s).

        Parameters
        ----------
        coeffs : (n_coeffs,) or (T, n_coeffs) float

        Returns
        -------
        (n, 2) or (T, n, 2) float64
        """
        c = self._check_coeffs(coeffs)
        return _unflatten(self._mean + c @ self._basis.T)

    # ------------------------------------------------------------------- fit
    def max_fit_components(self, tracked: int | Sequence[int] | np.ndarray) -> int:
        """The largest ``k`` that points tracked at ``tracked`` can determine.

        Parameters
        ----------
        tracked : int or (p,) int
            A number of tracked points p (an upper bound: p per axis for
            "paper", 2p for "joint", at most :attr:`rank`), or their indices
            (then the exact value for these points: the largest k whose leading
            components are linearly independent on them).

        Returns
        -------
        int
            A ``k`` for ``ShapeModel(points, k=..., method=self.method)`` (or
            :meth:`with_k`); 0 if not even one component is determined.
        """
        if isinstance(tracked, numbers.Integral) and not isinstance(tracked, bool):
            p = int(tracked)
            return max(0, min(p if self._method == "paper" else 2 * p, self.rank))
        idx = self._check_indices(tracked)
        comp = self._all_components
        rows = idx if self._method == "paper" else np.concatenate([idx, idx + self.n])
        for k in range(min(self.rank, len(rows)), 0, -1):
            s = np.linalg.svd(comp[rows, :k], compute_uv=False)
            if s[-1] > 1e-9 * max(s[0], 1.0):
                return k
        return 0

    def default_fit_components(
        self, indices: Sequence[int] | np.ndarray, max_gain: float = 2.0
    ) -> int:
        """The ``k`` lipgl uses when none is given: determined, and stable under noise.

        The largest k that the points at ``indices`` determine
        (:meth:`max_fit_components`) fits the tracked points exactly but can
        turn a pixel of tracking noise into tens of pixels of error on the
        untracked points (notably for "paper", whose uncentred components must
        extrapolate). So take the largest k whose :meth:`fit_noise_gain` is at
        most ``max_gain`` pixels per pixel of noise, and at least 1.

        Parameters
        ----------
        indices : (p,) int
            The tracked points.
        max_gain : float
            Largest acceptable noise gain (RMS px of shape error per px of noise).

        Returns
        -------
        int
            0 only when not even one component is determined.
        """
        best = self.max_fit_components(indices)
        for k in range(best, 1, -1):
            if self.with_k(k).fit_noise_gain(indices) <= max_gain:
                return k
        return min(best, 1)

    def fit_noise_gain(self, indices: Sequence[int] | np.ndarray, ridge: float = 0.0) -> float:
        """How much tracking noise on ``indices`` moves the fitted full shape.

        With independent noise of standard deviation sigma (px) on each tracked
        coordinate, the fitted shape's error has root-mean-square point
        distance ``sigma * gain`` over all n points (in expectation of the
        squared error). As the basis is orthonormal, ``gain = |M|_F / sqrt(n)``
        with M the (n_coeffs, 2p) least-squares solver of :meth:`fit`. Use it
        to choose k: the largest k the points determine
        (:meth:`max_fit_components`) can amplify noise badly, notably for
        "paper" whose uncentred components must extrapolate untracked points.

        Parameters
        ----------
        indices : (p,) int
        ridge : float
            As in :meth:`fit`.

        Returns
        -------
        float
            Pixels of RMS shape error per pixel of tracking noise.

        Raises
        ------
        FitError
            As :meth:`fit`, when the points cannot determine the coefficients.
        """
        idx = self._check_indices(indices)
        ridge, _ = self._check_fit_options(ridge, None)
        _, solver, _ = self._fitter(idx, ridge)
        return float(np.linalg.norm(solver) / np.sqrt(self.n))

    def _check_indices(self, indices) -> np.ndarray:
        idx = np.asarray(indices)
        if idx.ndim != 1 or idx.size == 0:
            raise FitError(f"indices must be a non-empty (p,) array, got shape {idx.shape}")
        if not np.issubdtype(idx.dtype, np.integer):
            raise FitError(f"indices must be integers (point numbers), got dtype {idx.dtype}")
        idx = idx.astype(np.int64)
        bad = np.flatnonzero((idx < 0) | (idx >= self.n))
        if bad.size:
            raise FitError(
                f"tracked column {int(bad[0])} is point index {int(idx[bad[0]])}, out of "
                f"range 0..{self.n - 1} for a model of {self.n} points"
            )
        uniq, first, counts = np.unique(idx, return_index=True, return_counts=True)
        if (counts > 1).any():
            dup = int(uniq[counts > 1][0])
            cols = np.flatnonzero(idx == dup).tolist()
            raise FitError(
                f"point index {dup} is tracked twice (columns {cols}); indices must be unique"
            )
        return idx

    def _fitter(self, idx: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear solver for the tracked rows: ``c = M @ (b - mean_rows) + offset``.

        Returns (rows (2p,), M (n_coeffs, 2p), offset (n_coeffs,)).
        """
        rows = np.concatenate([idx, idx + self.n])
        a = self._basis[rows]  # (2p, c)
        c = self.n_coeffs
        if ridge == 0.0:
            s = np.linalg.svd(a, compute_uv=False)
            if len(rows) < c or s[-1] <= 1e-9 * max(s[0], 1e-300):
                raise FitError(self._underdetermined(idx))
            return rows, np.linalg.pinv(a), np.zeros(c)
        # Tikhonov: minimise |a c - b|^2 + ridge * sum((c - prior_mean)^2 / prior_var),
        # i.e. least squares on the stacked system [a; sqrt(ridge) W] c = [b; sqrt(ridge) W mu].
        w = np.sqrt(ridge / self._prior_var)
        stacked = np.concatenate([a, np.diag(w)], axis=0)
        pinv = np.linalg.pinv(stacked)
        return rows, pinv[:, : len(rows)], pinv[:, len(rows) :] @ (w * self._prior_mean)

    def _underdetermined(self, idx: np.ndarray) -> str:
        p = len(idx)
        best = self.max_fit_components(idx)
        if self._method == "paper" and p < self._k:
            return (
                f"{p} tracked points give {p} equations per axis, fewer than the model's "
                f"k={self._k} components per axis (method='paper' shares P^j between x and y); "
                f"use k <= {best} (ShapeModel.max_fit_components), method='joint', or ridge > 0"
            )
        if self._method == "joint" and 2 * p < self._k:
            return (
                f"{p} tracked points give {2 * p} equations, fewer than the model's "
                f"k={self._k} components; use k <= {best}, or ridge > 0"
            )
        return (
            f"the tracked points {idx.tolist()} do not determine all {self._k} components "
            f"(they barely move in some of them); use k <= {best} "
            "(ShapeModel.max_fit_components), track other points, or ridge > 0"
        )

    def _check_fit_options(self, ridge, clamp) -> tuple[float, float | None]:
        ridge = float(ridge)
        if not (np.isfinite(ridge) and ridge >= 0.0):
            raise InputError(f"ridge must be a finite number >= 0, got {ridge}")
        if clamp is not None:
            clamp = float(clamp)
            if not (np.isfinite(clamp) and clamp > 0.0):
                raise InputError(f"clamp must be a positive number of sigmas or None, got {clamp}")
        return ridge, clamp

    def _solve(self, sample, rows, solver, offset, align: bool, clamp) -> np.ndarray:
        if align:
            target = _flatten(self._points.mean(axis=0))[rows]
            target = _unflatten(target)
            coeffs = None
            for _ in range(100):
                scale, rot, trans = similarity_transform(sample, target)
                aligned = scale * sample @ rot.T + trans
                coeffs = solver @ (_flatten(aligned) - self._mean[rows]) + offset
                new = _unflatten(self._mean[rows] + self._basis[rows] @ coeffs)
                if np.abs(new - target).max() < 1e-9 * (1.0 + np.abs(target).max()):
                    break
                target = new
        else:
            coeffs = solver @ (_flatten(sample) - self._mean[rows]) + offset
        if clamp is not None:
            half = clamp * np.sqrt(self._prior_var)
            coeffs = np.clip(coeffs, self._prior_mean - half, self._prior_mean + half)
        return coeffs

    def fit(
        self,
        sample_points: np.ndarray,
        indices: Sequence[int] | np.ndarray,
        align: bool = False,
        ridge: float = 0.0,
        clamp: float | None = None,
    ) -> np.ndarray:
        """Coefficients from a subset of tracked points (Sec. 3), by least squares.

        Only the rows of the tracked points enter: for "paper" the x and y
        equations ``P[indices] C^x = x_sample``, ``P[indices] C^y = y_sample`` are
        solved separately (they share no unknowns); for "joint" the 2p rows
        together. With the defaults this is exactly the paper's method.

        Parameters
        ----------
        sample_points : (p, 2) float
            Tracked positions, in base-image pixels unless ``align``.
        indices : (p,) int
            Which of the n base points each tracked point is (unique).
        align : bool
            The sample was filmed at another position, size or in-plane angle:
            estimate a similarity transform (scale, rotation, translation) from
            the sample frame to the model frame, Procrustes-style, between the
            sample points and the model's current estimate of those points
            (starting from the mean base shape), refit, and repeat until the
            estimate stops moving (at most 100 rounds). Similarity-like motion
            of the tracked points (the whole mouth growing, say) is then
            absorbed by the transform, not by the coefficients. For "paper"
            the uncentred components hold the mean shape, so the model can
            itself scale the shape: transform and coefficients share the scale
            and the alignment is exact only up to that (a fraction of a pixel
            on face-like data); "joint" has no such overlap.
        ridge : float
            Tikhonov regularisation: minimise ``|A c - b|^2 + ridge * sum_i
            (c_i - mu_i)^2 / s_i^2`` where ``mu_i`` and ``s_i^2`` are the mean and
            variance of the bases' own coefficients (the prior per component;
            for "joint" ``s_i^2`` are exactly the eigenvalues). This is the MAP
            estimate under a Gaussian prior when the tracking noise has variance
            ``ridge`` px^2. With ``ridge > 0`` too few points are no error.
        clamp : float or None
            After solving, limit each coefficient to ``mu_i +- clamp * s_i``
            (e.g. 3 for +-3 sigma), keeping the shape near the bases' range.

        Returns
        -------
        (n_coeffs,) float64

        Raises
        ------
        FitError
            Bad or repeated indices, a point count that does not match, NaN/inf
            in the sample, or points that cannot determine the coefficients
            (the message says which k would work).
        """
        idx = self._check_indices(indices)
        sample = np.asarray(sample_points, dtype=np.float64)
        if sample.shape != (len(idx), 2):
            raise FitError(
                f"sample_points have shape {sample.shape}; expected ({len(idx)}, 2) to match "
                f"the {len(idx)} indices"
            )
        bad = np.flatnonzero(~np.isfinite(sample).all(axis=1))
        if bad.size:
            raise FitError(
                f"sample point {int(bad[0])} (base point {int(idx[bad[0]])}) is NaN or inf"
            )
        ridge, clamp = self._check_fit_options(ridge, clamp)
        rows, solver, offset = self._fitter(idx, ridge)
        return self._solve(sample, rows, solver, offset, bool(align), clamp)

    def fit_track(
        self,
        track,
        smooth: float = 1.0,
        align: bool = False,
        ridge: float = 0.0,
        clamp: float | None = None,
    ) -> np.ndarray:
        """Coefficients for every frame of a :class:`lipgl.Track`.

        Each frame is fitted by :meth:`fit` (same options), then the coefficient
        sequences are smoothed over time by a Gaussian filter of standard
        deviation ``smooth`` frames (``scipy.ndimage.gaussian_filter1d``,
        truncated at 4 sigma, edges padded with the end frames). The kernel is
        symmetric, so the filter is zero-phase: it does not delay the motion.
        ``smooth=0`` turns it off. A clamp stays honoured, as the filter
        averages with positive weights.

        Returns
        -------
        (T, n_coeffs) float64

        Raises
        ------
        TrackError
            A track index the model does not have (column and index named).
        FitError
            As :meth:`fit`.
        """
        indices = np.asarray(track.indices)
        bad = np.flatnonzero((indices < 0) | (indices >= self.n))
        if bad.size:
            raise TrackError(
                f"track column {int(bad[0])} is point index {int(indices[bad[0]])}, but the "
                f"model has points 0..{self.n - 1}; the track was made for another base set"
            )
        smooth = float(smooth)
        if not (np.isfinite(smooth) and smooth >= 0.0):
            raise InputError(f"smooth must be a number of frames >= 0, got {smooth}")
        idx = self._check_indices(indices)
        ridge, clamp = self._check_fit_options(ridge, clamp)
        rows, solver, offset = self._fitter(idx, ridge)
        frames = np.asarray(track.points, dtype=np.float64)
        coeffs = np.empty((len(frames), self.n_coeffs))
        for t, sample in enumerate(frames):
            try:
                coeffs[t] = self._solve(sample, rows, solver, offset, bool(align), clamp)
            except FitError as e:
                raise FitError(f"frame {t}: {e}") from None
        if smooth > 0.0 and len(coeffs) > 1:

            coeffs = gaussian_filter1d(coeffs, smooth, axis=0, mode="nearest")
        return coeffs

    # ------------------------------------------------------- texture weights
    def texture_weights(self, coeffs: np.ndarray, power: float = 1.0) -> np.ndarray:
        """Blending weights of the base textures (Sec. 2.2, Fig. 1).

        ``d_j`` is the Euclidean distance in principal-component space between
        ``coeffs`` and base j's own coefficients; ``w_j`` is proportional to
        ``1 / d_j**power`` and the weights sum to 1. They are computed as
        ``(d_min / d_j)**power`` (no overflow, no division by zero) and are
        exactly one-hot when ``d_min`` is within ``1e-9`` of the bases' rms
        spread in that space, i.e. when the shape coincides with a base.

        Parameters
        ----------
        coeffs : (n_coeffs,) or (T, n_coeffs) float
        power : float
            >= 0; larger values favour the nearest base more (0: equal weights
            except at a base).

        Returns
        -------
        (m,) or (T, m) float64
            Non-negative, summing to 1.
        """
        c = self._check_coeffs(coeffs)
        power = float(power)
        if not (np.isfinite(power) and power >= 0.0):
            raise InputError(f"power must be a finite number >= 0, got {power}")
        d = np.linalg.norm(c[..., None, :] - self._base_coeffs, axis=-1)  # (..., m)
        d_min = d.min(axis=-1, keepdims=True)
        near = d_min <= 1e-9 * self._scale
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(near, 0.0, (d_min / np.where(near, 1.0, d)) ** power)
        nearest = np.argmin(d, axis=-1)
        onehot = np.zeros_like(d)
        np.put_along_axis(onehot, nearest[..., None], 1.0, axis=-1)
        w = np.where(near, onehot, w)
        return w / w.sum(axis=-1, keepdims=True)

    # ------------------------------------------------------ base weights, B
    def base_weights(self, coeffs: np.ndarray) -> np.ndarray:
        """Eq. 2's ``c_j``: the shape as a combination of the base shapes.

        Minimum-norm least squares of ``sum_j c_j [x^j, y^j] = [x, y]`` for the
        reconstructed shape (no constraint on ``sum c_j``, as in Eq. 2). Exact
        for shapes the bases span (every "joint" reconstruction).

        Parameters
        ----------
        coeffs : (n_coeffs,) or (T, n_coeffs) float

        Returns
        -------
        (m,) or (T, m) float64
        """
        z = _flatten(self.reconstruct(coeffs))
        bases = _flatten(self._points)  # (m, 2n)
        sol = np.linalg.lstsq(bases.T, np.atleast_2d(z).T, rcond=None)[0].T
        return sol[0] if z.ndim == 1 else sol

    def from_base_weights(self, weights: np.ndarray) -> np.ndarray:
        """Coefficients of the shape ``sum_j c_j * base_j`` (the way back from Eq. 2).

        Parameters
        ----------
        weights : (m,) or (T, m) float

        Returns
        -------
        (n_coeffs,) or (T, n_coeffs) float64
        """
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim not in (1, 2) or w.shape[-1] != self.m or not np.isfinite(w).all():
            raise InputError(
                f"base weights must be finite ({self.m},) or (T, {self.m}), got {w.shape}"
            )
        return self.project(np.tensordot(w, self._points, axes=(-1, 0)))

    def transfer(self, coeffs: np.ndarray, target: ShapeModel) -> np.ndarray:
        """Carry a motion onto another person's model (experiment B).

        The shape is written as a combination of this model's bases
        (:meth:`base_weights`), the weights are matched to ``target``'s bases by
        label, and the same combination of the target's bases is projected on
        the target model. A shape equal to base "U" here becomes the target's
        base "U" there.

        Parameters
        ----------
        coeffs : (n_coeffs,) or (T, n_coeffs) float
        target : ShapeModel with the same set of labels

        Returns
        -------
        (target.n_coeffs,) or (T, target.n_coeffs) float64

        Raises
        ------
        InputError
            Either model has no labels, or their label sets differ.
        """
        if self._labels is None or target.labels is None:
            raise InputError(
                "transfer matches bases by label, but a model has none; build both with "
                "ShapeModel.from_baseset or pass labels="
            )
        if set(self._labels) != set(target.labels):
            only_here = sorted(set(self._labels) - set(target.labels))
            only_there = sorted(set(target.labels) - set(self._labels))
            raise InputError(
                f"the two base sets have different labels: only in the source {only_here}, "
                f"only in the target {only_there}; both need the same lip shapes"
            )
        weights = self.base_weights(coeffs)
        order = [self._labels.index(label) for label in target.labels]
        return target.from_base_weights(weights[..., order])


def format_variance_table(rows: Sequence[tuple[int, float, float, float]]) -> str:
    """The variance table as text, in the layout of the paper's Table 1.

    Parameters
    ----------
    rows : sequence of (component, eigenvalue, proportion, cumulative)
        As :meth:`ShapeModel.variance_table` returns (fractions, not percent).

    Returns
    -------
    str
        A header line and one line per row, e.g.
        ``"                   1       2499.9   60.88%   60.88%"``.
    """
    head = ("PRINCIPAL COMPONENTS", "EIGEN VALUE", "PROPORT", "CUMULATE")
    widths = [len(h) for h in head]
    lines = ["  ".join(head)]
    for comp, eig, prop, cum in rows:
        cells = (str(int(comp)), f"{eig:.1f}", f"{100 * prop:.2f}%", f"{100 * cum:.2f}%")
        lines.append("  ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True)))
    return "\n".join(lines)
