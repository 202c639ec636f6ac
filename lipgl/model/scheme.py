"""lipgl's 48-point landmark scheme and the geometry of its points.

The scheme (:data:`SCHEME`) names 48 points of mediapipe's FaceMesh (their mesh
indices are part of the scheme's definition, so this module needs no mediapipe):
both lip contours, the jaw line, the nose, the eye corners, brows and cheeks.
Tracking fills it (:mod:`lipgl.realface.landmarks`); everything that reasons about
its points lives here, below the drivers: the inter-ocular distance, the mouth
opening, alignment on the stable points and the lip motion of a clip.

Left/right are the *subject's* (mediapipe's convention): the subject's right eye
appears on the left of a frontal image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lipgl.errors import LandmarkError
from lipgl.geometry import Similarity
from lipgl.model.provenance import Scheme

__all__ = [
    "SCHEME",
    "SCHEME_NAME",
    "SCHEME_ID",
    "LandmarkScheme",
    "MOUTH",
    "OUTER_LIP",
    "INNER_LIP",
    "STABLE",
    "EYE_OUTER",
    "BROWS",
    "inter_ocular",
    "mouth_opening",
    "align_to_stable",
    "retarget_mouth",
    "lip_motion",
]

# ---------------------------------------------------------------------------
# The lipgl landmark scheme: (name, mediapipe FaceMesh index), in scheme order.
# Left/right are the *subject's* (mediapipe's convention): the subject's right
# eye appears on the left of a frontal image.
# ---------------------------------------------------------------------------
_OUTER_LIP = [  # 12 points, clockwise on the image from the right mouth corner
    ("mouth_corner_right", 61),
    ("lip_outer_upper_1", 40),
    ("lip_outer_upper_2", 37),
    ("lip_outer_upper_mid", 0),
    ("lip_outer_upper_4", 267),
    ("lip_outer_upper_5", 270),
    ("mouth_corner_left", 291),
    ("lip_outer_lower_5", 321),
    ("lip_outer_lower_4", 314),
    ("lip_outer_lower_mid", 17),
    ("lip_outer_lower_2", 84),
    ("lip_outer_lower_1", 91),
]
_INNER_LIP = [  # 8 points, same order
    ("lip_inner_right", 78),
    ("lip_inner_upper_1", 81),
    ("lip_inner_upper_mid", 13),
    ("lip_inner_upper_3", 311),
    ("lip_inner_left", 308),
    ("lip_inner_lower_3", 402),
    ("lip_inner_lower_mid", 14),
    ("lip_inner_lower_1", 178),
]
_JAW = [  # 11 points along the lower face oval, from the right cheek to the left
    ("jaw_0", 234),
    ("jaw_1", 132),
    ("jaw_2", 172),
    ("jaw_3", 150),
    ("jaw_4", 176),
    ("chin", 152),
    ("jaw_6", 400),
    ("jaw_7", 379),
    ("jaw_8", 397),
    ("jaw_9", 361),
    ("jaw_10", 454),
]
_NOSE = [
    ("nose_bridge_top", 168),
    ("nose_bridge", 6),
    ("nose_dorsum", 195),
    ("nose_tip", 4),
    ("nose_ala_right", 98),
    ("nose_ala_left", 327),
    ("subnasale", 2),
]
_EYES = [
    ("eye_right_outer", 33),
    ("eye_right_inner", 133),
    ("eye_left_inner", 362),
    ("eye_left_outer", 263),
]
_BROWS_CHEEKS = [
    ("brow_right_mid", 105),
    ("brow_right_inner", 107),
    ("brow_left_inner", 336),
    ("brow_left_mid", 334),
    ("cheek_right", 205),
    ("cheek_left", 425),
]

_ALL = _OUTER_LIP + _INNER_LIP + _JAW + _NOSE + _EYES + _BROWS_CHEEKS


@dataclass(frozen=True)
class LandmarkScheme:
    """The lipgl landmark scheme: which FaceMesh points, their names and groups.

    Attributes
    ----------
    names : tuple of str, (N,)
        Point names in scheme order (scheme index = position).
    mesh_indices : (N,) int64
        The FaceMesh (478-point, refined) index of each scheme point.
    groups : dict of str to tuple of int
        Named groups of scheme indices: ``OUTER_LIP``, ``INNER_LIP``, ``MOUTH``
        (both lip contours: the points fitted by default, like the paper's 10
        tracked points), ``JAW``, ``NOSE``, ``EYES``, ``STABLE`` (points that do
        not move with speech, used for similarity alignment: eye corners and
        nose bridge), ``EYE_OUTER`` (the two outer eye corners whose distance
        is the inter-ocular distance) and ``BROWS`` (the four eyebrow points,
        drawn as tracked by :class:`~lipgl.drive.mouth.MouthDriver`).
    """

    names: tuple[str, ...]
    mesh_indices: np.ndarray
    groups: dict[str, tuple[int, ...]]

    @property
    def n(self) -> int:
        """Number of scheme points."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Scheme index of a named point; raises LandmarkError when unknown."""
        try:
            return self.names.index(name)
        except ValueError:
            raise LandmarkError(
                f"unknown landmark name {name!r}; known names: {', '.join(self.names)}"
            ) from None


def _build_scheme() -> LandmarkScheme:
    names = tuple(name for name, _ in _ALL)
    mesh = np.array([idx for _, idx in _ALL], dtype=np.int64)
    mesh.setflags(write=False)

    def span(part: list) -> tuple[int, ...]:
        first = _ALL.index(part[0])
        return tuple(range(first, first + len(part)))

    outer = span(_OUTER_LIP)
    inner = span(_INNER_LIP)
    eyes = span(_EYES)
    bridge = tuple(names.index(n) for n in ("nose_bridge_top", "nose_bridge", "nose_dorsum"))
    groups = {
        "OUTER_LIP": outer,
        "INNER_LIP": inner,
        "MOUTH": outer + inner,
        "JAW": span(_JAW),
        "NOSE": span(_NOSE),
        "EYES": eyes,
        "BROWS": tuple(
            names.index(n)
            for n in ("brow_right_mid", "brow_right_inner", "brow_left_inner", "brow_left_mid")
        ),
        "STABLE": eyes + bridge,
        "EYE_OUTER": (names.index("eye_right_outer"), names.index("eye_left_outer")),
    }
    return LandmarkScheme(names=names, mesh_indices=mesh, groups=groups)


SCHEME = _build_scheme()
#: The scheme's name, recorded in baseset.json (``BaseSet.scheme``) and visemes.json.
SCHEME_NAME = "lipgl-mediapipe-48"
"""The lipgl landmark scheme (48 points; see :class:`LandmarkScheme`)."""

SCHEME_ID = Scheme(SCHEME_NAME, 1)
"""The scheme with its version, as base sets and tracks record it (bump on any change)."""

MOUTH = SCHEME.groups["MOUTH"]
OUTER_LIP = SCHEME.groups["OUTER_LIP"]
INNER_LIP = SCHEME.groups["INNER_LIP"]
STABLE = SCHEME.groups["STABLE"]
EYE_OUTER = SCHEME.groups["EYE_OUTER"]
BROWS = SCHEME.groups["BROWS"]


def inter_ocular(points: np.ndarray) -> np.ndarray:
    """Distance between the outer eye corners.

    Parameters
    ----------
    points : (..., N, 2) float
        Scheme points.

    Returns
    -------
    float array of shape (...)
    """
    return _point_distance(points, *EYE_OUTER)


def mouth_opening(points: np.ndarray) -> np.ndarray:
    """Vertical mouth opening, inner upper-lip to inner lower-lip midpoint, in px.

    ``points`` (..., N, 2) scheme points -> float array (...), as :func:`inter_ocular`.
    """
    return _point_distance(
        points, SCHEME.index("lip_inner_upper_mid"), SCHEME.index("lip_inner_lower_mid")
    )


def _point_distance(points: np.ndarray, a: int, b: int) -> np.ndarray:
    """Distance between scheme points ``a`` and ``b``: ``(..., N, 2)`` -> ``(...)``."""
    points = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(points[..., a, :] - points[..., b, :], axis=-1)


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
    stable = list(STABLE)
    ref = points.mean(axis=0) if reference is None else np.asarray(reference, dtype=np.float64)
    out = np.empty_like(points)
    for t in range(points.shape[0]):
        out[t] = Similarity.from_points(points[t, stable], ref[stable])(points[t])
    return out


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
    mouth = list(MOUTH)
    neutral = aligned[int(np.argmin(mouth_opening(aligned)))]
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
    eyes = list(EYE_OUTER)
    canonical = Similarity.from_points(mean[eyes], np.array([[0.0, 0.0], [1.0, 0.0]]))
    aligned = canonical(aligned)
    mouth = aligned[:, list(MOUTH)]
    neutral = mouth[int(np.argmin(mouth_opening(aligned)))]
    return mouth - neutral
