"""The coefficient smoothing of lipgl.settings.DEFAULTS, measured on GRID s2's two drives.

    .venv/bin/python experiments/smoothing.py [--data ../shared/data]

Bases from ``grid/id2_vcd_swwp2s.mpg`` (``lipgl bases``), evaluated on that clip
(its base frames left out) and on ``grid/pwij3p.mpg`` with sigma 0, 0.5 and 1
frame; prints lipgl's and ``nearest_warped``'s mouth landmark error and mouth
PSNR. These two drives chose the default; the other six drives of
docs/results.md are the check. Exits 0 with a message where the data is absent.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CLIPS = ("grid/id2_vcd_swwp2s.mpg", "grid/pwij3p.mpg")
SIGMAS = (0.0, 0.5, 1.0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    env = os.environ.get("LIPGL_DATA")
    default = Path(env) if env else REPO.parent / "shared" / "data"
    parser.add_argument("--data", type=Path, default=default, help="shared data folder")
    data = parser.parse_args(argv).data
    if not all((data / clip).is_file() for clip in CLIPS):
        print(f"skipping: the shared clips are not at {data} (set LIPGL_DATA or --data)")
        return 0
    from lipgl.eval.run import evaluate
    from lipgl.realface.bases import bases_from_video
    from lipgl.settings import Settings

    warnings.simplefilter("ignore")
    bases = bases_from_video(data / CLIPS[0])
    print("clip | sigma | lipgl mouth px | lipgl PSNR mouth | nearest_warped mouth px | PSNR")
    for clip in CLIPS:
        for sigma in SIGMAS:
            s = evaluate(bases, data / clip, settings=Settings(smooth=sigma), sheet_frames=0).scores
            lip, nw = s["lipgl"], s["nearest_warped"]
            print(
                f"{Path(clip).stem} | {sigma:g} | {lip['mouth_px']:.3f} | "
                f"{lip['psnr_mouth']:.2f} | {nw['mouth_px']:.3f} | {nw['psnr_mouth']:.2f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
