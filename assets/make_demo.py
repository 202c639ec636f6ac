"""Make lipgl's embedded demo data: two drawn faces and a "konnichiwa" track.

Run ``python assets/make_demo.py [OUTDIR]`` (default: ``assets/demo`` beside this
script). Only numpy, Pillow and lipgl's :class:`~lipgl.model.track.Track` (the one
writer of the track format) are used, and the output is deterministic: the same
versions give byte-identical files, other Pillow versions differ by a grey level
or two where edges are anti-aliased.

What is made (see ``assets/demo/README.md``):

* ``face_a/``: a drawn face, six base images A I U E O N (Japanese vowels and the
  closed mouth N), 512x512, with 32 feature points (the paper's experiment A);
* ``face_b/``: a visibly different face with its own six bases and 52 points
  (experiment B's count);
* ``konnichiwa.track.json``: ko-n-ni-chi-wa (visemes O N I I A, with a closed
  mouth before and after), 25 fps, 50 frames, giving only 10 of face A's 32
  points per frame, like the paper's sample sequence;
* ``konnichiwa.truth.json`` and ``konnichiwa_truth/NNNN.png``: the full 32-point
  shapes and the frames of face A for every track frame, drawn by the same code.

The mouth is parametric. Five numbers describe it (see :data:`PARAMS`), and
every feature point is an affine function of them, the jaw and chin points
included. Six bases with affinely independent parameters span the whole
parameter space, so every in-between mouth's points are an affine combination of
the bases' points: fitting the shape model to the 10 tracked points is exact
(up to the tracked points' rounding to 1/100 px). The drawn lips, teeth and chin
follow the points: the lip outlines are splines through them.
"""

from __future__ import annotations

import functools
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

from lipgl._io import atomic_write, atomic_write_text
from lipgl.model.track import Track

# what tests/test_demo_assets.py reads from this script (it also runs main)
__all__ = [
    "FACE_A",
    "FACE_B",
    "KEYS",
    "draw",
    "main",
    "points_a",
    "points_b",
    "track_params",
    "write_face",
    "write_track",
]

SIZE = 512  # output images are SIZE x SIZE
SS = 2  # supersampling factor: draw at SS * SIZE, then downsample (smooth edges)
LABELS = ("A", "I", "U", "E", "O", "N")
FPS = 25

# The mouth parameters, all in output pixels except ``round`` (0..1):
#   jaw    how far the jaw (lower lip, chin) drops
#   up     how far the upper lip's middle rises (shows the upper teeth)
#   width  change of the mouth's half-width
#   round  rounding / protrusion: narrower, thicker lips and a rounder opening
#   smile  how far the mouth corners rise
PARAMS = ("jaw", "up", "width", "round", "smile")

# Output points are rounded so the JSON files are short and stable.
POINT_DECIMALS = 4
TRACK_DECIMALS = 2


# ----------------------------------------------------------------------------------
# Small drawing toolkit: float RGB canvases at SS x resolution, masks from Pillow.
# ----------------------------------------------------------------------------------


def catmull_rom(points: np.ndarray, closed: bool = False, steps: int = 10) -> np.ndarray:
    """Dense polyline through ``points`` (k, 2) (uniform Catmull-Rom spline).

    The spline is linear in the control points, so a mouth whose points are an
    affine combination of others is drawn as the same combination of outlines.
    """
    p = np.asarray(points, dtype=np.float64)
    if closed:
        ext = np.vstack([p[-1:], p, p[:2]])
        segs = len(p)
    else:
        ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
        segs = len(p) - 1
    t = np.linspace(0.0, 1.0, steps, endpoint=False)[:, None]
    out = []
    for i in range(segs):
        p0, p1, p2, p3 = ext[i], ext[i + 1], ext[i + 2], ext[i + 3]
        out.append(
            0.5
            * (
                2 * p1
                + (-p0 + p2) * t
                + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
            )
        )
    if not closed:
        out.append(p[-1:])
    return np.vstack(out)


@functools.lru_cache(maxsize=8)
def region(x0: int, y0: int, w: int, h: int) -> Region:
    """A shared :class:`Region` (its coordinate grids are made once)."""
    return Region(x0, y0, w, h)


class Region:
    """A window of the picture, drawn at SS x resolution (output px, x right, y down).

    Drawing only the part of a frame that changes (the lower face) keeps the
    script fast; masks, coordinate grids and canvases are all (h*SS, w*SS).
    """

    def __init__(self, x0: int, y0: int, w: int, h: int) -> None:
        self.x0, self.y0, self.w, self.h = x0, y0, w, h
        yy, xx = np.mgrid[0 : h * SS, 0 : w * SS].astype(np.float32)
        # Pixel-centre coordinates in output pixels.
        self.xx = x0 + (xx + 0.5) / SS
        self.yy = y0 + (yy + 0.5) / SS

    @property
    def slices(self) -> tuple[slice, slice]:
        """Where this region lies in a full SS x canvas."""
        return (
            slice(self.y0 * SS, (self.y0 + self.h) * SS),
            slice(self.x0 * SS, (self.x0 + self.w) * SS),
        )

    def empty(self, colour=(0, 0, 0)) -> np.ndarray:
        out = np.empty((self.h * SS, self.w * SS, 3), np.float32)
        out[:] = colour
        return out

    def _image(self) -> tuple[Image.Image, ImageDraw.ImageDraw]:
        img = Image.new("L", (self.w * SS, self.h * SS), 0)
        return img, ImageDraw.Draw(img)

    def _xy(self, poly: np.ndarray) -> list[tuple[float, float]]:
        return [(float(x - self.x0) * SS, float(y - self.y0) * SS) for x, y in poly]

    def polygon(self, *polys: np.ndarray, blur: float = 0.0) -> np.ndarray:
        """Coverage mask in 0..1 of the union of polygons (k, 2)."""
        img, draw = self._image()
        for poly in polys:
            if len(poly) >= 3:
                draw.polygon(self._xy(poly), fill=255)
        return _finish(img, blur)

    def lines(self, poly: np.ndarray, width: float, blur: float = 0.0) -> np.ndarray:
        img, draw = self._image()
        draw.line(self._xy(poly), fill=255, width=max(1, round(width * SS)), joint="curve")
        return _finish(img, blur)

    def ellipse(self, cx: float, cy: float, rx: float, ry: float, blur: float = 0.0) -> np.ndarray:
        img, draw = self._image()
        (x0, y0), (x1, y1) = self._xy([(cx - rx, cy - ry), (cx + rx, cy + ry)])
        draw.ellipse([x0, y0, x1, y1], fill=255)
        return _finish(img, blur)

    def soft(self, mask: np.ndarray, radius: float) -> np.ndarray:
        """Gaussian-blurred copy of a float mask (radius in output px)."""
        img = Image.fromarray(np.clip(mask * 255.0 + 0.5, 0, 255).astype(np.uint8))
        return _finish(img, radius)

    def radial(self, cx: float, cy: float, rx: float, ry: float) -> np.ndarray:
        """Squared normalised distance from (cx, cy): 1 on the ellipse of radii rx, ry."""
        return ((self.xx - cx) / rx) ** 2 + ((self.yy - cy) / ry) ** 2


def _finish(img: Image.Image, blur: float) -> np.ndarray:
    if blur > 0:
        img = img.filter(ImageFilter.GaussianBlur(blur * SS))
    return np.asarray(img, dtype=np.float32) / 255.0


def paint(canvas: np.ndarray, colour, alpha: np.ndarray) -> None:
    """In place: canvas = canvas * (1 - alpha) + colour * alpha.

    ``colour`` is an RGB triple (0..255) or an (h, w, 3) array.
    """
    a = alpha[..., None]
    canvas *= 1.0 - a
    canvas += np.asarray(colour, dtype=np.float32) * a


def shade(canvas: np.ndarray, factor: np.ndarray) -> None:
    """In place: multiply the canvas by a per-pixel factor (h, w)."""
    canvas *= factor[..., None]


def downsample(canvas: np.ndarray) -> np.ndarray:
    """(SS*SIZE, SS*SIZE, 3) float canvas -> (SIZE, SIZE, 3) uint8, SS x SS box filter."""
    acc = np.zeros((SIZE, SIZE, 3), np.float32)
    for dy in range(SS):
        for dx in range(SS):
            acc += canvas[dy::SS, dx::SS]
    return np.clip(acc / (SS * SS) + 0.5, 0, 255).astype(np.uint8)


def mix(c1, c2, t: float) -> tuple[float, float, float]:
    return tuple(float(a) * (1 - t) + float(b) * t for a, b in zip(c1, c2, strict=True))


# ----------------------------------------------------------------------------------
# The faces
# ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Face:
    """Everything that makes one drawn person (output pixels, RGB 0..255)."""

    name: str
    background: tuple  # backdrop colour
    skin: tuple
    hair: tuple
    hair_style: str  # "bob" or "short"
    lips: tuple  # (upper lip, lower lip)
    iris: tuple
    shirt: tuple
    outline_half: tuple  # right half of the face outline, top centre -> chin centre
    eye_y: float
    eye_dx: float  # half the distance between the eye centres
    eye_w: float  # half-width of an eye
    brow_thick: float
    nose_y: float  # nose tip
    mouth: tuple  # (cx, cy) of the closed mouth line
    mouth_w: float  # half-width of the neutral mouth
    lip_up: float  # upper lip thickness
    lip_low: float  # lower lip thickness
    neck: tuple  # (half-width at the top, y where the shirt starts)
    visemes: dict  # label -> (jaw, up, width, round, smile)


FACE_A = Face(
    name="aiko",
    background=(176, 192, 212),
    skin=(238, 200, 176),
    hair=(46, 31, 30),
    hair_style="bob",
    lips=((184, 76, 88), (204, 96, 106)),
    iris=(92, 58, 40),
    shirt=(70, 96, 140),
    outline_half=(
        (256, 92),
        (318, 100),
        (366, 138),
        (388, 196),
        (390, 258),
        (381, 314),
        (362, 366),
        (333, 408),
        (296, 436),
        (256, 446),
    ),
    eye_y=238,
    eye_dx=58,
    eye_w=26,
    brow_thick=7,
    nose_y=310,
    mouth=(256, 364),
    mouth_w=48,
    lip_up=11,
    lip_low=13,
    neck=(58, 478),
    visemes={
        "A": (34.0, 6.0, 6.0, 0.0, 1.0),
        "I": (8.0, 5.0, 15.0, 0.0, 3.0),
        "U": (8.0, 2.0, -10.0, 0.9, -1.0),
        "E": (18.0, 6.0, 11.0, 0.1, 2.0),
        "O": (25.0, 4.0, -8.0, 0.75, -1.0),
        "N": (0.0, 0.0, 0.0, 0.0, 0.0),
    },
)

FACE_B = Face(
    name="bunta",
    background=(222, 208, 184),
    skin=(196, 144, 108),
    hair=(122, 64, 34),
    hair_style="short",
    lips=((140, 70, 70), (158, 76, 78)),
    iris=(64, 108, 126),
    shirt=(120, 52, 52),
    outline_half=(
        (256, 104),
        (326, 108),
        (378, 146),
        (398, 208),
        (400, 272),
        (394, 330),
        (378, 378),
        (348, 418),
        (304, 442),
        (256, 452),
    ),
    eye_y=242,
    eye_dx=64,
    eye_w=24,
    brow_thick=10,
    nose_y=318,
    mouth=(256, 376),
    mouth_w=54,
    lip_up=8,
    lip_low=11,
    neck=(82, 482),
    visemes={
        "A": (30.0, 5.0, 5.0, 0.0, 0.0),
        "I": (7.0, 4.0, 13.0, 0.0, 2.0),
        "U": (7.0, 1.5, -15.0, 1.0, -1.0),
        "E": (16.0, 5.0, 10.0, 0.1, 1.5),
        "O": (22.0, 3.0, -10.0, 0.7, -1.0),
        "N": (0.0, 0.0, 0.0, 0.0, 0.0),
    },
)


# ----------------------------------------------------------------------------------
# Geometry: every point is an affine function of the mouth parameters.
# ----------------------------------------------------------------------------------

T_OUTER = np.array([-0.62, -0.28, 0.0, 0.28, 0.62])  # along the half-width
BOW = np.array([0.78, 1.0, 0.84, 1.0, 0.78])  # upper lip: Cupid's bow
BELLY = np.array([0.64, 0.93, 1.0, 0.93, 0.64])  # lower lip's fullness
T_INNER = np.array([-0.5, 0.0, 0.5])


def _ellip(t: np.ndarray) -> np.ndarray:
    return np.sqrt(1.0 - t**2)


@dataclass(frozen=True)
class Mouth:
    """Lip contours (output px) of one mouth; all affine in the parameters."""

    outer: np.ndarray  # (12, 2): corner L, 5 upper L->R, corner R, 5 lower R->L
    inner: np.ndarray  # (8, 2): corner L, 3 upper L->R, corner R, 3 lower R->L
    jaw: float  # the jaw drop, for the tongue's size


def mouth_shape(face: Face, params) -> Mouth:
    """Lip contours of ``face`` for ``params`` = (jaw, up, width, round, smile).

    Every coordinate is a constant plus a sum of parameter times constant (the
    square roots and squares are of the fixed positions ``T_OUTER``/``T_INNER``).
    """
    jaw, up, width, rnd, smile = (float(v) for v in params)
    cx, cy = face.mouth
    hw = face.mouth_w + width - 14.0 * rnd  # half-width at the corners
    corner_dy = 0.12 * jaw - smile  # the corners drop a little with the jaw
    spread = hw + 6.0 * rnd  # rounding pushes the middle out: a rounder outline
    ox = cx + T_OUTER * spread
    upper_y = cy - (face.lip_up + 4.0 * rnd) * BOW - up * (1 - T_OUTER**2) + corner_dy * T_OUTER**2
    lower_y = (
        cy + jaw * _ellip(T_OUTER) + (face.lip_low + 5.0 * rnd) * BELLY + corner_dy * T_OUTER**2
    )
    corner_y = cy + corner_dy
    outer = np.vstack(
        [
            [[cx - hw, corner_y]],
            np.column_stack([ox, upper_y]),
            [[cx + hw, corner_y]],
            np.column_stack([ox, lower_y])[::-1],
        ]
    )
    hw_in = hw - 8.0 - 8.0 * rnd  # rounding narrows the opening more than the lips
    ix = cx + T_INNER * hw_in
    in_up = cy - up * _ellip(T_INNER) + corner_dy * T_INNER**2
    in_low = cy + 0.92 * jaw * _ellip(T_INNER) + corner_dy * T_INNER**2
    inner = np.vstack(
        [
            [[cx - hw_in, corner_y]],
            np.column_stack([ix, in_up]),
            [[cx + hw_in, corner_y]],
            np.column_stack([ix, in_low])[::-1],
        ]
    )
    return Mouth(outer=outer, inner=inner, jaw=jaw)


def outline_controls(face: Face, jaw: float) -> np.ndarray:
    """Closed face outline's control points (k, 2), clockwise from the top centre.

    The jaw turns about a hinge near the ears: points below the hinge drop by
    ``jaw`` times a weight that grows towards the chin (1 at the chin), so the
    outline is affine in ``jaw``.
    """
    right = np.asarray(face.outline_half, dtype=np.float64)
    left = right[-2:0:-1] * [-1, 1] + [2 * right[0, 0], 0]
    ctrl = np.vstack([right, left])
    hinge, chin = face.eye_y + 20.0, right[-1, 1]
    weight = np.clip((ctrl[:, 1] - hinge) / (chin - hinge), 0.0, 1.0) ** 1.6
    ctrl = ctrl.copy()
    ctrl[:, 1] += jaw * weight
    return ctrl


def eye_contour(face: Face, side: int) -> tuple[np.ndarray, np.ndarray]:
    """Upper and lower lid curves of one eye, inner corner -> outer corner.

    ``side`` is -1 for the eye on the image's left, +1 for the right one.
    """
    ex, ey, w = face.mouth[0] + side * face.eye_dx, face.eye_y, face.eye_w
    inner = (ex - side * w, ey + 1.5)
    outer = (ex + side * w, ey - 1.5)
    upper = catmull_rom(
        np.array(
            [
                inner,
                (ex - side * 0.45 * w, ey - 0.46 * w),
                (ex + side * 0.25 * w, ey - 0.52 * w),
                outer,
            ]
        ),
        steps=12,
    )
    lower = catmull_rom(
        np.array(
            [
                inner,
                (ex - side * 0.2 * w, ey + 0.36 * w),
                (ex + side * 0.5 * w, ey + 0.28 * w),
                outer,
            ]
        ),
        steps=12,
    )
    return upper, lower


def points_a(params) -> np.ndarray:
    """Face A's 32 feature points (32, 2) for mouth parameters ``params``."""
    face = FACE_A
    m = mouth_shape(face, params)
    ctrl = outline_controls(face, params[0])
    cx = face.mouth[0]
    eyes = []
    for side in (-1, 1):
        ex = cx + side * face.eye_dx
        outer = (ex + side * face.eye_w, face.eye_y - 1.5)
        inner = (ex - side * face.eye_w, face.eye_y + 1.5)
        eyes += [outer, inner] if side < 0 else [inner, outer]
    # The nose tip and two points low on the neck hold the middle and the bottom of
    # the picture still while the jaw moves (the neck does not move in the bases).
    nw, shirt_y = face.neck
    nose_neck = [
        (cx, face.nose_y),
        (cx - nw + 6.0, shirt_y - 10.0),
        (cx + nw - 6.0, shirt_y - 10.0),
    ]
    # Outline controls: 0 top, 1..8 right side, 9 chin, 10..17 left side (mirrors
    # of 8..1). Jaw points: left mid (mouth height), left low, chin, right low, right mid.
    jaw = [ctrl[12], ctrl[10], ctrl[9], ctrl[8], ctrl[6]]
    return np.vstack([m.outer, m.inner, np.array(eyes), np.array(nose_neck), np.array(jaw)])


NAMES_A = (
    [f"lip_outer_{i}" for i in range(12)]
    + [f"lip_inner_{i}" for i in range(8)]
    + ["eye_left_outer", "eye_left_inner", "eye_right_inner", "eye_right_outer"]
    + ["nose_tip", "neck_left", "neck_right"]
    + ["jaw_left_mid", "jaw_left_low", "chin", "jaw_right_low", "jaw_right_mid"]
)


def points_b(params) -> np.ndarray:
    """Face B's 52 feature points (52, 2) for mouth parameters ``params``."""
    face = FACE_B
    m = mouth_shape(face, params)
    ctrl = outline_controls(face, params[0])
    cx = face.mouth[0]
    # Jaw line: the outline's control points from the left cheek (14) under the
    # chin (9) to the right cheek (4), so they drop with the jaw like face A's.
    jawline = ctrl[4:15][::-1]
    brows = []
    for side in (-1, 1):
        ex = cx + side * face.eye_dx
        row = [
            (ex - side * 30.0, face.eye_y - 30.0),
            (ex + side * 2.0, face.eye_y - 40.0),
            (ex + side * 30.0, face.eye_y - 33.0),
        ]
        brows += row if side > 0 else row[::-1]
    eyes = []
    for side in (-1, 1):
        upper, lower = eye_contour(face, side)
        pts = [upper[0], upper[len(upper) // 2], upper[-1], lower[len(lower) // 2]]
        eyes += pts
    ny = face.nose_y
    nose = [
        (cx, face.eye_y - 4.0),
        (cx, (face.eye_y + ny) / 2),
        (cx, ny),
        (cx - 14.0, ny + 6.0),
        (cx + 14.0, ny + 6.0),
    ]
    nw, shirt_y = face.neck
    neck = [(cx - nw + 6.0, shirt_y - 10.0), (cx + nw - 6.0, shirt_y - 10.0)]
    return np.vstack(
        [m.outer, m.inner, jawline, np.array(brows), np.array(eyes), np.array(nose), np.array(neck)]
    )


NAMES_B = (
    [f"lip_outer_{i}" for i in range(12)]
    + [f"lip_inner_{i}" for i in range(8)]
    + [f"jaw_{i}" for i in range(11)]
    + [f"brow_left_{i}" for i in range(3)]
    + [f"brow_right_{i}" for i in range(3)]
    + [f"eye_left_{n}" for n in ("inner", "top", "outer", "bottom")]
    + [f"eye_right_{n}" for n in ("inner", "top", "outer", "bottom")]
    + ["nose_bridge_top", "nose_bridge_mid", "nose_tip", "nostril_left", "nostril_right"]
    + ["neck_left", "neck_right"]
)


# ----------------------------------------------------------------------------------
# Drawing
# ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Layers:
    """The parts of a face that do not move with the mouth, drawn once."""

    under: np.ndarray  # (h, w, 3) background, hair behind the head, ears, neck, shirt
    neck: np.ndarray  # (h, w) neck mask, where the chin casts its shadow
    skin: np.ndarray  # (h, w, 3) skin with eyes, brows, nose, shading (masked per frame)
    over: np.ndarray  # (h, w, 3) premultiplied hair in front of the face
    over_alpha: np.ndarray  # (h, w)


def _hair_shapes(face: Face) -> tuple[np.ndarray, np.ndarray]:
    """(behind the head, in front of the face) hair polygons, output px."""
    if face.hair_style == "bob":
        back = catmull_rom(
            np.array(
                [
                    (256, 40),
                    (350, 56),
                    (414, 120),
                    (436, 220),
                    (434, 330),
                    (428, 404),
                    (380, 418),
                    (256, 410),
                    (132, 418),
                    (84, 404),
                    (78, 330),
                    (76, 220),
                    (98, 120),
                    (162, 56),
                ]
            ),
            closed=True,
        )
        front = catmull_rom(
            np.array(
                [
                    (106, 330),
                    (98, 220),
                    (118, 128),
                    (180, 70),
                    (256, 54),
                    (334, 68),
                    (396, 124),
                    (416, 220),
                    (408, 330),
                    (390, 322),
                    (380, 236),
                    (368, 178),
                    (336, 170),
                    (306, 160),
                    (276, 172),
                    (246, 162),
                    (214, 172),
                    (182, 162),
                    (150, 176),
                    (134, 236),
                    (122, 322),
                ]
            ),
            closed=True,
        )
    else:
        back = catmull_rom(
            np.array(
                [
                    (256, 62),
                    (340, 72),
                    (396, 120),
                    (412, 188),
                    (404, 236),
                    (256, 280),
                    (108, 236),
                    (100, 188),
                    (116, 120),
                    (172, 72),
                ]
            ),
            closed=True,
        )
        front = catmull_rom(
            np.array(
                [
                    (112, 262),
                    (110, 180),
                    (140, 116),
                    (206, 80),
                    (300, 76),
                    (372, 104),
                    (404, 164),
                    (402, 262),
                    (390, 262),
                    (384, 200),
                    (360, 152),
                    (316, 136),
                    (270, 146),
                    (226, 136),
                    (192, 128),
                    (160, 152),
                    (138, 200),
                    (124, 262),
                ]
            ),
            closed=True,
        )
    return back, front


def _hair_colour(face: Face, r: Region, mask: np.ndarray, top: float) -> np.ndarray:
    """Hair colour field with a soft sheen band near the crown and fine strands."""
    col = r.empty(face.hair)
    shade(col, np.clip(1.05 - 0.25 * np.clip((r.yy - top) / 300.0, 0, 1), 0, 2))
    ring = np.abs(np.sqrt(r.radial(256, top + 170, 140, 150)) - 0.82)
    sheen = np.clip(1.0 - ring / 0.1, 0, 1) * np.clip((top + 160 - r.yy) / 60.0, 0, 1)
    paint(col, mix(face.hair, (255, 240, 225), 0.45), 0.5 * r.soft(sheen, 6.0))
    # Strands flow from the crown down and outwards, like combed hair.
    rng = np.random.default_rng(7 if face.hair_style == "bob" else 11)
    strands = np.zeros_like(mask)
    for _ in range(14):
        side = rng.choice([-1.0, 1.0])
        u = rng.uniform(4, 70)
        length = rng.uniform(0.7, 1.0)
        curve = catmull_rom(
            np.array(
                [
                    (256 + side * u * 0.4, top + 8),
                    (256 + side * (u * 1.5 + 20), top + 60 * length),
                    (256 + side * (u * 2.0 + 60), top + 130 * length),
                ]
            )
        )
        strands = np.maximum(strands, r.lines(curve, 1.0, blur=0.5))
    paint(col, mix(face.hair, (255, 255, 255), 0.3), 0.22 * strands * mask)
    return col


def build_layers(face: Face) -> Layers:
    """Draw the parts of ``face`` that never move, on the full canvas."""
    r = Region(0, 0, SIZE, SIZE)
    cx = face.mouth[0]
    # A plain backdrop (flat, which also keeps the PNGs small).
    under = r.empty(face.background)

    back, front = _hair_shapes(face)
    hair_top = float(back[:, 1].min())
    back_mask = r.polygon(back, blur=0.8)
    hair_col = _hair_colour(face, r, np.maximum(back_mask, r.polygon(front)), hair_top)
    paint(under, hair_col, back_mask)

    # Neck and shirt.
    nw, shirt_y = face.neck
    skin = np.asarray(face.skin, np.float32)
    neck_poly = np.array(
        [(cx - nw, 360), (cx + nw, 360), (cx + nw + 6, shirt_y + 20), (cx - nw - 6, shirt_y + 20)]
    )
    neck = r.polygon(neck_poly, blur=0.6)
    neck_col = r.empty(skin * 0.86)
    shade(neck_col, np.clip(1.0 - 0.28 * ((r.xx - cx) / nw) ** 2, 0.5, 1.0))
    paint(under, neck_col, neck)
    shirt = catmull_rom(
        np.array(
            [
                (cx - nw - 8, shirt_y - 4),
                (cx - nw - 90, shirt_y + 14),
                (20, 512),
                (0, 540),
                (512, 540),
                (492, 512),
                (cx + nw + 90, shirt_y + 14),
                (cx + nw + 8, shirt_y - 4),
                (cx, shirt_y + 26),
            ]
        ),
        closed=True,
    )
    shirt_col = r.empty(face.shirt)
    shade(shirt_col, np.clip(1.1 - 0.35 * np.abs(r.xx - cx) / 256.0, 0, 2))
    paint(under, shirt_col, r.polygon(shirt, blur=0.6))

    # Ears (face A's bob hides them).
    for side in (-1, 1):
        ex = cx + side * (abs(face.outline_half[4][0] - cx) + 4)
        paint(under, skin * 0.93, r.ellipse(ex, 268, 15, 30, blur=0.6))
        paint(under, skin * 0.7, 0.6 * r.ellipse(ex + side * 2, 270, 7, 18, blur=3.0))

    # Skin, lit from the front-left, with every face feature that never moves.
    face_skin = r.empty(skin)
    shade(face_skin, np.clip(1.07 - 0.2 * r.radial(cx - 14, 236, 170, 230), 0.6, 1.2))
    for side in (-1, 1):
        blush = r.ellipse(cx + side * 84, face.nose_y + 14, 34, 24, blur=14)
        paint(face_skin, (232, 120, 120), (0.16 if face.name == "aiko" else 0.08) * blush)
        socket = r.ellipse(cx + side * face.eye_dx, face.eye_y - 4, 38, 20, blur=8)
        shade(face_skin, 1.0 - 0.1 * socket)
    _draw_nose(face, r, face_skin)
    for side in (-1, 1):
        _draw_eye(face, r, face_skin, side)
        _draw_brow(face, r, face_skin, side)

    front_mask = r.polygon(front, blur=0.8)
    over = hair_col * front_mask[..., None]
    return Layers(under=under, neck=neck, skin=face_skin, over=over, over_alpha=front_mask)


def _draw_nose(face: Face, r: Region, canvas: np.ndarray) -> None:
    cx, ny, ey = face.mouth[0], face.nose_y, face.eye_y
    for side, depth in ((-1, 0.14), (1, 0.07)):
        ridge = catmull_rom(
            np.array(
                [(cx + side * 12, ey + 6), (cx + side * 13, ny - 24), (cx + side * 17, ny - 6)]
            )
        )
        shade(canvas, 1.0 - depth * r.lines(ridge, 5, blur=4))
        wing = catmull_rom(
            np.array(
                [
                    (cx + side * 9, ny - 6),
                    (cx + side * 19, ny - 1),
                    (cx + side * 20, ny + 6),
                    (cx + side * 13, ny + 10),
                ]
            )
        )
        shade(canvas, 1.0 - 0.22 * r.lines(wing, 1.6, blur=1.0))
        nostril = r.ellipse(cx + side * 10, ny + 7, 5.5, 3.0, blur=0.8)
        paint(canvas, np.asarray(face.skin) * 0.38, 0.9 * nostril)
    shade(canvas, 1.0 - 0.16 * r.ellipse(cx, ny + 11, 17, 4, blur=3))
    paint(canvas, (255, 250, 245), 0.22 * r.ellipse(cx - 3, ny - 7, 8, 6, blur=4))
    # Philtrum: two faint ridges from the nose to the upper lip.
    for side in (-1, 1):
        bottom = face.mouth[1] - face.lip_up - 2
        line = np.array([(cx + side * 5, ny + 12), (cx + side * 7, bottom)])
        shade(canvas, 1.0 - 0.05 * r.lines(line, 2.0, blur=1.5))


def _draw_eye(face: Face, r: Region, canvas: np.ndarray, side: int) -> None:
    ex, ey, w = face.mouth[0] + side * face.eye_dx, face.eye_y, face.eye_w
    upper, lower = eye_contour(face, side)
    white = r.polygon(np.vstack([upper, lower[::-1]]), blur=0.5)
    sclera = r.empty((246, 243, 240))
    # The upper lid shades the top of the eyeball.
    shade(sclera, np.clip(0.78 + 0.22 * (r.yy - (ey - 0.5 * w)) / (0.7 * w), 0.78, 1.0))
    paint(canvas, sclera, white)
    ix, iy, ir = ex + side * 1.0, ey + 0.5, 0.45 * w
    iris = r.empty(face.iris)
    shade(iris, np.clip(1.25 - 0.55 * np.sqrt(r.radial(ix, iy, ir, ir)), 0.5, 1.3))
    paint(canvas, iris, white * r.ellipse(ix, iy, ir, ir, blur=0.4))
    paint(canvas, (20, 14, 14), white * r.ellipse(ix, iy, 0.2 * w, 0.2 * w, blur=0.4))
    paint(canvas, (255, 255, 255), 0.9 * white * r.ellipse(ix - 3, iy - 4, 2.4, 2.4, blur=0.4))
    paint(canvas, (30, 20, 22), 0.9 * r.lines(upper, 2.6, blur=0.5))
    flick = r.ellipse(upper[-1, 0] + side * 2, upper[-1, 1] - 1, 4, 1.4, blur=0.5)
    paint(canvas, (30, 20, 22), 0.8 * flick)
    crease = catmull_rom(
        np.array(
            [
                (ex - side * 0.8 * w, ey - 0.48 * w),
                (ex + side * 0.1 * w, ey - 0.86 * w),
                (ex + side * 0.9 * w, ey - 0.5 * w),
            ]
        )
    )
    shade(canvas, 1.0 - 0.2 * r.lines(crease, 1.4, blur=0.8))
    shade(canvas, 1.0 - 0.12 * r.lines(lower, 1.2, blur=0.8))


def _draw_brow(face: Face, r: Region, canvas: np.ndarray, side: int) -> None:
    ex, ey = face.mouth[0] + side * face.eye_dx, face.eye_y
    spine = catmull_rom(
        np.array([(ex - side * 30, ey - 30), (ex + side * 2, ey - 40), (ex + side * 30, ey - 33)]),
        steps=16,
    )
    # A tapering stroke: thick at the inner end, thin at the outer end.
    thick = np.linspace(face.brow_thick, 0.35 * face.brow_thick, len(spine))[:, None]
    d = np.gradient(spine, axis=0)
    nrm = np.column_stack([-d[:, 1], d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
    poly = np.vstack([spine + nrm * thick / 2, (spine - nrm * thick / 2)[::-1]])
    paint(canvas, mix(face.hair, face.skin, 0.25), 0.92 * r.polygon(poly, blur=0.9))


def _curves(m: Mouth) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Splines through the lip points: outer upper L->R, outer lower R->L, inner ditto."""
    out_up = catmull_rom(m.outer[0:7])
    out_low = catmull_rom(np.vstack([m.outer[6:12], m.outer[0:1]]))
    in_up = catmull_rom(m.inner[0:5])
    in_low = catmull_rom(np.vstack([m.inner[4:8], m.inner[0:1]]))
    return out_up, out_low, in_up, in_low


def draw_mouth(face: Face, r: Region, canvas: np.ndarray, params) -> None:
    """Draw lips, teeth, tongue and the mouth's inside into ``canvas`` (region ``r``)."""
    m = mouth_shape(face, params)
    out_up, out_low, in_up, in_low = _curves(m)
    cx, cy = face.mouth
    hw = float(m.outer[6, 0] - cx)
    hw_in = float(m.inner[4, 0] - cx)
    low_mid = float(m.outer[9, 1])  # outer lower lip, centre
    in_low_mid = float(m.inner[6, 1])
    in_up_mid = float(m.inner[2, 1])

    # Shadow under the lower lip, on the skin of the chin.
    shade(canvas, 1.0 - 0.16 * r.ellipse(cx, low_mid + 6, 0.5 * hw, 5, blur=4))

    # The opening: the dark inside, tongue, lower teeth, upper teeth in front.
    opening = r.polygon(np.vstack([in_up, in_low]), blur=0.3)
    if opening.max() > 0:
        inside = r.empty((92, 30, 38))
        gap = (in_low_mid - in_up_mid) / 2 + 1
        depth = r.radial(cx, (in_up_mid + in_low_mid) / 2, hw_in + 1, gap)
        shade(inside, np.clip(0.45 + 0.55 * depth, 0.45, 1.0))
        paint(canvas, inside, opening)
        tongue = r.ellipse(cx, in_low_mid + 4, 0.75 * hw_in, 7 + 0.15 * m.jaw, blur=1.5)
        paint(canvas, (168, 72, 84), 0.9 * opening * tongue)
        xs = np.linspace(cx - hw - 4, cx + hw + 4, 40)
        edge = 4.0 * ((xs - cx) / hw) ** 2
        bottom = [[cx + hw + 4, in_low_mid + 20], [cx - hw - 4, in_low_mid + 20]]
        lower_teeth = np.vstack([np.column_stack([xs, in_low_mid - 6.5 + edge]), bottom])
        side_shadow = np.clip(1.0 - 0.55 * ((r.xx - cx) / (hw_in + 2)) ** 2, 0.35, 1.0)
        teeth = r.empty((214, 206, 196))
        shade(teeth, side_shadow)
        paint(canvas, teeth, opening * r.polygon(lower_teeth, blur=0.4))
        top = [[cx + hw + 4, cy - 30], [cx - hw - 4, cy - 30]]
        upper_teeth = np.vstack([np.column_stack([xs, cy + 8.5 + 1.25 * edge]), top])
        teeth = r.empty((244, 240, 232))
        shade(teeth, side_shadow)
        # The upper lip shades the teeth right under it.
        shade(teeth, np.clip(0.7 + 0.3 * (r.yy - in_up_mid) / 4.0, 0.7, 1.0))
        up_t = opening * r.polygon(upper_teeth, blur=0.4)
        paint(canvas, teeth, up_t)
        gaps = np.zeros_like(opening)
        for dx in (0.0, -9.5, 9.5, -18.0, 18.0):
            line = np.array([(cx + dx, cy - 4), (cx + dx, cy + 9)])
            gaps = np.maximum(gaps, r.lines(line, 0.9, blur=0.4))
        paint(canvas, (176, 166, 158), 0.6 * up_t * gaps)

    # Lips.
    upper_lip = r.polygon(np.vstack([out_up, in_up[::-1]]), blur=0.5)
    lower_lip = r.polygon(np.vstack([out_low, in_low[::-1]]), blur=0.5)
    up_col, low_col = (np.asarray(c, np.float32) for c in face.lips)
    paint(canvas, up_col, upper_lip)
    lip = r.empty(low_col)
    mid = (in_low_mid + low_mid) / 2
    shade(lip, np.clip(1.04 - 0.2 * (r.yy - mid) / max(face.lip_low, 1.0), 0.75, 1.1))
    paint(canvas, lip, lower_lip)
    gloss = r.ellipse(cx - 4, mid - 1.5, 0.28 * hw, 0.2 * face.lip_low + 1, blur=2.5)
    paint(canvas, (255, 236, 236), 0.3 * gloss * lower_lip)
    bow = r.ellipse(cx - 0.3 * hw, float(m.outer[2, 1]) + 3, 0.15 * hw, 2.0, blur=1.5)
    paint(canvas, (255, 236, 236), 0.15 * upper_lip * bow)
    # The lips' border and the line where they meet.
    border = np.maximum(r.lines(out_up, 1.2, blur=0.7), r.lines(out_low, 1.2, blur=0.7))
    paint(canvas, up_col * 0.8, 0.35 * border)
    paint(canvas, (78, 26, 32), 0.85 * r.lines(in_up, 1.6, blur=0.5))
    paint(canvas, (78, 26, 32), 0.55 * r.lines(in_low, 1.0, blur=0.5))
    for k in (0, 6):
        dot = r.ellipse(float(m.outer[k, 0]), float(m.outer[k, 1]), 2.5, 2.0, blur=1.5)
        shade(canvas, 1.0 - 0.3 * dot)


# Per frame only the lower face is drawn again: the jaw moves the outline below
# y = JAW_TOP at most. WORK starts MARGIN px higher so the blurs near its top edge
# (whose result is thrown away) do not matter; MOUTH holds all of the mouth.
JAW_TOP = 200
MARGIN = 50


def draw(face: Face, layers: Layers, params, full: np.ndarray | None = None) -> np.ndarray:
    """The face with the mouth ``params``: (SIZE, SIZE, 3) uint8.

    ``full`` is a full SS x canvas of the face with no mouth above ``JAW_TOP`` (see
    :func:`upper_canvas`); without it the whole face is drawn (slow).
    """
    if full is None:
        top = 0
        r = region(0, 0, SIZE, SIZE)
    else:
        top = JAW_TOP - MARGIN
        r = region(0, top, SIZE, SIZE - top)
    sl = r.slices
    canvas = layers.under[sl].copy()
    outline = catmull_rom(outline_controls(face, float(params[0])), closed=True, steps=12)
    # The chin's shadow on the neck follows the jaw.
    shadow = r.polygon(outline + [0.0, 9.0], blur=7.0)
    shade(canvas, 1.0 - 0.38 * shadow * layers.neck[sl])
    face_mask = r.polygon(outline, blur=0.6)
    rim = r.soft(face_mask, 14.0)  # darker towards the face's edge, wherever the jaw is
    skin = layers.skin[sl] * np.clip(0.8 + 0.2 * rim, 0.0, 1.0)[..., None]
    paint(canvas, skin, face_mask)
    cx, cy = (int(v) for v in face.mouth)
    mr = region(cx - 110, cy - 64, 220, 160)
    rows = slice((mr.y0 - r.y0) * SS, (mr.y0 - r.y0 + mr.h) * SS)
    view = canvas[rows, mr.x0 * SS : (mr.x0 + mr.w) * SS]  # a view: drawn in place
    draw_mouth(face, mr, view, params)
    canvas *= 1.0 - layers.over_alpha[sl][..., None]
    canvas += layers.over[sl]
    if full is None:
        return downsample(canvas)
    out = full.copy()
    out[JAW_TOP * SS :] = canvas[MARGIN * SS :]
    return downsample(out)


def upper_canvas(face: Face, layers: Layers) -> np.ndarray:
    """The full SS x canvas of the closed-mouth face, as float, for :func:`draw`."""
    r = Region(0, 0, SIZE, SIZE)
    canvas = layers.under.copy()
    outline = catmull_rom(outline_controls(face, 0.0), closed=True, steps=12)
    face_mask = r.polygon(outline, blur=0.6)
    rim = r.soft(face_mask, 14.0)
    paint(canvas, layers.skin * np.clip(0.8 + 0.2 * rim, 0.0, 1.0)[..., None], face_mask)
    canvas *= 1.0 - layers.over_alpha[..., None]
    canvas += layers.over
    return canvas


# ----------------------------------------------------------------------------------
# The "konnichiwa" track
# ----------------------------------------------------------------------------------

# Keyframes (frame, mouth parameters of face A). ko-n-ni-chi-wa: O, N, I, I, A with
# the closed mouth before and after; "chi" is an I with the teeth closer, and the w
# of "wa" rounds the lips on the way to A. Between keys the parameters ease in and
# out (smoothstep), so the lips start and stop smoothly at every target.
_V = FACE_A.visemes
KEYS = (  # (frame, syllable, viseme, mouth parameters)
    (0, "", "N", _V["N"]),
    (3, "", "N", _V["N"]),
    (9, "ko", "O", _V["O"]),
    (15, "n", "N", _V["N"]),
    (21, "ni", "I", _V["I"]),
    (27, "chi", "I", (5.0, 4.0, 17.0, 0.0, 3.5)),
    (32, "wa", "U", (10.0, 2.0, -4.0, 0.55, -0.5)),
    (38, "wa", "A", _V["A"]),
    (41, "wa", "A", (31.0, 5.5, 5.0, 0.0, 1.0)),
    (47, "", "N", _V["N"]),
    (49, "", "N", _V["N"]),
)
TRACK_FRAMES = 50
# 10 of face A's 32 points, spread over both lip contours, like the paper's sample:
# outer corners, outer upper (left peak, centre), outer lower (centre, right), inner
# corners, inner upper centre, inner lower centre.
TRACK_INDICES = (0, 6, 2, 3, 9, 8, 12, 16, 14, 18)


def track_params() -> tuple[np.ndarray, list[str], list[str]]:
    """Mouth parameters (T, 5) of every frame; each frame's nearest syllable and viseme."""
    params = np.zeros((TRACK_FRAMES, len(PARAMS)))
    syllables, visemes = [], []
    for f in range(TRACK_FRAMES):
        for (f0, s0, v0, p0), (f1, s1, v1, p1) in zip(KEYS[:-1], KEYS[1:], strict=True):
            if f0 <= f <= f1:
                s = (f - f0) / (f1 - f0)
                s = s * s * (3 - 2 * s)
                params[f] = (1 - s) * np.asarray(p0) + s * np.asarray(p1)
                syllables.append(s0 if s < 0.5 else s1)
                visemes.append(v0 if s < 0.5 else v1)
                break
    return params, syllables, visemes


# ----------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------


def _rounded(points: np.ndarray, decimals: int) -> list:
    return np.round(np.asarray(points, dtype=np.float64), decimals).tolist()


def _dumps(data: dict) -> str:
    """JSON with one key per line and one base / frame per line (short, diffable)."""
    lines = []
    for key, value in data.items():
        if isinstance(value, list) and value and isinstance(value[0], (list, dict)):
            rows = ",\n  ".join(json.dumps(v, separators=(",", ":")) for v in value)
            lines.append(f"{json.dumps(key)}: [\n  {rows}\n ]")
        else:
            lines.append(f"{json.dumps(key)}: {json.dumps(value)}")
    return "{\n " + ",\n ".join(lines) + "\n}\n"


def _write_json(path: Path, data: dict) -> None:
    """Write JSON all-or-nothing, through lipgl's one writer."""
    atomic_write_text(path, _dumps(data))


def _write_png(path: Path, image: np.ndarray) -> None:
    # zlib level 7: within 4 % of the smallest file, five times faster than 9.
    picture = Image.fromarray(image)
    atomic_write(path, lambda tmp: picture.save(tmp, format="PNG", compress_level=7))


def write_face(
    face: Face, points_fn, names: list[str], folder: Path, layers: Layers, full: np.ndarray
) -> None:
    """Six bases of ``face`` as a lipgl BaseSet folder (baseset.json + PNGs)."""
    folder.mkdir(parents=True, exist_ok=True)
    bases = []
    for label in LABELS:
        params = face.visemes[label]
        _write_png(folder / f"{label}.png", draw(face, layers, params, full))
        points = _rounded(points_fn(params), POINT_DECIMALS)
        bases.append({"label": label, "image": f"{label}.png", "points": points})
    _write_json(
        folder / "baseset.json",
        {
            "format": "lipgl-baseset",
            "version": 1,
            "image_size": [SIZE, SIZE],
            "bases": bases,
            "point_names": names,
        },
    )


def write_track(folder: Path, layers: Layers, full: np.ndarray) -> None:
    """The konnichiwa track (10 points), its 32-point truth and face A's truth frames."""
    params, syllables, visemes = track_params()
    shapes = np.stack([points_a(p) for p in params])
    tracked = shapes[:, list(TRACK_INDICES)]
    track = Track(np.round(tracked, TRACK_DECIMALS), TRACK_INDICES, FPS, (SIZE, SIZE))
    path = track.save(folder / "konnichiwa.track.json")
    # Track.save decides what the file holds (one writer of the format) but puts it on
    # one line; lay it out one frame a line like the other files, so diffs stay short
    _write_json(path, json.loads(path.read_text()))
    _write_json(
        folder / "konnichiwa.truth.json",
        {
            "format": "lipgl-shapes",
            "version": 1,
            "fps": float(FPS),
            "base_set": "face_a",
            "syllables": syllables,
            "visemes": visemes,
            "mouth_param_names": list(PARAMS),
            "mouth_params": _rounded(params, 6),
            "shapes": _rounded(shapes, POINT_DECIMALS),
        },
    )
    frames_dir = folder / "konnichiwa_truth"
    frames_dir.mkdir(parents=True, exist_ok=True)
    for old in frames_dir.glob("*.png"):
        old.unlink()  # a shorter track must not leave stale frames behind
    for f, p in enumerate(params):
        _write_png(frames_dir / f"{f:04d}.png", draw(FACE_A, layers, p, full))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) > 1 or (args and args[0].startswith("-")):
        print("usage: python assets/make_demo.py [OUTDIR]   (default: assets/demo)")
        return 2
    out = Path(args[0]) if args else Path(__file__).resolve().parent / "demo"
    out.mkdir(parents=True, exist_ok=True)
    layers_a = build_layers(FACE_A)
    full_a = upper_canvas(FACE_A, layers_a)
    write_face(FACE_A, points_a, NAMES_A, out / "face_a", layers_a, full_a)
    layers_b = build_layers(FACE_B)
    write_face(FACE_B, points_b, NAMES_B, out / "face_b", layers_b, upper_canvas(FACE_B, layers_b))
    write_track(out, layers_a, full_a)
    print(f"wrote the demo data to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
