"""TrackDriver: the paper's Sec. 3, shape coefficients fitted to tracked points.

Every frame of a :class:`~lipgl.model.track.Track` gives p of the n points; the
shape model is fitted to them by least squares (all frames at once: the fit is
tiny, and the temporal smoothing needs the whole sequence).
"""

from __future__ import annotations

import numbers
import sys
import warnings

import numpy as np

from lipgl.drive.base import Motion
from lipgl.errors import FitError, LipglWarning
from lipgl.model.shape import ShapeModel
from lipgl.settings import DEFAULTS

__all__ = ["TrackDriver", "choose_fit_k", "user_stacklevel"]


def user_stacklevel() -> int:
    """``warnings.warn``'s stacklevel that names the first caller outside lipgl.

    Drivers are called from the Synthesizer, from other drivers or directly, so
    no fixed stacklevel points at the user's line; count lipgl's own frames instead.
    """
    frame = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith("lipgl."):
        frame = frame.f_back
        level += 1
    return level


def choose_fit_k(model: ShapeModel, indices: np.ndarray, method: str) -> int | None:
    """The k lipgl fits with when none is given, warning when it had to be lowered.

    The largest k that the tracked points determine can amplify tracking noise
    many times on the untracked points, so take the largest k with a noise gain
    of at most 2 (``ShapeModel.default_fit_components``) and say so when that is
    fewer than the points determine.

    Parameters
    ----------
    model : ShapeModel
        The model with all components.
    indices : (p,) int
        The tracked points.
    method : str
        The model's method, for the hint in the warning.

    Returns
    -------
    int or None
        None when all of ``model``'s components are kept (so the model built with
        ``k=None`` is the very same one).

    Raises
    ------
    FitError
        The points determine no component at all.
    """
    k = model.default_fit_components(indices)
    if k == 0:
        raise FitError(
            f"the track's {len(indices)} points determine no shape "
            "component of the model; track more points, or pass ridge > 0"
        )
    determined = model.max_fit_components(indices)
    if k < determined:
        hint = (
            "; method='joint' (the centred model) usually does far better from few tracked points"
            if method == "paper"
            else "; pass k= (or ridge > 0) to trade noise for detail"
        )
        warnings.warn(
            f"the track's {len(indices)} points determine {determined} components of "
            f"the {method!r} shape model, but only {k} keep tracking noise from "
            f"being amplified more than 2x, so lipgl uses k={k}: the untracked points "
            f"may follow the motion poorly{hint}",
            LipglWarning,
            stacklevel=user_stacklevel(),
        )
    return None if k == model.k else k


class TrackDriver:
    """Coefficients fitted to a track's points, frame by frame (Sec. 3).

    Parameters
    ----------
    track : Track
        p tracked points per frame, indexing the driven base set's n points.
    k : int or float, optional
        Principal components (``ShapeModel`` semantics). Default: the largest k
        the track's points determine with a noise gain of at most 2, with a
        :class:`~lipgl.errors.LipglWarning` when that is fewer than they
        determine; with ``ridge > 0`` all components (the prior fills in).
    method : {"paper", "joint"}
        Shape model variant (default the tool's, :data:`lipgl.settings.DEFAULTS`).
    smooth : float
        Gaussian smoothing over frames (sigma in frames; 0 = off).
    align, ridge, clamp :
        Fit options of ``ShapeModel.fit_track``. ``align`` fits a similarity of
        the tracked points jointly with the shape; it is off by default, since a
        track measured in the bases' frame is fitted best as it is (a track of
        lipgl's scheme is aligned on its stable points by
        :class:`lipgl.drive.mouth.MouthDriver` instead).

    Examples
    --------
    >>> from lipgl.model.track import Track
    >>> from lipgl.testing import LIP_INDICES, tiny_baseset
    >>> bases = tiny_baseset()  # 6 bases of 32 points; LIP_INDICES: 10 of them
    >>> track = Track(bases.points[:3, LIP_INDICES], LIP_INDICES, fps=25)  # 3 frames
    >>> motion = TrackDriver(track, method="joint").motion(bases)
    >>> motion.coeffs.shape  # (T, c)
    (3, 5)
    """

    def __init__(
        self,
        track,
        k: int | float | None = None,
        method: str = DEFAULTS.method,
        smooth: float = DEFAULTS.smooth,
        align: bool = False,
        ridge: float = 0.0,
        clamp: float | None = None,
    ) -> None:
        self.track = track
        self.k = k
        self.method = method
        self.smooth = smooth
        self.align = align
        self.ridge = ridge
        self.clamp = clamp

    def __repr__(self) -> str:
        return (
            f"TrackDriver(T={self.track.T}, p={self.track.p}, k={self.k!r}, "
            f"method={self.method!r}, smooth={self.smooth!r})"
        )

    def model(self, baseset) -> ShapeModel:
        """The model the track is fitted on: ``baseset``'s, with the k described above.

        Parameters
        ----------
        baseset : BaseSet
            The base set the track indexes.

        Returns
        -------
        ShapeModel
        """
        k = self.k
        regularised = isinstance(self.ridge, numbers.Real) and self.ridge > 0
        if k is None and not regularised:  # with ridge > 0 the prior fills in: keep all
            full = ShapeModel.from_baseset(baseset, k=None, method=self.method)
            k = choose_fit_k(full, np.asarray(self.track.indices), self.method)
            if k is None:
                return full
        return ShapeModel.from_baseset(baseset, k=k, method=self.method)

    def fit(self, model: ShapeModel) -> np.ndarray:
        """The track's coefficients on ``model``, ``(T, model.n_coeffs)`` float64."""
        coeffs = model.fit_track(
            self.track, smooth=self.smooth, align=self.align, ridge=self.ridge, clamp=self.clamp
        )
        return np.asarray(coeffs, dtype=np.float64)

    def motion(self, baseset) -> Motion:
        """Fit the whole track on ``baseset``'s model.

        Parameters
        ----------
        baseset : BaseSet
            The base set the track indexes (its frame size too, unless ``align``).

        Returns
        -------
        Motion
            ``(track.T, c)`` coefficients at ``track.fps``.

        Raises
        ------
        TrackError
            The track indexes points the base set lacks, or was measured in a
            frame of another size (without ``align``).
        FitError
            The points cannot determine the coefficients.
        """
        # The track is checked before any model is built, so a track made for
        # another base set is named as such and not as a fit failure.
        self.track.check_baseset(baseset, allow_other_size=bool(self.align))
        model = self.model(baseset)
        return Motion(model, self.fit(model), float(self.track.fps))
