"""Golden-image scenes for the renderer, and the script that regenerates them.

The scenes are built here from deterministic synthetic data (no demo assets, no
lipgl.model.mesh triangulation), so the goldens change only when the renderer does:

- a radial "mouth" mesh made by hand: a mouth centre, an inner lip ring, an outer
  lip ring and a face ring of 8 points each (n = 25), and 8 border anchors
  (corners and edge midpoints); 56 triangles, as in the paper's Figure 4;
- four base images (vowels A, I, U and closed mouth N) drawn procedurally: skin
  with a fine checker and a smooth gradient, red lips with stripes, a dark mouth
  interior with a tooth band; each base has its own tint so blends are visible.

Regenerate on purpose (after a deliberate change of the renderer's output) with

    .venv/bin/python tests/make_golden.py

then LOOK at tests/golden/*.png and say in the commit message why they changed.
tests/test_render.py::test_golden compares against them.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
FRAME = 96  # square base images, FRAME x FRAME
CENTRE = np.array([48.0, 48.0])
RING = 8  # points per ring, at angles 0, 45, ..., 315 degrees (y down)
ANGLES = 2.0 * np.pi * np.arange(RING) / RING
LABELS = ("A", "I", "U", "N")
# (inner half-width, inner half-height) of the mouth opening per base, pixels
MOUTHS = {"A": (15.0, 12.0), "I": (20.0, 3.0), "U": (9.0, 7.0), "N": (18.0, 1.0)}
LIP = 6.0  # lip thickness: outer ring = inner ring + LIP
FACE_RADIUS = 36.0


@dataclass(frozen=True)
class SimpleMesh:
    """The Mesh contract of lipgl.model.mesh: the n points first, then fixed anchors."""

    triangles: np.ndarray  # (t, 3) int32
    anchors: np.ndarray  # (a, 2) float64
    n_points: int

    def vertices(self, points: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(points, dtype=np.float64), self.anchors])


@dataclass(frozen=True)
class SimpleBaseSet:
    """What Renderer reads from a BaseSet: images, points, labels."""

    images: np.ndarray  # (m, H, W, 3) uint8
    points: np.ndarray  # (m, n, 2) float64
    labels: tuple[str, ...]
    triangles: np.ndarray | None = None


def ring(rx: float, ry: float, centre: np.ndarray = CENTRE) -> np.ndarray:
    """8 points on an ellipse, (8, 2)."""
    return np.stack([centre[0] + rx * np.cos(ANGLES), centre[1] + ry * np.sin(ANGLES)], axis=1)


def mouth_points(rx: float, ry: float, centre: np.ndarray = CENTRE) -> np.ndarray:
    """The 25 points of a mouth: centre, inner ring, outer ring, fixed face ring."""
    return np.concatenate(
        [
            centre[None, :],
            ring(rx, ry, centre),
            ring(rx + LIP, ry + LIP, centre),
            ring(FACE_RADIUS, FACE_RADIUS),
        ]
    )


def border_anchors() -> np.ndarray:
    """8 anchors on the frame border at the same angles as the rings, (8, 2)."""
    f = float(FRAME)
    # angle 0 = right edge midpoint, 45 = bottom-right corner (y down), ...
    return np.array(
        [[f, f / 2], [f, f], [f / 2, f], [0, f], [0, f / 2], [0, 0], [f / 2, 0], [f, 0]]
    )


def radial_mesh() -> SimpleMesh:
    """Fan around the centre, then quads between consecutive rings split in two."""
    tris = []
    for k in range(RING):
        k1 = (k + 1) % RING
        tris.append((0, 1 + k, 1 + k1))
    # ring r occupies vertices 1 + 8 r .. 8 + 8 r; ring 3 is the anchors (25 ..)
    for r in range(3):
        a0, b0 = 1 + RING * r, 1 + RING * (r + 1)
        for k in range(RING):
            k1 = (k + 1) % RING
            tris.append((a0 + k, b0 + k, b0 + k1))
            tris.append((a0 + k, b0 + k1, a0 + k1))
    return SimpleMesh(np.array(tris, dtype=np.int32), border_anchors(), 1 + 3 * RING)


def inside_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of points ``xy`` (..., 2) against a closed polygon (k, 2)."""
    x, y = xy[..., 0], xy[..., 1]
    inside = np.zeros(x.shape, dtype=bool)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (x < xc)
    return inside


def base_image(label: str, index: int) -> np.ndarray:
    """A procedural face crop for one base, (FRAME, FRAME, 3) uint8, values in [16, 239]."""
    rows, cols = np.mgrid[0:FRAME, 0:FRAME].astype(np.float64)
    xy = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    checker = ((rows // 2 + cols // 2) % 2) * 2.0 - 1.0  # fine 2-pixel checker
    skin = np.stack([200 + 0.2 * cols, 160 + 0.15 * rows, 130 + 0 * rows], axis=-1)
    img = skin + 10.0 * checker[..., None]
    img += np.array([12.0, -8.0, 4.0]) * (index - 1.5)  # per-base tint
    rx, ry = MOUTHS[label]
    pts = mouth_points(rx, ry)
    inner, outer = pts[1:9], pts[9:17]
    in_outer = inside_polygon(xy, outer)
    in_inner = inside_polygon(xy, inner)
    lips = in_outer & ~in_inner
    stripes = np.sin(cols * 1.3 + rows * 0.4 + index)[..., None]
    img[lips] = (np.array([190.0, 60.0, 70.0]) + 20.0 * stripes[lips]).reshape(-1, 3)
    mouth = np.array([60.0, 25.0, 35.0]) + 8.0 * checker[..., None]
    teeth = in_inner & (np.abs(rows + 0.5 - (CENTRE[1] - ry * 0.5)) < max(ry * 0.35, 0.5))
    img[in_inner] = mouth[in_inner]
    img[teeth] = np.array([225.0, 220.0, 205.0])
    return np.clip(np.rint(img), 16, 239).astype(np.uint8)


def golden_baseset() -> SimpleBaseSet:
    images = np.stack([base_image(lab, j) for j, lab in enumerate(LABELS)])
    points = np.stack([mouth_points(*MOUTHS[lab]) for lab in LABELS])
    return SimpleBaseSet(images, points, LABELS)


def golden_scenes() -> dict[str, dict]:
    """name -> dict(points (n, 2), weights (m,), size (W, H) or None)."""
    bs = golden_baseset()
    pts = bs.points
    wide_open = mouth_points(22.0, 18.0, CENTRE + np.array([2.0, 3.0]))
    wide_open[9:17] += np.array([[1.5, -1.0]])  # asymmetric outer lips, strongly deformed
    return {
        "identity_A": {"points": pts[0], "weights": [1.0, 0.0, 0.0, 0.0], "size": None},
        "blend_A_I": {
            "points": 0.5 * (pts[0] + pts[1]),
            "weights": [0.5, 0.5, 0.0, 0.0],
            "size": None,
        },
        "deformed_mouth": {"points": wide_open, "weights": [0.6, 0.0, 0.3, 0.1], "size": None},
        "resized_160x120": {
            "points": (pts[0] + pts[2] + pts[3]) / 3.0
            + np.array([1.5, -2.0]) * (np.arange(25)[:, None] % 3 == 0),
            "weights": [0.25, 0.25, 0.25, 0.25],
            "size": (160, 120),
        },
    }


def render_scene(scene: dict, backend: str | None = None) -> np.ndarray:
    from lipgl.gl.renderer import Renderer

    with Renderer(golden_baseset(), size=scene["size"], backend=backend, mesh=radial_mesh()) as r:
        return r.render(scene["points"], np.asarray(scene["weights"], dtype=np.float64))


def main() -> int:
    from PIL import Image

    from lipgl._io import atomic_write

    GOLDEN_DIR.mkdir(exist_ok=True)
    for name, scene in golden_scenes().items():
        frame = render_scene(scene)
        path = GOLDEN_DIR / f"{name}.png"
        picture = Image.fromarray(frame)
        # never leave a half-written golden
        atomic_write(path, lambda tmp, picture=picture: picture.save(tmp, format="PNG"))
        print(f"wrote {path} {frame.shape}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
