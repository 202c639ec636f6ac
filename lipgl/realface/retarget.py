"""Another person's lip motion on a base set: retargeting, matched labels, checks.

Experiment B of the paper carries "the same coefficients" to another person's
bases of the same label. Bases chosen automatically (B0..B5) from two clips do
not hold the same lip shapes under the same label, so lipgl offers two ways:

- ``"retarget"`` (:class:`MouthDriver` with ``retarget=True``, the default for
  automatic bases, measured in docs/results.md): the lip points' displacement
  from the driver's most closed mouth, pose and face size removed, is added to
  the target's most closed base mouth. Those lips are drawn as they are (the
  target's m - 1 components cannot hold another person's lip motion), the
  rest of the face and its texture weights come from the target's model fitted
  to them, and the mouth's cavity from the bases open as far
  (:data:`RETARGET_BLEND`);
- ``"match"`` (:func:`match_labels`): the target's bases are relabelled after
  the driver's bases of the nearest lip shape, then the paper's label transfer.

:func:`check_track` says when a track looks like it is not of the bases' face.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from lipgl.drive.base import Motion
from lipgl.drive.track import TrackDriver, user_stacklevel
from lipgl.drive.transfer import TransferDriver
from lipgl.errors import InputError, LipglWarning
from lipgl.geometry import Similarity
from lipgl.model.baseset import BaseSet
from lipgl.model.blend import Blend
from lipgl.model.fit import smooth_frames
from lipgl.model.track import Track
from lipgl.realface import landmarks as lm
from lipgl.realface.bases import align_to_stable, lip_motion, retarget_mouth
from lipgl.realface.identity import SAME_FACE, track_likeness
from lipgl.settings import DEFAULTS

__all__ = [
    "MouthDriver",
    "RETARGET_BLEND",
    "scheme_track",
    "match_labels",
    "automatic_labels",
    "check_track",
    "face_difference",
    "TRANSFER_MODES",
    "FAR_FACE",
    "track_driver",
    "transfer_driver",
    "default_transfer",
    "check_label_transfer",
]

TRANSFER_MODES = ("retarget", "match", "labels")
"""How a motion reaches another person's bases: see the module docstring; ``"labels"``
is the paper's transfer by the labels as they are (A I U E O N marked alike)."""

_AUTOMATIC = re.compile(r"^B\d+$")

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

# Non-mouth points of a face after similarity alignment: the same person's two
# clips differ by 0.03-0.04 of the inter-ocular distance on the shared clips,
# two people by 0.035-0.075 (mediapipe pulls every face towards its template, so
# geometry alone cannot tell people apart: this only flags the clear cases).
FAR_FACE = 0.05
"""Face-shape difference (fraction of the eye distance) above which a clip is flagged as
another person's (:func:`face_difference`)."""
# Frame and face size beyond which an unaligned fit is wrong.
_FAR_SIZE = 0.15


def _need_scheme(points: np.ndarray, what: str) -> None:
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
        _need_scheme(bases, "the base set")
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


def automatic_labels(baseset: BaseSet) -> bool:
    """Whether the labels are lipgl's automatic ``B0 .. B{m-1}`` (no lip shape named)."""
    return all(_AUTOMATIC.match(label) for label in baseset.labels)


def match_labels(source: BaseSet, target: BaseSet) -> BaseSet:
    """``target`` relabelled so that each label names the source base of the nearest lip shape.

    Lip shapes are compared as :func:`lip_motion` does (displacement from the
    set's most closed mouth, pose and face size removed), and the bases are
    paired one to one by the assignment of least total distance.

    Parameters
    ----------
    source, target : BaseSet
        Two base sets of the lipgl scheme with the same number of bases.

    Returns
    -------
    BaseSet
        ``target``'s images and points in their order, with the source's labels.
    """
    if source.m != target.m:
        raise InputError(
            f"the driver's base set has {source.m} bases and the target's {target.m}: "
            "labels can be matched only one to one"
        )
    _need_scheme(np.asarray(source.points), "the driver's base set")
    _need_scheme(np.asarray(target.points), "the target base set")
    a = lip_motion(np.asarray(source.points, dtype=np.float64)).reshape(source.m, -1)
    b = lip_motion(np.asarray(target.points, dtype=np.float64)).reshape(target.m, -1)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)  # (source, target)
    rows, cols = linear_sum_assignment(cost)
    labels = [""] * target.m
    for i, j in zip(rows, cols, strict=True):
        labels[j] = source.labels[i]
    return BaseSet(
        target.images,
        target.points,
        labels,
        target.triangles,
        target.point_names,
        scheme=target.scheme,
        sources=target.sources,
    )


def face_difference(points: np.ndarray, baseset: BaseSet) -> float:
    """How far a clip's face is from the bases' face, pose and size removed.

    The mean of the clip's frames, each similarity-aligned on the STABLE points
    onto the bases' mean shape, is compared with that mean shape on the points
    outside the mouth (which moves): rms distance over the inter-ocular distance.

    Parameters
    ----------
    points : (T, N, 2) float
        Scheme points of the clip.

    Returns
    -------
    float
    """
    reference = np.asarray(baseset.points, dtype=np.float64).mean(axis=0)
    stable = list(lm.STABLE)
    aligned = np.stack(
        [Similarity.from_points(frame[stable], reference[stable])(frame) for frame in points]
    ).mean(axis=0)
    mouth = set(lm.MOUTH)
    rest = [i for i in range(lm.SCHEME.n) if i not in mouth]
    rms = np.sqrt(((aligned[rest] - reference[rest]) ** 2).sum(axis=1).mean())
    return float(rms / lm.inter_ocular(reference))


def _clip_of(baseset: BaseSet):
    clips = {s.clip for s in baseset.sources or () if s is not None and s.frame is not None}
    return next(iter(clips)) if len(clips) == 1 else None


def check_track(track: Track, baseset: BaseSet, align: bool, person_known: bool = False) -> None:
    """Warn where fitting ``track`` directly on ``baseset`` is likely to be wrong.

    - The track was measured on another clip than the bases' (both recorded) and
      its face differs from the bases' by more than the same person's clips do:
      another person, whose lip shapes the bases' model cannot copy; the warning
      names ``transfer="retarget"``.
    - Without ``align``: a frame size, face size or face position far from the
      bases' (another clip, or a track of unknown provenance); the warning names
      ``align=True``.

    ``person_known``: the clip was compared with the bases by look already
    (:func:`track_driver`), so the face-shape guess is not made. Mismatched schemes
    are refused by :meth:`Track.check_baseset`.
    """
    bases_clip = _clip_of(baseset)
    same_clip = track.clip is not None and bases_clip is not None and track.clip.same_as(bases_clip)
    if same_clip:
        return
    full = scheme_track(track, baseset)
    if full and not person_known:
        where = f"{track.clip.name}" if track.clip is not None else "a clip of unknown origin"
        differs = face_difference(track.points, baseset)
        if differs > FAR_FACE:
            warnings.warn(
                f"the track ({where}) looks like another person's face than the bases' (face "
                f"shape differs by {differs:.1%} of the eye distance; the same person's clips "
                "differ by under 5%): its lip shapes are fitted as they are, use "
                'transfer="retarget" to carry only its lip motion onto this face',
                LipglWarning,
                stacklevel=user_stacklevel(),
            )
    if align:
        return
    reasons = []
    if track.image_size is not None and tuple(track.image_size) != tuple(baseset.size):
        w, h = track.image_size
        reasons.append(f"{w}x{h} frames, the bases {baseset.width}x{baseset.height}")
    if full:
        ref = np.asarray(baseset.points, dtype=np.float64).mean(axis=0)
        mean = np.asarray(track.points, dtype=np.float64).mean(axis=0)
        iod_ref, iod = float(lm.inter_ocular(ref)), float(lm.inter_ocular(mean))
        shift = float(np.linalg.norm(mean[list(lm.STABLE)].mean(0) - ref[list(lm.STABLE)].mean(0)))
        if abs(iod / iod_ref - 1) > _FAR_SIZE:
            reasons.append(f"a face {iod / iod_ref:.2f}x the bases' size")
        if shift > _FAR_SIZE * iod_ref:
            reasons.append(f"the face {shift:.0f} px away from the bases'")
    if reasons:
        warnings.warn(
            "the track does not sit on the bases' face (" + "; ".join(reasons) + "): the fit "
            "will put its points where they are; fit with align=True to map them onto the bases",
            LipglWarning,
            stacklevel=user_stacklevel(),
        )


def check_label_transfer(target: BaseSet, source: BaseSet) -> None:
    """Refuse the paper's transfer by label between two sets of automatic labels (B0..).

    Raises
    ------
    InputError
        Both sets' labels were chosen automatically: they name no lip shape.
    """
    if automatic_labels(target) and automatic_labels(source):
        raise InputError(
            f"transfer='labels' pairs the bases by label, but {', '.join(target.labels)} were "
            "chosen automatically and name no lip shape in either set: use transfer='retarget' "
            "or transfer='match' (labels paired by lip shape)"
        )


def default_transfer(target: BaseSet, source: BaseSet | None = None) -> str:
    """lipgl's choice of transfer mode: "labels" for named bases, else "retarget".

    Bases labelled by hand (A I U E O N in both sets, the paper's experiment B)
    hold the same lip shape under the same label, and the paper's transfer uses
    them as they are. Automatic labels B0.. name nothing: "retarget" measured
    best there (mean opening correlation 0.974 against 0.840 for "match" over
    the 30 ordered pairs of shared speakers, docs/results.md).
    """
    if source is not None and not (automatic_labels(target) and automatic_labels(source)):
        return "labels"
    return "retarget"


def transfer_driver(
    mode: str,
    track: Track,
    target: BaseSet,
    source: BaseSet | None = None,
    k: int | float | None = None,
    method: str = DEFAULTS.method,
    smooth: float = DEFAULTS.smooth,
    brows: bool = True,
) -> tuple[BaseSet, object]:
    """The base set to render and the driver that carries another person's ``track`` onto it.

    Parameters
    ----------
    mode : {"retarget", "match", "labels"}
        See :data:`TRANSFER_MODES`; ``"match"`` and ``"labels"`` need ``source``.
    track : Track
        The driver's scheme points (for "match"/"labels": indexing ``source``'s points).
    target : BaseSet
        The base set that is rendered.
    source : BaseSet or None
        The driver's own base set.
    k, method, smooth :
        As for :class:`TrackDriver`.
    brows : bool
        For "retarget": draw the driver's brow motion (:class:`MouthDriver`).

    Returns
    -------
    (BaseSet, Driver)
        ``target`` (relabelled for "match") and a :class:`MouthDriver` or a
        :class:`~lipgl.drive.transfer.TransferDriver`.
    """
    if mode not in TRANSFER_MODES:
        raise InputError(f"transfer must be one of {', '.join(TRANSFER_MODES)}, got {mode!r}")
    if mode == "retarget":
        drive = MouthDriver(track, k=k, method=method, smooth=smooth, retarget=True, brows=brows)
        return target, drive
    if source is None:
        raise InputError(
            f"transfer={mode!r} carries the coefficients from the base set the track was made "
            "on: give it with transfer_from="
        )
    if mode == "labels":
        check_label_transfer(target, source)
    if mode == "match":
        target = match_labels(source, target)
    # the driver's frames are mapped onto its own bases' frame first, as evaluate() does
    fit = TrackDriver(track, k=k, method=method, smooth=smooth, align=True)
    return target, TransferDriver(source, fit, k=k, method=method)


def track_driver(
    track: Track,
    baseset: BaseSet,
    source: BaseSet | None = None,
    transfer: str | None = None,
    *,
    align: bool = DEFAULTS.align,
    k: int | float | None = None,
    method: str = DEFAULTS.method,
    smooth: float = DEFAULTS.smooth,
    brows: bool = True,
) -> tuple[BaseSet, object, str | None]:
    """What ``lipgl render`` (and a batch job) draws for a track: the one decision of it.

    - ``transfer`` or ``source`` given: another person's motion, carried by
      :func:`transfer_driver` (mode ``transfer``, else :func:`default_transfer`'s).
    - Otherwise the track is fitted on ``baseset`` (aligned on its stable points,
      :class:`MouthDriver`, for a scheme track with ``align``) — unless its own
      clip is at hand and shows another person than the bases
      (:func:`lipgl.realface.identity.track_likeness` under ``SAME_FACE``): then
      its lip motion is retargeted, with one warning that says so.

    Returns
    -------
    (BaseSet, driver, mode)
        The base set to render (relabelled for "match"), what drives it (a Track,
        MouthDriver or TransferDriver), and the transfer mode used (None: none).
    """
    mode = transfer or (default_transfer(baseset, source) if source is not None else None)
    opts = {"k": k, "method": method, "smooth": smooth, "brows": brows}
    if mode is None:
        scheme = scheme_track(track, baseset)
        likeness = track_likeness(track, baseset) if scheme else None
        if likeness is None or likeness >= SAME_FACE:
            check_track(track, baseset, align=align, person_known=likeness is not None)
            if align and scheme:  # head pose off by the stable points: what eval scores
                return baseset, MouthDriver(track, **opts), None
            return baseset, track, None
        warnings.warn(
            f"the track's clip {track.clip.name} shows another person than the bases (their "
            f"upper faces look alike at {likeness:.2f}; one person's clips measure 0.86 or "
            "more, docs/identity.md): its lip motion is retargeted onto this face "
            '(transfer="retarget"); give that person\'s bases with transfer_from= to carry '
            "their coefficients instead",
            LipglWarning,
            stacklevel=user_stacklevel(),
        )
        mode = "retarget"
    target, drive = transfer_driver(mode, track, baseset, source, **opts)
    return target, drive, mode
