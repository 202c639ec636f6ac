"""Which driver draws a track: the one decision of it, and the checks around it.

:func:`track_driver` is what ``lipgl render``, ``lipgl eval``, batch jobs, the dub
and :meth:`lipgl.synth.Synthesizer.frames` draw a track with: the same person's
track fitted (:class:`~lipgl.drive.mouth.MouthDriver` for lipgl's scheme), another
person's carried over. Experiment B of the paper carries "the same coefficients"
to another person's bases of the same label. Bases chosen automatically (B0..B5)
from two clips do not hold the same lip shapes under the same label, so lipgl
offers two more ways (:data:`TRANSFER_MODES`):

- ``"retarget"`` (:class:`~lipgl.drive.mouth.MouthDriver` with ``retarget=True``,
  the default for automatic bases, measured in docs/results.md): the lip points'
  displacement from the driver's most closed mouth, pose and face size removed,
  is added to the target's most closed base mouth;
- ``"match"`` (:func:`match_labels`): the target's bases are relabelled after
  the driver's bases of the nearest lip shape, then the paper's label transfer.

:func:`check_track` says when a track looks like it is not of the bases' face.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
from scipy.optimize import linear_sum_assignment

from lipgl.drive.base import Driver
from lipgl.drive.likeness import SAME_FACE, track_likeness
from lipgl.drive.mouth import MouthDriver, need_scheme, scheme_track
from lipgl.drive.track import TrackDriver, user_stacklevel
from lipgl.drive.transfer import TransferDriver
from lipgl.errors import InputError, LipglWarning
from lipgl.geometry import Similarity
from lipgl.model import scheme as lm
from lipgl.model.baseset import BaseSet
from lipgl.model.scheme import lip_motion
from lipgl.model.track import Track
from lipgl.settings import DEFAULTS, Settings

__all__ = [
    "track_driver",
    "transfer_driver",
    "default_transfer",
    "TRANSFER_MODES",
    "match_labels",
    "automatic_labels",
    "check_track",
    "check_label_transfer",
    "face_difference",
    "FAR_FACE",
]

TRANSFER_MODES = ("retarget", "match", "labels")
"""How a motion reaches another person's bases: see the module docstring; ``"labels"``
is the paper's transfer by the labels as they are (A I U E O N marked alike)."""

_AUTOMATIC = re.compile(r"^B\d+$")

# Non-mouth points of a face after similarity alignment: the same person's two
# clips differ by 0.03-0.04 of the inter-ocular distance on the shared clips,
# two people by 0.035-0.075 (mediapipe pulls every face towards its template, so
# geometry alone cannot tell people apart: this only flags the clear cases).
FAR_FACE = 0.05
"""Face-shape difference (fraction of the eye distance) above which a clip is flagged as
another person's (:func:`face_difference`)."""
# Frame and face size beyond which an unaligned fit is wrong.
_FAR_SIZE = 0.15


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
    need_scheme(np.asarray(source.points), "the driver's base set")
    need_scheme(np.asarray(target.points), "the target base set")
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
    transfer_from: BaseSet | None = None,
    settings: Settings = DEFAULTS,
    brows: bool = True,
) -> tuple[BaseSet, Driver]:
    """The base set to render and the driver that carries another person's ``track`` onto it.

    Parameters
    ----------
    mode : {"retarget", "match", "labels"}
        See :data:`TRANSFER_MODES`; ``"match"`` and ``"labels"`` need ``transfer_from``.
    track : Track
        The driver's scheme points (for "match"/"labels": indexing ``transfer_from``'s points).
    target : BaseSet
        The base set that is rendered.
    transfer_from : BaseSet or None
        The driver's own base set.
    settings : Settings
        The fit's ``k``, ``method`` and ``smooth``.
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
    k, method, smooth = settings.k, settings.method, settings.smooth
    if mode == "retarget":
        drive = MouthDriver(track, k=k, method=method, smooth=smooth, retarget=True, brows=brows)
        return target, drive
    if transfer_from is None:
        raise InputError(
            f"transfer={mode!r} carries the coefficients from the base set the track was made "
            "on: give it with transfer_from="
        )
    if mode == "labels":
        check_label_transfer(target, transfer_from)
    if mode == "match":
        target = match_labels(transfer_from, target)
    # the driver's frames are mapped onto its own bases' frame first, as evaluate() does
    fit = TrackDriver(track, k=k, method=method, smooth=smooth, align=True)
    return target, TransferDriver(transfer_from, fit, k=k, method=method)


def track_driver(
    track: Track,
    baseset: BaseSet,
    transfer_from: BaseSet | None = None,
    transfer: str | None = None,
    settings: Settings = DEFAULTS,
    *,
    fit_align: bool = False,
    brows: bool = True,
    same_person: bool | None = None,
) -> tuple[BaseSet, Driver, str | None]:
    """How a track is driven: THE decision, for render, batch, eval, dub and the Synthesizer.

    - ``transfer`` or ``transfer_from`` given: another person's motion, carried by
      :func:`transfer_driver` (mode ``transfer``, else :func:`default_transfer`'s).
    - Otherwise the track is fitted on ``baseset``: a scheme track with
      ``settings.align`` by :class:`MouthDriver` (aligned on its stable points, the
      lips fitted, the brows as tracked), any other by a
      :class:`~lipgl.drive.track.TrackDriver` — unless its own clip is at hand and
      shows another person than the bases
      (:func:`lipgl.drive.likeness.track_likeness` under ``SAME_FACE``): then its
      lip motion is retargeted, with one warning that says so.

    Parameters
    ----------
    track : Track
    baseset : BaseSet
        The base set to render.
    transfer_from : BaseSet, optional
        The base set the track was made on (another person's: experiment B).
    transfer : {"retarget", "match", "labels"}, optional
        How another person's motion is carried (:data:`TRANSFER_MODES`).
    settings : Settings
        The fit's ``k``, ``method``, ``smooth`` and ``align``.
    fit_align : bool
        A track outside lipgl's scheme (hand-marked): fit a similarity of its points
        with the shape (``ShapeModel.fit_track(align=True)``), asked for explicitly
        since such a track has no known stable points.
    brows : bool
        Draw a scheme track's eyebrows as tracked (False: as fitted; ``--region auto``
        keeps the first frame's forehead, so its brows must not move).
    same_person : bool or None
        None: where the track's own clip is at hand, compare it with the bases by
        look. True: the caller did (``evaluate`` refuses another person's clip, or
        was told to go on): the track is fitted as the same person's.

    Returns
    -------
    (BaseSet, Driver, mode)
        The base set to render (relabelled for "match"), what drives it (a
        TrackDriver, MouthDriver or TransferDriver), and the transfer mode used
        (None: none).

    Raises
    ------
    TrackError
        The track does not fit the base set (its points, or its frame size where
        nothing maps it onto the bases).
    """
    mode = transfer
    if mode is None and transfer_from is not None:
        mode = default_transfer(baseset, transfer_from)
    stable = settings.align and scheme_track(track, transfer_from or baseset)
    fit_align = fit_align and not stable
    # aligned or retargeted frames are mapped onto the bases whatever the frame size
    track.check_baseset(
        transfer_from or baseset, allow_other_size=stable or fit_align or mode == "retarget"
    )
    if mode is None:
        scheme = scheme_track(track, baseset)
        known = same_person is not None
        likeness = track_likeness(track, baseset) if scheme and not known else None
        if likeness is None or likeness >= SAME_FACE:
            known = known or likeness is not None
            check_track(track, baseset, align=settings.align, person_known=known)
            if settings.align and scheme:  # head pose off by the stable points: what eval scores
                k, method, smooth = settings.k, settings.method, settings.smooth
                return baseset, MouthDriver(track, k, method, smooth, brows=brows), None
            fit = TrackDriver(track, settings.k, settings.method, settings.smooth, align=fit_align)
            return baseset, fit, None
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
    target, drive = transfer_driver(mode, track, baseset, transfer_from, settings, brows=brows)
    return target, drive, mode
