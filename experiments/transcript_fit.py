"""Does a transcript fit its audio? The forced alignment's acoustic deficit (issue #25).

From the repository root:

    .venv/bin/python experiments/transcript_fit.py --data ../shared/data

For each shared clip, its sound is force-aligned (pocketsphinx, as lipgl.speech.align
does) to every shared sentence in turn, and a free phone decode (the allphone search)
of the same sound is the reference: the deficit is the forced alignment's acoustic
score minus the free decode's over the same frames, per frame, over all frames. Then
espeak-ng speech of a few sentences, with its own words. Printed: the deficit of each
(clip, sentence) pair (* the right one) and of espeak-ng's speech.

What it showed (2026-12-20): the right transcripts of the 8 real clips -8 to -15,
the wrong ones -14 to -42 (bbaf2n's sound with "bin red by k seven now", which shares
two of its words, at -14), espeak-ng speech with its own words -27 to -35. Neither a
threshold on this deficit nor one per word (the worst word's: right at least -49 on
z, wrong from -54) separates right from wrong on real and synthetic voices alike, so
lipgl does not refuse transcripts by it yet (#25).

Where the data folder is absent the script says so and exits with status 0.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SENTENCES = {
    "grid/id2_vcd_swwp2s.mpg": "set white with p two soon",
    "grid/pwij3p.mpg": "place white in j three please",
    "grid/bbaf2n.mpg": "bin blue at f two now",
    "grid/brbk7n.mpg": "bin red by k seven now",
    "grid/lbax4n.mpg": "lay blue at x four now",
    "grid/swiz3n.mpg": "set white in z three now",
    "cremad/1001_DFA_NEU_XX.flv": "don't forget a jacket",
    "cremad/1001_DFA_HAP_XX.flv": "don't forget a jacket",
}
SPOKEN = (
    "hello how are you",
    "the quick brown fox jumps over the lazy dog",
    "bin blue at f two now",
)


def free_scores(samples: np.ndarray) -> np.ndarray:
    """Per 10 ms frame, the free phone decode's acoustic score (its segment's, shared out)."""
    import pocketsphinx

    from lipgl.speech import align as aligner

    lm = os.path.join(pocketsphinx.get_model_path(), "en-us", "en-us-phone.lm.bin")
    _, dec = aligner._decoder(allphone=lm, lm=None, lw=2.0, beam=1e-20, pbeam=1e-20)
    dec.start_utt()
    dec.process_raw(np.ascontiguousarray(samples, np.int16).tobytes(), full_utt=True)
    dec.end_utt()
    per = np.zeros(len(samples) // 160 + 2)
    for seg in dec.seg():
        n = seg.end_frame - seg.start_frame + 1
        per[seg.start_frame : seg.end_frame + 1] = seg.ascore / n
    return per


def deficit(samples: np.ndarray, text: str) -> float | None:
    """The forced alignment's score minus the free decode's, per frame; None: no path."""
    from lipgl.speech import align as aligner

    free = free_scores(samples)
    _, dec = aligner._decoder(bestpath=False, beam=1e-80, wbeam=1e-60, pbeam=1e-80)
    data = np.ascontiguousarray(samples, np.int16).tobytes()
    try:
        dec.set_align_text(text)
    except RuntimeError:
        return None
    dec.start_utt()
    dec.process_raw(data, full_utt=True)
    dec.end_utt()
    if dec.hyp() is None:
        return None
    dec.set_alignment()
    dec.start_utt()
    dec.process_raw(data, full_utt=True)
    dec.end_utt()
    total = frames = 0
    for entry in dec.get_alignment():
        total += entry.score - free[entry.start : entry.start + entry.duration].sum()
        frames += entry.duration
    return total / max(frames, 1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    env = os.environ.get("LIPGL_DATA")
    default = Path(env) if env else REPO.parent / "shared" / "data"
    parser.add_argument("--data", type=Path, default=default)
    args = parser.parse_args()
    clips = {rel: args.data / rel for rel in SENTENCES if (args.data / rel).is_file()}
    if not clips:
        print(f"no shared clips under {args.data}: nothing to measure")
        return 0
    from lipgl.speech.audio import read_audio
    from lipgl.speech.tts import synthesize_timed

    texts = sorted(set(SENTENCES.values()))
    for rel, path in clips.items():
        samples = read_audio(path)
        cells = []
        for text in texts:
            value = deficit(samples, text)
            mark = "*" if text == SENTENCES[rel] else " "
            cells.append(f"{mark}{'no path' if value is None else f'{value:.0f}'}")
        print(f"{Path(rel).name:22s}", " ".join(f"{c:>8s}" for c in cells))
    with tempfile.TemporaryDirectory() as work:
        for text in SPOKEN:
            wav = Path(work) / "speech.wav"
            synthesize_timed(text, wav)
            print(f"espeak-ng {text!r}: {deficit(read_audio(wav), text):.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
