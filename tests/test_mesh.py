"""Mesh: coverage of the frame, orientation, user triangles, triangle checks."""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.errors import MeshError
from lipgl.model.mesh import Mesh, border_anchors, build_mesh, screen_areas, triangle_problems
from lipgl.testing import N_LIPS, face_shapes, tiny_baseset

SIZE = (256, 256)


def _coverage(mesh: Mesh, points: np.ndarray, size, samples: np.ndarray) -> np.ndarray:
    """How many triangles contain each sample point (barycentric test)."""
    verts = mesh.vertices(points)
    a, b, c = (verts[mesh.triangles[:, i]] for i in range(3))
    count = np.zeros(len(samples), dtype=int)
    for t in range(len(a)):
        m = np.stack([b[t] - a[t], c[t] - a[t]], axis=1)
        lam = np.linalg.solve(m, (samples - a[t]).T).T
        inside = (lam >= -1e-12).all(axis=1) & (lam.sum(axis=1) <= 1 + 1e-12)
        count += inside
    return count


def test_anchors_on_border_counter_clockwise_on_screen():
    anchors = border_anchors((40, 30))
    assert len(anchors) == 8
    for corner in [(0, 0), (40, 0), (0, 30), (40, 30), (20, 0), (0, 15), (40, 15), (20, 30)]:
        assert any(np.allclose(a, corner) for a in anchors)
    on_border = (
        np.isclose(anchors[:, 0], 0)
        | np.isclose(anchors[:, 0], 40)
        | np.isclose(anchors[:, 1], 0)
        | np.isclose(anchors[:, 1], 30)
    )
    assert on_border.all()
    # Shoelace with y down: negative cross sum = counter-clockwise on screen.
    x, y = anchors[:, 0], anchors[:, 1]
    assert np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0


def test_mesh_tiles_the_whole_frame_without_overlap():
    shapes = face_shapes()
    mesh = build_mesh(shapes, SIZE)
    mean = shapes.mean(axis=0)
    verts = mesh.vertices(mean)
    areas = screen_areas(verts, mesh.triangles)
    assert (areas > 0).all()
    assert np.isclose(areas.sum(), 256 * 256)
    # every pixel centre lies in exactly one triangle (none on an edge by construction
    # of this random-free sample: offsets of a quarter pixel avoid shared edges)
    rng = np.random.default_rng(1)
    samples = rng.uniform(0, 256, size=(3000, 2))
    cover = _coverage(mesh, mean, SIZE, samples)
    assert (cover == 1).all()


@pytest.mark.parametrize("seed", range(12))
def test_random_point_sets_near_the_border_tile_the_frame(seed):
    # Points close to the border defeat the Delaunay ring (an anchor inside the
    # circle through a hull edge); the sector fallback must still tile the frame.
    rng = np.random.default_rng(seed)
    size = (int(rng.choice([256, 100, 333])), int(rng.choice([256, 80])))
    margin = [0.5, 2.0, 5.0, 20.0][seed % 4]
    pts = rng.uniform(margin, np.array(size) - margin, size=(int(rng.integers(3, 40)), 2))
    mesh = build_mesh(pts, size)
    verts = mesh.vertices(pts)
    on_border = (
        np.isclose(mesh.anchors[:, 0], 0)
        | np.isclose(mesh.anchors[:, 0], size[0])
        | np.isclose(mesh.anchors[:, 1], 0)
        | np.isclose(mesh.anchors[:, 1], size[1])
    )
    assert on_border.all() and len(mesh.anchors) >= 8
    assert (screen_areas(verts, mesh.triangles) > 0).all()
    samples = rng.uniform(0, 1, size=(1500, 2)) * np.array(size)
    assert (_coverage(mesh, pts, size, samples) == 1).all()
    assert set(np.unique(mesh.triangles)) == set(range(mesh.n_vertices))


def test_face_shapes_use_the_eight_standard_anchors():
    mesh = build_mesh(face_shapes(), SIZE)
    assert len(mesh.anchors) == 8


def test_pixel_centres_all_covered_small_frame():
    bs = tiny_baseset(6, (24, 20), n=24)
    mesh = build_mesh(bs.points, bs.size)
    yy, xx = np.mgrid[0:20, 0:24]
    centres = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1)
    assert (_coverage(mesh, bs.points.mean(0), bs.size, centres) >= 1).all()


def test_vertices_are_points_then_anchors():
    shapes = face_shapes()
    mesh = build_mesh(shapes, SIZE)
    assert mesh.n_points == 32 and mesh.triangles.dtype == np.int32
    v = mesh.vertices(shapes[2])
    assert v.shape == (32 + len(mesh.anchors), 2)
    assert np.array_equal(v[:32], shapes[2]) and np.array_equal(v[32:], mesh.anchors)
    assert set(np.unique(mesh.triangles)) == set(range(mesh.n_vertices))
    with pytest.raises(MeshError, match=r"\(32, 2\)"):
        mesh.vertices(shapes[2][:5])


def test_anchor_triangles_never_enter_the_face_hull():
    # Triangles with an anchor touch only hull points of the mean shape.
    from scipy.spatial import ConvexHull

    shapes = face_shapes()
    mesh = build_mesh(shapes, SIZE)
    hull = set(ConvexHull(shapes.mean(0)).vertices.tolist())
    with_anchor = mesh.triangles[(mesh.triangles >= 32).any(axis=1)]
    used = {int(v) for v in with_anchor.ravel() if v < 32}
    assert used <= hull


def test_single_shape_accepted():
    shape = face_shapes()[0]
    mesh = build_mesh(shape, SIZE)
    assert triangle_problems(mesh, {"A": shape}) == []


def test_user_triangles_are_honoured_and_oriented():
    shapes = face_shapes()
    mean = shapes.mean(0)
    auto = build_mesh(shapes, SIZE)
    inner = auto.triangles[(auto.triangles < 32).all(axis=1)].astype(np.int64)
    user = inner.copy()
    user[::2] = user[::2][:, [0, 2, 1]]  # mixed orientation on input
    mesh = build_mesh(shapes, SIZE, triangles=user)
    got = {tuple(sorted(t)) for t in mesh.triangles[: len(user)].tolist()}
    assert got == {tuple(sorted(t)) for t in user.tolist()}
    assert (screen_areas(mesh.vertices(mean), mesh.triangles) > 0).all()


def test_user_triangles_with_a_hole_refused():
    shapes = face_shapes()
    auto = build_mesh(shapes, SIZE)
    inner = auto.triangles[(auto.triangles < 32).all(axis=1)]
    with pytest.raises(MeshError, match=r"gaps or overlap.*omit `triangles`"):
        build_mesh(shapes, SIZE, triangles=inner[1:])


def test_user_triangles_overlapping_refused():
    shapes = face_shapes()
    auto = build_mesh(shapes, SIZE)
    inner = auto.triangles[(auto.triangles < 32).all(axis=1)]
    with pytest.raises(MeshError, match=r"triangles 0 and \d+ overlap"):
        build_mesh(shapes, SIZE, triangles=np.concatenate([inner, inner[:1]]))


def test_user_triangles_degenerate_or_out_of_range_named():
    shapes = face_shapes()
    with pytest.raises(MeshError, match=r"triangle\(s\) 1 use point indices outside 0..31"):
        build_mesh(shapes, SIZE, triangles=[[0, 1, 2], [0, 1, 40]])
    with pytest.raises(MeshError, match=r"triangle\(s\) 0 have no area"):
        build_mesh(shapes, SIZE, triangles=[[0, 0, 2]])


def test_points_on_the_border_refused():
    shapes = face_shapes()
    shapes[:, 25] = (0.0, 100.0)
    with pytest.raises(MeshError, match=r"mean point 25 .* not strictly inside"):
        build_mesh(shapes, SIZE)


def test_coincident_mean_points_refused():
    shapes = face_shapes()
    shapes[:, 26] = shapes[:, 25]
    with pytest.raises(MeshError, match=r"mean points 25 and 26 coincide"):
        build_mesh(shapes, SIZE)


def test_collinear_points_refused():
    line = np.stack([np.linspace(10, 100, 5), np.linspace(10, 100, 5)], axis=1)
    with pytest.raises(MeshError, match=r"collinear"):
        build_mesh(line, SIZE)


def test_triangle_problems_finds_flipped_and_degenerate():
    shapes = face_shapes()
    mesh = build_mesh(shapes, SIZE)
    bases = dict(zip("AIUEON", shapes, strict=True))
    assert triangle_problems(mesh, bases) == []
    # Pull the bottom-middle outer-lip point far up through the mouth: triangles fold.
    bad = shapes[0].copy()
    bad[3] = (128.0, 120.0)
    problems = triangle_problems(mesh, {**bases, "X": bad})
    assert problems and all(p.startswith("base 'X': triangle ") for p in problems)
    assert any("flipped" in p for p in problems)
    flat = shapes[1].copy()
    tri = mesh.triangles[(mesh.triangles < N_LIPS).all(axis=1)][0]
    flat[tri[2]] = (flat[tri[0]] + flat[tri[1]]) / 2  # collapse one triangle onto an edge
    problems = triangle_problems(mesh, {"7": flat}, kind="frame")
    t = int(np.flatnonzero((mesh.triangles == tri).all(axis=1))[0])
    assert (
        f"frame '7': triangle {t} (vertices {tri[0]}, {tri[1]}, {tri[2]}) is degenerate"
        in "\n".join(problems)
    )
