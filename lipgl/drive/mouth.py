"""MouthDriver: a scheme track's lip motion on a base set, head pose removed.

The driver ``lipgl render``, ``eval`` and batch jobs draw a track of lipgl's
landmark scheme with (:func:`lipgl.drive.choose.track_driver` decides): every frame
is aligned on its stable points onto the bases' face and only the lips are
fitted; for another person (``retarget=True``) the lips' displacement from the
track's most closed mouth is added to the bases' most closed mouth instead, and
the mouth's cavity is textured from the bases open as far (:data:`RETARGET_BLEND`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lipgl.drive.base import Motion
from lipgl.drive.track import TrackDriver
from lipgl.errors import InputError
from lipgl.model import scheme as lm
from lipgl.model.baseset import BaseSet
from lipgl.model.blend import Blend
from lipgl.model.fit import smooth_frames
from lipgl.model.scheme import align_to_stable, retarget_mouth
from lipgl.model.track import Track
from lipgl.settings import DEFAULTS

__all__ = ["MouthDriver", "RETARGET_BLEND", "need_scheme", "scheme_track"]

_GAPS = tuple(
    (lm.SCHEME.index(f"lip_inner_{upper}"), lm.SCHEME.index(f"lip_inner_{lower}"))
    for upper, lower in (("upper_1", "lower_1"), ("upper_mid", "lower_mid"), ("upper_3", "lower_3"))
)
RETARGET_BLEND = Blend(mouth=lm.INNER_LIP, mouth_gaps=_GAPS)
"""The texture rule of retargeted lips: the face's weights from the fit, the mouth's
(the inner lip contour's triangles) from the bases whose inner lips are as far apart.
The fit's weights follow the target's own lip shapes, not another person's: a driver
whose lips rest parted was drawn parted with a closed base's cavity, which reads as
closed (experiment B's lowest pairs, docs/results.md)."""


def need_scheme(points: np.ndarray, what: str) -> None:
    """Refuse points that are not all of lipgl's scheme, naming ``what`` holds them."""
    if points.shape[-2] != lm.SCHEME.n:
        raise InputError(
            f"{what} has {points.shape[-2]} points; retargeting needs all {lm.SCHEME.n} points "
            f"of the scheme {lm.SCHEME_ID} (a track from lipgl track, bases from lipgl bases)"
        )


def _full_points(track: Track) -> np.ndarray:
    """(T, N, 2) scheme points of a track that holds every scheme point, in order."""
    if track.p != lm.SCHEME.n or not np.array_equal(track.indices, np.arange(lm.SCHEME.n)):
        raise InputError(
            f"the track follows {track.p} points; retargeting needs all {lm.SCHEME.n} points "
            f"of the scheme {lm.SCHEME_ID} (track the clip with lipgl track)"
        )
    return np.asarray(track.points, dtype=np.float64)


class MouthDriver:
    """A scheme track's lip motion, head pose removed, fitted on the driven base set.

    Every frame is similarity-aligned on its STABLE points (eye corners, nose
    bridge) onto the bases' mean face, and only the MOUTH points are fitted
    (:class:`TrackDriver`), as ``lipgl eval`` and ``lipgl dub`` do: the pose and
    size of the tracked face do not leak into the mouth. With ``retarget`` the
    track is another person's: the lip points' displacement from the track's most
    closed mouth is added to the most closed base's lips (:func:`retarget_mouth`)
    instead of fitting its lip shapes.

    The eyebrows (``landmarks.BROWS``) are drawn where the track has them, aligned
    like the lips and smoothed like the coefficients (retargeted: their
    displacement from the track's median brows, added to the bases' mean brows).
    Fitted with the lips, they would follow the lips, not the face: on experiment
    A's drives the re-detected brow error is 0.64-4.65 px with the fit's brows and
    0.36-1.31 px with the tracked ones (docs/results.md, "Eyebrows").

    Parameters
    ----------
    track : Track
        All scheme points per frame (``lipgl track``), any frame size.
    k, method, smooth :
        As for :class:`TrackDriver`.
    retarget : bool
        Carry lip displacements (another person), not lip shapes (the same person).
    brows : bool
        Draw the tracked eyebrows (False: the fit's, as the paper's lip-only fit).
    """

    def __init__(
        self,
        track: Track,
        k: int | float | None = None,
        method: str = DEFAULTS.method,
        smooth: float = DEFAULTS.smooth,
        retarget: bool = False,
        brows: bool = True,
    ) -> None:
        self.track = track
        self.k = k
        self.method = method
        self.smooth = smooth
        self.retarget = retarget
        self.brows = brows

    def __repr__(self) -> str:
        return (
            f"MouthDriver(T={self.track.T}, k={self.k!r}, method={self.method!r}, "
            f"retarget={self.retarget}, brows={self.brows})"
        )

    def lip_points(self, baseset: BaseSet) -> np.ndarray:
        """(T, 20, 2) the lip points to fit, in ``baseset``'s frame."""
        driver = _full_points(self.track)
        bases = np.asarray(baseset.points, dtype=np.float64)
        need_scheme(bases, "the base set")
        if not self.retarget:
            return align_to_stable(driver, reference=bases.mean(axis=0))[:, list(lm.MOUTH)]
        # The most closed base's lips, in the mean face's frame like the driver's.
        mean = bases.mean(axis=0)
        closed = bases[[int(np.argmin(lm.mouth_opening(bases)))]]
        return retarget_mouth(driver, mean, align_to_stable(closed, reference=mean)[0])

    def motion(self, baseset: BaseSet) -> Motion:
        """Fit ``baseset``'s model to the lip points of every frame."""
        lips = Track(
            self.lip_points(baseset),
            np.array(lm.MOUTH, dtype=np.int64),
            self.track.fps,
            baseset.size,
            scheme=baseset.scheme,
        )
        fit = TrackDriver(lips, k=self.k, method=self.method, smooth=self.smooth, align=False)
        # Only the lips were fitted, in the mean face's frame: that is where the head is.
        motion = replace(fit.motion(baseset), head="mean")
        if not (self.retarget or self.brows):
            return motion
        points = motion.shapes().copy()
        if self.brows:
            points[:, list(lm.BROWS)] = smooth_frames(self.brow_points(baseset), self.smooth)
        if not self.retarget:
            return replace(motion, points=points)
        points[:, list(lm.MOUTH)] = smooth_frames(lips.points, self.smooth)
        return replace(motion, points=points, blend=RETARGET_BLEND)

    def brow_points(self, baseset: BaseSet) -> np.ndarray:
        """(T, 4, 2) the eyebrow points to draw, in ``baseset``'s frame."""
        mean = np.asarray(baseset.points, dtype=np.float64).mean(axis=0)
        brows = align_to_stable(_full_points(self.track), reference=mean)[:, list(lm.BROWS)]
        if not self.retarget:
            return brows
        return mean[list(lm.BROWS)] + (brows - np.median(brows, axis=0))


def scheme_track(track: Track, baseset: BaseSet) -> bool:
    """Whether ``track`` and ``baseset`` both hold every point of lipgl's scheme, in order."""
    full = track.p == lm.SCHEME.n and np.array_equal(track.indices, np.arange(lm.SCHEME.n))
    return bool(full and baseset.n == lm.SCHEME.n)
