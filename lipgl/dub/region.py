"""The mouth region of the lipgl scheme: its mesh, its outer ring and its feather.

The region is the lower face: both lip contours, the jaw line from cheek to cheek,
the cheek points and the nose's lower edge (alae and subnasale), so the top stops
below the nose. Around its border loop an outer ring is added, pushed outward
from the mouth centre by ``pad`` times the inter-ocular distance. The feather
alpha, a vertex attribute of the render pass, is 1 on the region's points and 0
on the ring, linear across each triangle in between: continuous everywhere, and
0 where the rendered region meets the untouched footage.

Vertices given to the Renderer are the 48 scheme points followed by the ring (a
:class:`~lipgl.model.mesh.Mesh` without anchors); the triangles use only the
region's points and the ring, so nothing else is drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

from lipgl.errors import InputError
from lipgl.model.mesh import Mesh
from lipgl.realface import landmarks as lm

__all__ = ["BORDER", "CORE", "MouthRegion", "mouth_region", "ring_points"]

_TOP = ("cheek_left", "nose_ala_left", "subnasale", "nose_ala_right", "cheek_right")
BORDER: tuple[int, ...] = tuple(lm.SCHEME.groups["JAW"]) + tuple(lm.SCHEME.index(n) for n in _TOP)
"""The region's border loop: the jaw line from the right cheek to the left, then back
along the left cheek, under the nose and along the right cheek."""

CORE: tuple[int, ...] = tuple(lm.MOUTH) + BORDER
"""Every scheme point of the region (the lips and the border loop)."""


def ring_points(points: np.ndarray, pad: float) -> np.ndarray:
    """The outer ring of one shape: each border point pushed outward, along the loop's normal.

    The push at a border point is along the mitre of its two edges' outward normals,
    so the feather is ``pad`` wide along every edge (a radial push from the mouth
    would run along the border where it turns, and fold the feather's strip).

    Parameters
    ----------
    points : (48, 2) float
        Scheme points.
    pad : float
        Push distance as a fraction of the inter-ocular distance.

    Returns
    -------
    (len(BORDER), 2) float64
    """
    points = np.asarray(points, dtype=np.float64)
    border = points[list(BORDER)]
    edge = np.roll(border, -1, axis=0) - border  # edge i runs from point i to point i+1
    normal = np.c_[edge[:, 1], -edge[:, 0]]
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    # Outward: the loop's signed area says which side of the edges is outside.
    x, y = border[:, 0], border[:, 1]
    if float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) < 0:
        normal = -normal
    before = np.roll(normal, 1, axis=0)  # the edge that ends at point i
    miter = before + normal
    miter /= np.maximum(np.linalg.norm(miter, axis=1, keepdims=True), 1e-9)
    # A mitred push keeps the feather pad wide along both edges, even at a sharp
    # corner (capped at 2x, for nearly reversed edges).
    cos = np.maximum(np.einsum("ij,ij->i", miter, normal), 0.5)
    step = pad * float(lm.inter_ocular(points))
    return border + miter * (step / cos)[:, None]


@dataclass(frozen=True, eq=False)
class MouthRegion:
    """The region's mesh over ``48 + len(BORDER)`` vertices, and its feather.

    Attributes
    ----------
    mesh : Mesh
        Triangles over the scheme points then the ring (no anchors).
    alpha : (48 + len(BORDER),) float64
        1 on the region's points, 0 on the ring (and on unused scheme points).
    pad : float
        The ring's push, in inter-ocular distances.
    """

    mesh: Mesh
    alpha: np.ndarray
    pad: float

    def vertices(self, points: np.ndarray, ring_from: np.ndarray | None = None) -> np.ndarray:
        """Vertex positions: the 48 points, then the ring of ``ring_from`` (default ``points``).

        Returns
        -------
        (48 + len(BORDER), 2) float64
        """
        points = np.asarray(points, dtype=np.float64)
        ring = ring_points(points if ring_from is None else ring_from, self.pad)
        return np.concatenate([points, ring])


def _inside(polygon: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Even-odd test of points ``p`` (k, 2) against a closed polygon (v, 2)."""
    x, y = p[:, 0:1], p[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return ((crosses & (x < xs)).sum(axis=1) % 2) == 1


def _missing_edges(tri: np.ndarray, b: np.ndarray, b1: np.ndarray) -> list[tuple[int, int]]:
    """Border edges that fewer than two triangles share (a hole beside the border)."""
    count: dict[tuple[int, int], int] = {}
    for t in tri:
        for i in range(3):
            e = tuple(sorted((int(t[i]), int(t[(i + 1) % 3]))))
            count[e] = count.get(e, 0) + 1
    edges = [tuple(sorted((int(x), int(y)))) for x, y in zip(b, b1, strict=True)]
    return [e for e in edges if count.get(e, 0) < 2]


def mouth_region(reference: np.ndarray, pad: float = 0.15) -> MouthRegion:
    """Triangulate the region on a reference shape (e.g. the bases' mean).

    Parameters
    ----------
    reference : (48, 2) float
        Scheme points of a typical, closed or half-open mouth.
    pad : float
        Ring distance in inter-ocular distances (> 0).

    Returns
    -------
    MouthRegion

    Raises
    ------
    InputError
        Not the 48-point scheme, or a degenerate shape.
    """
    reference = np.asarray(reference, dtype=np.float64)
    if reference.shape != (lm.SCHEME.n, 2):
        raise InputError(
            f"the mouth region needs the {lm.SCHEME.n}-point lipgl scheme, got points of "
            f"shape {reference.shape}"
        )
    if not pad > 0:
        raise InputError(f"pad must be > 0, got {pad!r}")
    n = lm.SCHEME.n
    ring = ring_points(reference, pad)
    allv = np.concatenate([reference, ring])
    # The inside: Delaunay of the region's points, kept where inside the border loop.
    core = np.array(CORE, dtype=np.int64)
    tri = core[Delaunay(reference[core]).simplices]
    tri = tri[_inside(reference[list(BORDER)], allv[tri].mean(axis=1))]
    # The feather: a strip of two triangles per border edge, out to the ring, so every
    # outer edge of the region joins two ring vertices (alpha 0 all along it).
    b = np.array(BORDER, dtype=np.int64)
    r = np.arange(n, n + len(BORDER), dtype=np.int64)
    b1, r1 = np.roll(b, -1), np.roll(r, -1)
    strip = np.concatenate([np.c_[b, b1, r1], np.c_[b, r1, r]])
    tri = np.concatenate([tri, strip])
    missing = _missing_edges(tri, b, b1)
    if missing:
        raise InputError(
            f"the mouth region's border is not triangulated on this shape (edges {missing}); "
            "the bases' mean face may be degenerate"
        )
    # Counter-clockwise on screen (y down), as lipgl's meshes are.
    v = allv[tri]
    cross = (v[:, 1, 0] - v[:, 0, 0]) * (v[:, 2, 1] - v[:, 0, 1]) - (v[:, 1, 1] - v[:, 0, 1]) * (
        v[:, 2, 0] - v[:, 0, 0]
    )
    tri[cross > 0] = tri[cross > 0][:, [0, 2, 1]]
    alpha = np.zeros(n + len(BORDER))
    alpha[list(CORE)] = 1.0
    mesh = Mesh(triangles=tri.astype(np.int32), anchors=np.zeros((0, 2)), n_points=n + len(BORDER))
    return MouthRegion(mesh=mesh, alpha=alpha, pad=float(pad))
