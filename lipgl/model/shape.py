"""The paper's shape model: PCA of the base shapes (Eq. 1-3), texture weights
(Fig. 1) and transfer of a motion onto another person's base set (experiment B).
Fitting from a subset of tracked points (Sec. 3) is :mod:`lipgl.model.fit`, whose
functions are also ShapeModel's methods (``model.fit``, ``model.fit_track``, ...).

Every shape is handled internally as a 2n-vector ``z = [x_1 .. x_n, y_1 .. y_n]``
(all x, then all y) and every model as ``z = mean + A c`` with an orthonormal
basis ``A`` (2n, c) and a coefficient vector ``c`` (c,):

- ``method="paper"``: ``mean`` the ``origin`` and ``A = [[P, 0], [0, P]]``, P (n, k)
  the top k principal components shared by both axes, ``c = [C^x, C^y]`` (2k,);
- ``method="joint"``: ``mean`` the mean shape and ``A`` the top k centred
  principal components of the 2n-vectors, ``c`` (k,).

So projection is ``A^T (z - mean)``, reconstruction ``mean + A c``, and fitting a
subset of points is least squares on the matching rows of ``A``.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np

from lipgl.errors import InputError
from lipgl.model import fit as _fit
from lipgl.model.fit import to_points, to_vector
from lipgl.settings import PAPER

__all__ = [
    "METHODS",
    "ShapeModel",
    "check_same_labels",
    "components_for_variance",
    "format_variance_table",
]

METHODS = ("paper", "joint")


def _fix_signs(components: np.ndarray) -> np.ndarray:
    """Make each column's largest-magnitude entry positive (SVD signs are arbitrary)."""
    idx = np.argmax(np.abs(components), axis=0)
    signs = np.sign(components[idx, np.arange(components.shape[1])])
    signs[signs == 0] = 1.0
    return components * signs


def components_for_variance(eigenvalues: np.ndarray, fraction: float) -> int:
    """The smallest number of leading components whose eigenvalues reach ``fraction`` of the sum.

    The one cumulative-variance rule of lipgl: ``ShapeModel(k=0.95)`` and
    :func:`lipgl.realface.bases.select_base_frames` both choose k with it.

    Parameters
    ----------
    eigenvalues : (r,) float
        Non-negative, in descending order.
    fraction : float
        In (0, 1].

    Returns
    -------
    int
        In ``1..r``; 1 when the eigenvalues are all zero (no variance to explain).

    Raises
    ------
    InputError
        ``fraction`` outside (0, 1], or no eigenvalues.
    """
    eig = np.asarray(eigenvalues, dtype=np.float64)
    fraction = float(fraction)
    if not 0.0 < fraction <= 1.0:
        raise InputError(f"fraction must be in (0, 1], got {fraction}")
    if eig.ndim != 1 or eig.size == 0:
        raise InputError(f"eigenvalues must be a non-empty (r,) array, got shape {eig.shape}")
    total = float(eig.sum())
    if total == 0.0:
        return 1
    cumulative = np.cumsum(eig) / total
    # the 1e-12 lets a fraction that the sum reaches only up to round-off count as reached
    return int(min(np.searchsorted(cumulative, fraction - 1e-12) + 1, eig.size))


def _resolve_origin(origin, pts: np.ndarray) -> np.ndarray:
    """(2,) float64 origin of the uncentred model (see ShapeModel's ``origin``)."""
    if isinstance(origin, str):
        if origin == "centroid":
            return pts.mean(axis=(0, 1))
        if origin == "corner":
            return np.zeros(2)
        raise InputError(f"origin must be 'centroid', 'corner' or (x, y), got {origin!r}")
    try:
        point = np.asarray(origin, dtype=np.float64)
    except (TypeError, ValueError):
        point = np.full(1, np.nan)
    if point.shape != (2,) or not np.isfinite(point).all():
        raise InputError(f"origin must be 'centroid', 'corner' or (x, y), got {origin!r}")
    return point


def check_same_labels(source, target, what: str = "source") -> None:
    """Refuse a source whose set of base labels differs from the target's.

    The one label check of a transfer (experiment B carries a motion by base
    label): :meth:`ShapeModel.transfer` calls it on models,
    :class:`lipgl.drive.transfer.TransferDriver` and the Synthesizer on base sets.

    Parameters
    ----------
    source, target : BaseSet or ShapeModel
        Anything with a ``labels`` sequence of str.
    what : str
        How the message names the source (the caller's parameter, e.g. ``"transfer_from"``).

    Raises
    ------
    InputError
        The label sets differ; the message lists the labels found on one side only.
    """
    here, there = set(source.labels), set(target.labels)
    if here != there:
        raise InputError(
            f"{what} must have the same base labels as the target, since the motion is "
            f"carried over by label (both need the same lip shapes): only in {what} "
            f"{sorted(here - there)}, only in the target {sorted(there - here)}"
        )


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
        axes. The coordinates are measured from ``origin``; from the face's
        centre the first two components carry the x and y patterns of the face
        and the lip motion lies in the following ones. The coefficient vector
        is ``[C^x, C^y]`` (2k,).
        ``"joint"`` is the standard point-distribution model (Cootes et al.):
        centred PCA of the 2n-vectors ``[x, y]``, sample covariance ``/(m - 1)``,
        coefficients (k,).
    labels : sequence of m str or None
        Base labels, needed by :meth:`transfer` (set by :meth:`from_baseset`).
    origin : {"centroid", "corner"} or (x, y)
        Where the uncentred "paper" model measures its coordinates from (the
        "joint" model is centred on the mean shape and ignores it). Eq. 3 has no
        mean term, so the origin decides what the first component spends its
        variance on: from the image's top-left corner (``"corner"``) it is the
        offset of the face in the frame (98-99 % of the total on real bases);
        from the face's own centre (``"centroid"``, the default: the mean base
        shape's centroid) the first two components are the x and y patterns of
        the face and the next ones the lip motion, as in the paper's Table 1
        (60.88 / 29.25 / 2.63 %), whose coordinates were evidently measured
        from a point on the face. A pair (x, y) gives the point in pixels.
        Recorded as :attr:`origin`.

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
        method: str = PAPER.method,
        labels: Sequence[str] | None = None,
        origin: str | Sequence[float] = "centroid",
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
        self._origin_arg = origin
        self._origin = _resolve_origin(origin, pts)
        self._method = method
        self._labels = labels
        self._points = pts.copy()
        self._points.setflags(write=False)
        z = to_vector(pts)  # (m, 2n)
        # The eigenvalues and norms square the coordinates: beyond 1e150 they overflow.
        big = float(np.abs(pts - self._origin if method == "paper" else pts).max())
        if big > 1e150:
            where = (
                f" measured from origin {tuple(self._origin.tolist())}" if method == "paper" else ""
            )
            raise InputError(
                f"the base shapes{where} reach {big:g}, too large to square in float64; "
                "keep coordinates (and the origin) within 1e150"
            )
        if method == "paper":
            # Eq. 3 has no mean term: the coordinates are measured from the origin.
            rel = pts - self._origin
            data = np.concatenate([rel[:, :, 0], rel[:, :, 1]], axis=0)  # (2m, n)
            _, s, vt = np.linalg.svd(data, full_matrices=False)
            eig = s**2 / data.shape[0]
            self._mean = np.repeat(self._origin, n)  # [ox]*n + [oy]*n, to_vector's order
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
        for array in (self._mean, self._all_components, self._basis):
            array.setflags(write=False)  # public: the arrays lipgl.model.fit reads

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
            return components_for_variance(self._eigenvalues, float(k))
        raise InputError(f"k must be an int, a fraction in (0, 1] or None, got {k!r}")

    @classmethod
    def from_baseset(
        cls,
        baseset,
        k: int | float | None = None,
        method: str = PAPER.method,
        origin: str | Sequence[float] = "centroid",
    ):
        """Model of a :class:`lipgl.BaseSet`'s points, carrying its labels."""
        return cls(baseset.points, k=k, method=method, labels=baseset.labels, origin=origin)

    def with_k(self, k: int | float | None) -> ShapeModel:
        """The same model with another number of components."""
        return ShapeModel(
            self._points, k=k, method=self._method, labels=self._labels, origin=self._origin_arg
        )

    @property
    def origin(self) -> np.ndarray | None:
        """(2,) the point the "paper" model's coordinates are measured from; None for "joint"."""
        return self._origin.copy() if self._method == "paper" else None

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
    def basis(self) -> np.ndarray:
        """(2n, n_coeffs) the orthonormal ``A`` of ``z = mean + A c``; read-only."""
        return self._basis

    @property
    def eigenvalues(self) -> np.ndarray:
        """(rank,) all eigenvalues, descending."""
        return self._eigenvalues

    @property
    def components(self) -> np.ndarray:
        """(k, n) for "paper" (the P^j), (k, 2n) for "joint"; orthonormal rows."""
        return self._all_components[:, : self._k].T.copy()

    @property
    def all_components(self) -> np.ndarray:
        """(n, rank) "paper", (2n, rank) "joint": every component as a column; read-only."""
        return self._all_components

    @property
    def mean_shape(self) -> np.ndarray:
        """(n, 2) the ``mean`` of ``z = mean + A c``: the origin ("paper"), the mean base shape."""
        return to_points(self._mean)

    @property
    def base_points(self) -> np.ndarray:
        """(m, n, 2) the base shapes."""
        return self._points

    @property
    def base_coeffs(self) -> np.ndarray:
        """(m, n_coeffs) each base's own projection."""
        return self._base_coeffs

    def __repr__(self) -> str:
        x, y = self._origin
        origin = f", origin=({x:g}, {y:g})" if self._method == "paper" else ""
        head = f"ShapeModel(method={self._method!r}, m={self.m}, n={self.n}, k={self._k}"
        return f"{head}, rank={self.rank}{origin})"

    def variance_table(self) -> list[tuple[int, float, float, float]]:
        """Rows ``(component, eigenvalue, proportion, cumulative)`` like the paper's Table 1.

        One row per component the data supports (not only the k kept);
        component numbers start at 1; proportions are fractions of the sum of
        all eigenvalues (so they sum to 1). For "paper" the split depends on the
        ``origin`` (see the class docstring).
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
        return (to_vector(pts) - self._mean) @ self._basis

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
        return to_points(self._mean + c @ self._basis.T)

    # ------------------------------------------------------------------- fit
    # Sec. 3 lives in lipgl.model.fit as functions of any model with the public arrays above
    # (it imports nothing from here); bound as they are, model.fit(...) is fit(model, ...).
    max_fit_components = _fit.max_fit_components
    default_fit_components = _fit.default_fit_components
    fit_noise_gain = _fit.fit_noise_gain
    fit = _fit.fit
    fit_track = _fit.fit_track

    # ------------------------------------------------------- texture weights
    def texture_weights(self, coeffs: np.ndarray, power: float = PAPER.power) -> np.ndarray:
        """Blending weights of the base textures (Sec. 2.2, Fig. 1).

        ``d_j`` is the Euclidean distance in principal-component space between
        ``coeffs`` and base j's own coefficients; ``w_j`` is proportional to
        ``1 / d_j**power`` and the weights sum to 1. They are computed as
        ``(d_min / d_j)**power`` (no division by zero) from distances measured
        in units of a power of two near the largest coefficient magnitude, so
        the squared distances cannot overflow for any finite ``coeffs`` (1e-300
        or 1e300 alike) and, for ordinary input, are the unscaled ones to the
        last bit (scaling by a power of two is exact).
        They are exactly one-hot when ``d_min`` is within ``1e-9`` of the
        bases' rms spread in that space, i.e. when the shape coincides with a
        base.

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
        # In units of 2**e, e the exponent of the largest magnitude (per frame): scaled
        # entries below 1, differences below 2, no overflow; exact (a power of two).
        big = np.maximum(np.abs(c).max(axis=-1), np.abs(self._base_coeffs).max())  # (...,)
        e = np.frexp(big)[1]  # (...,) int
        scaled = np.ldexp(c, -e[..., None])  # (..., n_coeffs)
        scaled_bases = np.ldexp(self._base_coeffs, -e[..., None, None])  # (..., m, n_coeffs)
        d = np.linalg.norm(scaled[..., None, :] - scaled_bases, axis=-1)  # (..., m), / 2**e
        d_min = d.min(axis=-1, keepdims=True)
        near = d_min <= np.ldexp(1e-9 * self._scale, -e[..., None])
        # Off every base d > 0 (d_min > 0); at a base the one-hot row replaces the ratios,
        # whose zero distances are divided as 1 so that no division by zero happens.
        ratios = (d_min / np.where(near, 1.0, d)) ** power
        nearest = np.argmin(d, axis=-1)
        onehot = np.zeros_like(d)
        np.put_along_axis(onehot, nearest[..., None], 1.0, axis=-1)
        w = np.where(near, onehot, ratios)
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
        z = to_vector(self.reconstruct(coeffs))
        bases = to_vector(self._points)  # (m, 2n)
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
        check_same_labels(self, target, what="the source")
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
