"""Triangular patches over the feature points plus fixed border anchors.

The paper maps each base's texture onto triangular patches whose vertices are
the feature points (Sec. 2.2). lipgl adds fixed anchors on the frame border so
the mesh covers the whole frame ``[0, W] x [0, H]``: the face region moves with
the points and the background, tied to the anchors, stays still.

Vertices are the n feature points followed by the a anchors. Triangles are
built once, on the mean shape of the bases:

- inside the convex hull of the mean shape: the user's triangles over the n
  points if given (they must tile that hull), else scipy's Delaunay triangulation;
- between that hull and the frame border (the "ring"): Delaunay of the hull's
  boundary vertices plus the anchors, minus the triangles whose three vertices
  are all hull vertices (those lie inside the hull, which is already covered).

Orientation: every stored triangle is counter-clockwise *as seen on screen*
(x right, y down). In the pixel coordinates themselves that is a negative
cross product ``(b - a) x (c - a) < 0``; once y is flipped upwards (OpenGL's
normalised device coordinates) these triangles are counter-clockwise, GL's
default front face. :func:`screen_areas` returns the area with the sign that is
positive for this orientation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from lipgl.errors import MeshError

__all__ = ["Mesh", "build_mesh", "triangle_problems", "border_anchors", "screen_areas"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """Triangles over the n feature points and a fixed border anchors.

    Attributes
    ----------
    triangles : (t, 3) int32
        Vertex indices: ``0 .. n-1`` are the feature points, ``n .. n+a-1`` the
        anchors. Counter-clockwise on screen (see the module docstring).
    anchors : (a, 2) float64
        Fixed points on the frame border, in base-image pixels.
    n_points : int
        n, the number of feature points.
    """

    triangles: np.ndarray
    anchors: np.ndarray
    n_points: int

    def vertices(self, points: np.ndarray) -> np.ndarray:
        """All vertex positions for one shape.

        Parameters
        ----------
        points : (n, 2) float
            Feature points of the shape, in base-image pixels.

        Returns
        -------
        (n + a, 2) float64
            The points followed by the anchors.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.shape != (self.n_points, 2):
            raise MeshError(
                f"points have shape {points.shape}; this mesh expects ({self.n_points}, 2)"
            )
        return np.concatenate([points, self.anchors], axis=0)

    @property
    def n_vertices(self) -> int:
        """n + a."""
        return self.n_points + len(self.anchors)


def border_anchors(size: tuple[int, int], per_side: int = 2) -> np.ndarray:
    """Anchors on the border of the frame ``[0, W] x [0, H]``.

    Parameters
    ----------
    size : (W, H)
    per_side : int
        Number of intervals per side (2: corners and edge midpoints).

    Returns
    -------
    (4 * per_side, 2) float64
        Counter-clockwise on screen, starting at the top-left corner.
    """
    width, height = float(size[0]), float(size[1])
    s = np.arange(per_side) / per_side
    # Walk the border counter-clockwise as seen on screen: top-left, down the left side,
    # along the bottom, up the right side, back along the top.
    left = np.stack([np.zeros_like(s), s * height], axis=1)
    bottom = np.stack([s * width, np.full_like(s, height)], axis=1)
    right = np.stack([np.full_like(s, width), height - s * height], axis=1)
    top = np.stack([width - s * width, np.zeros_like(s)], axis=1)
    return np.concatenate([left, bottom, right, top], axis=0)


def screen_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed triangle areas, positive when counter-clockwise on screen (y down).

    Parameters
    ----------
    vertices : (v, 2) float
    triangles : (t, 3) int

    Returns
    -------
    (t,) float64
    """
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    return -0.5 * cross


def _orient(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Reorder each triangle to be counter-clockwise on screen."""
    triangles = triangles.copy()
    flip = screen_areas(vertices, triangles) < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1]]
    return triangles


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _boundary_edges(triangles: np.ndarray) -> list[tuple[int, int]]:
    """Undirected edges used by exactly one triangle."""
    count: dict[tuple[int, int], int] = {}
    for tri in triangles:
        for i in range(3):
            a, b = int(tri[i]), int(tri[(i + 1) % 3])
            key = (min(a, b), max(a, b))
            count[key] = count.get(key, 0) + 1
    return [e for e, c in count.items() if c == 1]


def build_mesh(
    points: np.ndarray, size: tuple[int, int], triangles: np.ndarray | None = None
) -> Mesh:
    """Triangulate the mean shape and tie it to fixed anchors on the frame border.

    Parameters
    ----------
    points : (m, n, 2) or (n, 2) float
        Base shapes (their mean is triangulated) or one shape, in pixels.
    size : (W, H)
        Frame size; anchors sit at its corners and edge midpoints.
    triangles : (t, 3) int or None
        User triangles over the n points. They must tile the convex hull of the
        mean shape (no gaps, no overlaps, none degenerate); they are re-ordered
        to be counter-clockwise on screen. None: Delaunay of the mean shape.

    Returns
    -------
    Mesh

    Raises
    ------
    MeshError
        Mean shape with fewer than 3 non-collinear points, points outside the
        frame, user triangles that are degenerate, out of range or do not tile
        the hull (the message lists them).
    """

    mean = _mean_shape(points)
    width, height = float(size[0]), float(size[1])
    if not (width > 0 and height > 0):
        raise MeshError(f"frame size must be positive, got {size}")
    eps = 1e-9 * max(width, height)
    _check_placed(mean, width, height, eps)
    anchors = border_anchors((width, height))
    try:
        hull = ConvexHull(mean)
    except QhullError as e:
        raise MeshError(
            f"the mean shape's points are collinear or repeated; cannot mesh ({e})"
        ) from None
    hull_area = float(hull.volume)
    area_tol = 1e-9 * width * height
    inner = _inner_triangles(mean, triangles, hull_area, area_tol)
    anchors, ring = _border_ring(mean, inner, anchors, hull_area, (width, height), area_tol)
    verts = np.concatenate([mean, anchors], axis=0)
    all_tri = np.concatenate([inner, ring], axis=0)
    areas = screen_areas(verts, all_tri)
    if (areas <= 0).any() or not np.isclose(areas.sum(), width * height, rtol=1e-9):
        raise MeshError(
            "could not tie the mean shape to the frame border: the triangles cover "
            f"{areas.sum():.6g} px^2 instead of {width * height:.6g}; please report this "
            "with the base set's points"
        )
    return Mesh(triangles=all_tri.astype(np.int32), anchors=anchors, n_points=mean.shape[0])


def _mean_shape(points: np.ndarray) -> np.ndarray:
    """The (n, 2) shape to triangulate: the mean of the base shapes, or the one shape."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 3:
        mean = pts.mean(axis=0)
    elif pts.ndim == 2:
        mean = pts
    else:
        raise MeshError(f"points have shape {pts.shape}; expected (m, n, 2) or (n, 2)")
    if mean.ndim != 2 or mean.shape[1] != 2 or mean.shape[0] < 3:
        raise MeshError(f"points have shape {pts.shape}; need at least 3 points (x, y)")
    if not np.isfinite(mean).all():
        raise MeshError("points contain NaN or inf; check the base set")
    return mean


def _check_placed(mean: np.ndarray, width: float, height: float, eps: float) -> None:
    """Every point strictly inside the frame, and each in a place of its own."""
    inside = (mean[:, 0] > eps) & (mean[:, 0] < width - eps)
    inside &= (mean[:, 1] > eps) & (mean[:, 1] < height - eps)
    if not inside.all():
        i = int(np.flatnonzero(~inside)[0])
        raise MeshError(
            f"mean point {i} at ({mean[i, 0]:g}, {mean[i, 1]:g}) is not strictly inside the "
            f"{width:g}x{height:g} frame; the border belongs to the fixed anchors"
        )
    # Coincident points would be dropped by Delaunay and never be drawn.
    pairs = sorted(cKDTree(mean).query_pairs(r=eps))
    if pairs:
        i, j = pairs[0]
        raise MeshError(
            f"mean points {i} and {j} coincide at ({mean[i, 0]:g}, {mean[i, 1]:g}); every "
            "point needs its own place in the mean shape to be a mesh vertex"
        )


def _inner_triangles(
    mean: np.ndarray, triangles: np.ndarray | None, hull_area: float, area_tol: float
) -> np.ndarray:
    """The triangles over the points, counter-clockwise: Delaunay's, or the user's checked."""
    if triangles is None:
        inner = Delaunay(mean).simplices.astype(np.int64)
        inner = inner[np.abs(screen_areas(mean, inner)) > area_tol]
        if len(inner) == 0:
            # Qhull still meshes points a hair off a line, but every triangle is flat.
            raise MeshError(
                "the mean shape's points are collinear or nearly so: no triangle over them "
                f"has more than {area_tol:g} px^2; cannot mesh"
            )
    else:
        inner = _check_user_triangles(mean, np.asarray(triangles), hull_area, area_tol)
    return _orient(mean, inner)


def _border_ring(
    mean: np.ndarray,
    inner: np.ndarray,
    anchors: np.ndarray,
    hull_area: float,
    size: tuple[float, float],
    area_tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The anchors and the ring of triangles between the points' hull and the border."""
    width, height = size
    # The ring uses the boundary vertices of the inner triangulation, which include
    # points lying on a hull edge, so ring and interior share every boundary edge.
    loop = _boundary_loop(inner, mean)
    ring = _delaunay_ring(mean, loop, anchors, area_tol)
    ring_area = width * height - hull_area
    verts = np.concatenate([mean, anchors], axis=0)
    if np.isclose(screen_areas(verts, ring).sum(), ring_area, rtol=1e-9, atol=area_tol):
        return anchors, ring
    # Delaunay did not keep every hull edge (an anchor sits inside the circle through
    # a hull edge, as happens when points come near the border): its triangles would
    # reach into the face. Build the ring sector by sector instead, with extra anchors
    # where rays from the hull's centre through the hull vertices meet the border.
    # Always valid for a convex hull.
    return _radial_ring(mean, loop, (width, height))


def _boundary_loop(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Boundary vertices of a triangulated convex region, counter-clockwise on screen."""
    nxt: dict[int, int] = {}
    # Boundary edges keep the direction they have in their (on-screen CCW) triangle,
    # which walks the outline counter-clockwise on screen as well.
    directed = {(int(t[i]), int(t[(i + 1) % 3])) for t in triangles for i in range(3)}
    for a, b in directed:
        if (b, a) not in directed:
            if a in nxt:
                raise MeshError(
                    f"point {a} touches the outline twice: the triangles are not a disk"
                )
            nxt[a] = b
    start = min(nxt)
    loop = [start]
    while nxt[loop[-1]] != start:
        loop.append(nxt[loop[-1]])
        if len(loop) > len(nxt):
            raise MeshError("the triangles' outline is not a single loop")
    if len(loop) != len(nxt):
        raise MeshError("the triangles' outline is not a single loop (a hole or two pieces)")
    return np.array(loop, dtype=np.int64)


def _delaunay_ring(
    mean: np.ndarray, loop: np.ndarray, anchors: np.ndarray, area_tol: float
) -> np.ndarray:
    """Delaunay of hull outline + anchors, minus the triangles inside the hull."""

    n = mean.shape[0]
    ring_pts = np.concatenate([mean[loop], anchors], axis=0)
    ring_index = np.concatenate([loop, n + np.arange(len(anchors))])
    ring = Delaunay(ring_pts).simplices
    ring = ring_index[ring[(ring >= len(loop)).any(axis=1)]]
    verts = np.concatenate([mean, anchors], axis=0)
    ring = ring[np.abs(screen_areas(verts, ring)) > area_tol]
    return _orient(verts, ring)


def _border_position(p: np.ndarray, width: float, height: float) -> np.ndarray:
    """Distance along the border, counter-clockwise on screen from the top-left corner."""
    x, y = p[:, 0], p[:, 1]
    eps = 1e-9 * max(width, height)
    return np.select(
        [x <= eps, y >= height - eps, x >= width - eps],
        [y, height + x, height + width + (height - y)],
        default=2 * height + width + (width - x),
    )


def _radial_ring(
    mean: np.ndarray, loop: np.ndarray, size: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Ring triangles sector by sector; anchors: corners, midpoints and ray ends."""
    width, height = size
    n = mean.shape[0]
    hull = mean[loop]
    centre = hull.mean(axis=0)  # strictly inside a convex polygon
    d = hull - centre
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, (width - centre[0]) / d[:, 0], np.inf)
        tx = np.where(d[:, 0] < 0, -centre[0] / d[:, 0], tx)
        ty = np.where(d[:, 1] > 0, (height - centre[1]) / d[:, 1], np.inf)
        ty = np.where(d[:, 1] < 0, -centre[1] / d[:, 1], ty)
    ends = centre + np.minimum(tx, ty)[:, None] * d
    # Snap the ray ends exactly onto the border line they hit.
    ends[:, 0] = np.where(tx <= ty, np.where(d[:, 0] > 0, width, 0.0), ends[:, 0])
    ends[:, 1] = np.where(ty <= tx, np.where(d[:, 1] > 0, height, 0.0), ends[:, 1])
    candidates = np.concatenate([border_anchors((width, height)), ends], axis=0)
    pos = _border_position(candidates, width, height)
    order = np.argsort(pos, kind="stable")
    keep = [order[0]]
    for i in order[1:]:
        if pos[i] - pos[keep[-1]] > 1e-9 * max(width, height):
            keep.append(i)
    if 2 * (width + height) - pos[keep[-1]] + pos[keep[0]] <= 1e-9 * max(width, height):
        keep.pop()
    anchors = candidates[keep]
    apos = pos[keep]
    end_anchor = np.array(
        [int(np.argmin(np.abs(apos - p))) for p in pos[len(candidates) - len(loop) :]]
    )
    verts = np.concatenate([mean, anchors], axis=0)
    a = len(anchors)
    triangles = []
    for i in range(len(loop)):
        j = (i + 1) % len(loop)
        # Border anchors from the ray end of hull vertex i to that of vertex j,
        # walking the border the same way as the hull (counter-clockwise on screen).
        chain = [end_anchor[i]]
        while chain[-1] != end_anchor[j]:
            chain.append((chain[-1] + 1) % a)
        # The sector (h_i, h_j, then the chain backwards) is convex: fan from h_i.
        fan = [loop[j]] + [n + c for c in reversed(chain)]
        for u, v in zip(fan[:-1], fan[1:], strict=True):
            triangles.append((int(loop[i]), u, v))
    tri = np.array(triangles, dtype=np.int64)
    # Drop only flat triangles: a sector's thin triangles (a point 1e-6 px off the
    # border) are still part of it, and dropping them would leave gaps in the ring.
    tri = tri[np.abs(screen_areas(verts, tri)) > 0]
    return anchors, _orient(verts, tri)


def _check_user_triangles(
    mean: np.ndarray, triangles: np.ndarray, hull_area: float, area_tol: float
) -> np.ndarray:
    n = mean.shape[0]
    if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
        raise MeshError(f"triangles have shape {triangles.shape}; expected (t, 3) point indices")
    tri = triangles.astype(np.int64)
    bad = np.flatnonzero(((tri < 0) | (tri >= n)).any(axis=1))
    if bad.size:
        raise MeshError(
            f"triangle(s) {_list(bad)} use point indices outside 0..{n - 1}; fix them or "
            "omit `triangles` for automatic triangulation"
        )
    areas = screen_areas(mean, tri)
    degenerate = np.flatnonzero(np.abs(areas) <= area_tol)
    if degenerate.size:
        raise MeshError(
            f"triangle(s) {_list(degenerate)} have no area on the mean shape (repeated or "
            "collinear points); fix them or omit `triangles` for automatic triangulation"
        )
    tri = _orient(mean, tri)
    # A directed edge used twice means two triangles on the same side of it: overlap.
    seen: dict[tuple[int, int], int] = {}
    for t, (a, b, c) in enumerate(tri):
        for e in ((a, b), (b, c), (c, a)):
            e = (int(e[0]), int(e[1]))
            if e in seen:
                raise MeshError(
                    f"triangles {seen[e]} and {t} overlap (both lie on the same side of edge "
                    f"{e[0]}-{e[1]}); fix them or omit `triangles` for automatic triangulation"
                )
            seen[e] = t
    total = float(np.abs(areas).sum())
    if not np.isclose(total, hull_area, rtol=1e-9, atol=area_tol):
        raise MeshError(
            f"the {len(tri)} triangles cover {total:.6g} px^2 of the mean shape but its convex "
            f"hull has {hull_area:.6g} px^2: they leave gaps or overlap; triangles must tile "
            "the hull of the points (omit `triangles` for automatic triangulation)"
        )
    # Equal area alone could hide a gap balanced by an overlap: every boundary edge
    # must also lie on the hull's outline.

    hull = ConvexHull(mean)
    eqs = hull.equations  # (h, 3): a x + b y + c = 0, <= 0 inside
    tol = 1e-9 * float(np.abs(mean).max() + 1.0)
    for a, b in _boundary_edges(tri):
        on_same_side = (np.abs(eqs[:, :2] @ mean[a] + eqs[:, 2]) <= tol) & (
            np.abs(eqs[:, :2] @ mean[b] + eqs[:, 2]) <= tol
        )
        if not on_same_side.any():
            raise MeshError(
                f"edge {a}-{b} borders only one triangle but lies inside the convex hull of "
                "the mean shape: the triangles leave a hole; fix them or omit `triangles`"
            )
    return tri


def _list(indices: np.ndarray, limit: int = 10) -> str:
    items = [str(int(i)) for i in indices[:limit]]
    more = f" and {len(indices) - limit} more" if len(indices) > limit else ""
    return ", ".join(items) + more


def triangle_problems(
    mesh: Mesh, shapes: Mapping[str, np.ndarray], kind: str = "base"
) -> list[str]:
    """Every triangle that is degenerate or flipped in any of the given shapes.

    A triangle is *flipped* when its on-screen orientation is reversed with
    respect to the mesh (it folds over its neighbours: texture would be mirrored)
    and *degenerate* when its area is (almost) zero.

    Parameters
    ----------
    mesh : Mesh
    shapes : mapping of label -> (n, 2) float
        e.g. ``dict(zip(baseset.labels, baseset.points))`` or ``{"12": pts}``.
    kind : str
        What the shapes are, used in the messages (``"base"``, ``"frame"``, ...).

    Returns
    -------
    list of str
        One line per problem, e.g. ``"base 'A': triangle 12 (points 3, 4, 17) is
        flipped"``; empty when every triangle is fine in every shape.
    """
    extent = np.ptp(mesh.anchors, axis=0)
    area_tol = 1e-9 * float(extent[0] * extent[1])
    problems = []
    for label, points in shapes.items():
        verts = mesh.vertices(points)
        areas = screen_areas(verts, mesh.triangles.astype(np.int64))
        for t in np.flatnonzero(areas <= area_tol):
            what = "degenerate (zero area)" if abs(areas[t]) <= area_tol else "flipped"
            corners = ", ".join(str(int(v)) for v in mesh.triangles[t])
            problems.append(f"{kind} {label!r}: triangle {int(t)} (vertices {corners}) is {what}")
    return problems
