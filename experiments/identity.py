"""Who is who: the upper-face likeness of every shared clip against every clip's bases.

From the repository root:

    .venv/bin/python experiments/identity.py --data ../shared/data [--out docs]

``lipgl dub`` and ``lipgl eval`` refuse footage of another person than the bases
(:mod:`lipgl.drive.likeness`). For each shared clip, its automatic base set
(``lipgl bases``) is compared with 8 evenly spaced frames of every clip by
:func:`~lipgl.drive.likeness.face_likeness`; the table marks the same person's
pairs, and the lowest same-person and highest cross-person likeness bound the
threshold :data:`~lipgl.drive.likeness.SAME_FACE`. A clip against its own bases
is shown but not counted (its frames are the bases'). ``--out docs`` writes
``docs/identity.md``.

Where the data folder is absent the script says so and exits with status 0.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# The people of the shared clips (../shared/data/README.md): s2's two clips, actor 1001's two.
PERSON = {
    "id2_vcd_swwp2s.mpg": "GRID s2",
    "pwij3p.mpg": "GRID s2",
    "1001_DFA_HAP_XX.flv": "CREMA-D 1001",
    "1001_DFA_NEU_XX.flv": "CREMA-D 1001",
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    env = os.environ.get("LIPGL_DATA")
    parser.add_argument(
        "--data", type=Path, default=Path(env) if env else REPO.parent / "shared" / "data"
    )
    parser.add_argument("--out", type=Path, help="folder for identity.md (docs)")
    args = parser.parse_args()
    clips = sorted((args.data / "grid").glob("*.mpg")) + sorted(
        (args.data / "cremad").glob("*.flv")
    )
    if not clips:
        print(f"no shared clips under {args.data}: nothing to measure")
        return 0
    from lipgl.drive.likeness import SAME_FACE, clip_faces, face_likeness
    from lipgl.realface.bases import bases_from_video
    from lipgl.realface.landmarks import find_face

    bases = {c.name: bases_from_video(c) for c in clips}
    faces = {c.name: clip_faces(c, find=find_face) for c in clips}
    names = [c.name for c in clips]
    same, cross = [], []
    rows = ["| bases \\\\ frames | " + " | ".join(n.split(".")[0] for n in names) + " |"]
    rows.append("|---" * (len(names) + 1) + "|")
    for a in names:
        cells = []
        for b in names:
            value = face_likeness(bases[a].images, bases[a].points, *faces[b])
            one = PERSON.get(a, a) == PERSON.get(b, b)
            if a != b:
                (same if one else cross).append(value)
            cells.append(f"**{value:.2f}**" if one else f"{value:.2f}")
        rows.append(f"| {a.split('.')[0]} | " + " | ".join(cells) + " |")
    summary = (
        f"Same person (bold; a clip against its own bases not counted): lowest "
        f"{min(same):.2f}. Two people: highest {max(cross):.2f}. Threshold SAME_FACE = "
        f"{SAME_FACE}: {sum(v < SAME_FACE for v in cross)} of {len(cross)} cross-person pairs "
        f"caught, {sum(v < SAME_FACE for v in same)} of {len(same)} same-person pairs flagged."
    )
    text = "\n".join(rows) + "\n\n" + summary + "\n"
    print(text)
    if args.out:
        page = (
            "# Who is who: the another-person check on the shared clips\n\n"
            "Written by `.venv/bin/python experiments/identity.py --data ../shared/data "
            "--out docs`.\n"
            "Each cell: the likeness (correlation of the upper-face bands, "
            "`lipgl.drive.likeness.face_likeness`) of a clip's automatic bases (row) and 8 "
            "frames of a clip (column). `lipgl dub` and `lipgl eval` refuse a pair under "
            "`SAME_FACE` (`--force` to go on).\n\n" + text
        )
        (args.out / "identity.md").write_text(page, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
