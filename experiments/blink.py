"""Can the mesh warp draw a blink from open-eyed bases? (issue #11, part 4)

From the repository root:

    .venv/bin/python experiments/blink.py --data ../shared/data --out /tmp/lipgl-blink

lipgl's landmark scheme has the eye corners but no eyelid points, so nothing
lipgl draws can blink. Before adding lids to the scheme (a new scheme version:
every base set and track would have to be made again), this measures whether
lids alone would do: the automatic bases avoid blinks, so a blink would have to
come from warping an open eye shut.

For every shared GRID clip with a blink (eye openness, lid gap over eye width
from :func:`lipgl.realface.landmarks.eye_openness`, under 0.12 on some frame), the
clip's most open frame becomes a one-base set of the 48 scheme points plus the
four FaceMesh lid midpoints (a custom scheme), and is drawn by the Renderer with
its lids moved where the most closed frame has them (similarity-aligned on the
STABLE points). Printed per clip: the eye openness re-detected on that drawing,
next to the real open and closed frames'. ``--out docs`` writes ``docs/blink.md`` and its
picture (the eyes: real open | open warped shut | real closed).

Where the data folder is absent the script says so and exits with status 0.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
LIDS = (159, 145, 386, 374)  # FaceMesh: right upper, right lower, left upper, left lower
BLINK = 0.12


def default_data() -> Path:
    """``$LIPGL_DATA``, else ``<repo>/../shared/data``."""
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def points_with_lids(image: np.ndarray) -> np.ndarray:
    """(52, 2) the scheme's points and the four lid midpoints, in pixels."""
    from lipgl.realface import landmarks as lm

    marks, (width, height) = lm._face_marks(image, "blink")
    index = [*lm.SCHEME.mesh_indices.tolist(), *LIDS]
    return np.array([[marks[i].x * width, marks[i].y * height] for i in index])


def eye_crop(image: np.ndarray, points: np.ndarray, scale: int = 4) -> np.ndarray:
    from PIL import Image

    from lipgl.realface import landmarks as lm

    eyes = points[[*lm.SCHEME.groups["EYES"], 48, 49, 50, 51]]
    x0, y0 = np.floor(eyes.min(axis=0) - 10).astype(int)
    x1, y1 = np.ceil(eyes.max(axis=0) + 10).astype(int)
    crop = image[max(y0, 0) : y1, max(x0, 0) : x1]
    size = (crop.shape[1] * scale, crop.shape[0] * scale)
    return np.asarray(Image.fromarray(crop).resize(size, Image.NEAREST))


def measure(clip: Path):
    """(open, warped shut, closed) eye openness and the picture row, or None (no blink)."""
    from lipgl.gl.renderer import Renderer
    from lipgl.model.baseset import BaseSet
    from lipgl.model.scheme import align_to_stable
    from lipgl.realface import landmarks as lm
    from lipgl.video.read import read_frames

    frames = [np.asarray(getattr(f, "image", f)) for f in read_frames(clip)]
    seen = [lm.eye_openness(f) for f in frames]
    openness = np.array([np.nan if o is None else o for o in seen])  # None: no face
    if not np.nanmin(openness) < BLINK:
        return None
    wide, shut = int(np.nanargmax(openness)), int(np.nanargmin(openness))
    p_open = points_with_lids(frames[wide])
    p_shut = align_to_stable(points_with_lids(frames[shut])[None], reference=p_open)[0]
    target = p_open.copy()
    target[48:] = p_shut[48:]  # only the lids move
    # two copies of the one base: a base set needs two bases for its shape model
    bases = BaseSet(np.stack([frames[wide]] * 2), np.stack([p_open, p_open + 0.01]), ["a", "b"])
    with Renderer(bases) as renderer:
        warped = renderer.render(target, np.array([1.0, 0.0]))
    row = np.concatenate(
        [eye_crop(im, p_open) for im in (frames[wide], warped, frames[shut])], axis=1
    )
    scores = (openness[wide], lm.eye_openness(warped), openness[shut])
    return (wide, shut), scores, row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=default_data())
    parser.add_argument(
        "--out", type=Path, default=None, help="write blink.md and figures/blink.png here (docs)"
    )
    args = parser.parse_args(argv)
    if not (args.data / "grid").is_dir():
        print(f"no data folder at {args.data}: nothing to measure (set --data or LIPGL_DATA)")
        return 0
    from PIL import Image

    from lipgl._io import atomic_write, atomic_write_text

    rows, lines = [], []
    for clip in sorted((args.data / "grid").glob("*.mpg")):
        found = measure(clip)
        if found is None:
            lines.append(f"| {clip.name} | no blink | | | |")
            continue
        (wide, shut), (o, w, c), row = found
        warped = "no face" if w is None else f"{w:.3f}"
        lines.append(f"| {clip.name} | {wide}, {shut} | {o:.3f} | {warped} | {c:.3f} |")
        rows.append(row)
    table = "\n".join(
        [
            "| clip | frames (open, shut) | open | open warped shut | real shut |",
            "|---|---|---|---|---|",
            *lines,
        ]
    )
    print(table)
    if args.out is not None and rows:
        width = max(r.shape[1] for r in rows)
        padded = [np.pad(r, ((0, 4), (0, width - r.shape[1]), (0, 0))) for r in rows]
        picture = Image.fromarray(np.concatenate(padded))
        figure = args.out / "figures" / "blink.png"
        figure.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(figure, lambda tmp: picture.save(tmp, format="PNG"))
        text = DOC.format(table=table)
        atomic_write_text(args.out / "blink.md", text)
        print(f"wrote {args.out / 'blink.md'} and {figure}")
    return 0


DOC = """# Blinks from open-eyed bases: why lipgl does not draw them

Written by `experiments/blink.py --data ../shared/data --out docs` (issue #11, part 4).

lipgl's landmark scheme has the eye corners and the brows but no eyelid points, so
the eyes it draws never blink. Adding lid points to the scheme would make every base
set and track of the current scheme unusable, so first this measures whether lid
points would be enough. The automatic bases avoid blink frames (a blink base was
one of #11's findings), so a blink would have to come from warping an open eye
shut.

On every shared GRID clip with a blink, the most open frame, with the scheme's 48
points and the four FaceMesh lid midpoints, is drawn by lipgl's Renderer with its
lids moved where the most closed frame has them. Eye openness is the lid gap over
the eye width (`lipgl.realface.landmarks.eye_openness`), re-detected on the drawing:

{table}

![eyes: real open, open warped shut, real closed](figures/blink.png)

Warped shut, the eyes come out squinting, not closed: the lid skin is stretched
down over a squashed eye whose white still shows, and the re-detected openness stays
at about half the open eye's, far from the real blink's. A blink needs a closed-eye
texture as well as lid points: an eye base (a blink frame the bases leave out today)
blended in by the tracked lid gap in the eye region only, which the Renderer's
per-region weights (`mouth_weights`) could carry. That is a new scheme version and
a new kind of base, left for a later change.
"""


if __name__ == "__main__":
    sys.exit(main())
