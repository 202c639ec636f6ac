"""Speech -> MP4 speed: text (espeak-ng, alignment) and audio + transcript, 512x512.

Times the whole of ``lipgl speak`` in-process (speech made and aligned, motion,
one GL pass per frame, H.264 + AAC) against the speech's own length; the
acceptance target is >= 2x faster than real time on the 2-core machine.

    flock /tmp/lipgl-bench.lock .venv/bin/python benchmarks/speech.py
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

from lipgl._io import atomic_write_text
from lipgl.model.baseset import BaseSet
from lipgl.speech.inputs import from_audio, from_text
from lipgl.synth import Synthesizer
from lipgl.video import write_video

ROOT = Path(__file__).resolve().parents[1]
TEXT = (
    "hello, how are you? I am a face made of six photographs, and I can say anything you "
    "type. The lips close on every m, b and p, and rest when I pause."
)


def _render(baseset, driver, out: Path) -> None:
    with Synthesizer(baseset, size=(512, 512)) as synth:
        write_video(
            out, synth.frames(driver), fps=driver.fps, audio=driver.audio, preset="veryfast"
        )


def main() -> int:
    baseset = BaseSet.load(ROOT / "assets/demo/face_a")
    results = {"load_average_before": os.getloadavg(), "runs": []}
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        # The first run pays the process's start-up (EGL context, the acoustic model read
        # from disk); the next ones are what a long-running service or lipgl batch sees.
        for run in ("text, first in process", "text, warm", "audio + transcript, warm"):
            start = time.perf_counter()
            if run.startswith("text"):
                driver = from_text(TEXT, work / f"speech{len(results['runs'])}.wav")
            else:
                driver = from_audio(work / "speech0.wav", TEXT)
            _render(baseset, driver, work / f"out{len(results['runs'])}.mp4")
            seconds = time.perf_counter() - start
            results["runs"].append({
                "run": run, "speech_s": round(driver.duration, 3), "wall_s": round(seconds, 3),
                "x_real_time": round(driver.duration / seconds, 2),
            })  # fmt: skip
    results["load_average_after"] = os.getloadavg()
    text = json.dumps(results, indent=1)
    print(text)
    atomic_write_text(ROOT / "benchmarks/results/speech.json", text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
