"""Make the README's contact sheet from a demo MP4.

    python tools/demo_sheet.py demo.mp4 docs/demo_sheet.png

Takes a few frames spread over the clip (each frame is ground truth | A | B
side by side, as `lipgl demo` writes it), stacks them, and halves the size so
the picture stays small in the repository.
"""

import argparse
from pathlib import Path

import numpy as np
from PIL import Image

from lipgl.video import read_frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", type=Path)
    parser.add_argument("output", type=Path)
    parser.add_argument("--rows", type=int, default=4)
    args = parser.parse_args()

    frames = list(read_frames(args.video))
    picks = np.linspace(0, len(frames) - 1, args.rows + 2).round().astype(int)[1:-1]
    caption, body = frames[0][:32], [f[32:] for f in frames]
    sheet = np.vstack([caption, *[body[i] for i in picks]])
    image = Image.fromarray(sheet)
    image = image.resize((image.width // 2, image.height // 2), Image.Resampling.LANCZOS)
    tmp = args.output.with_name(args.output.name + ".partial.png")
    image.save(tmp, optimize=True)
    tmp.replace(args.output)
    print(f"wrote {args.output} (frames {', '.join(map(str, picks))})")


if __name__ == "__main__":
    main()
