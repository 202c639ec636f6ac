"""Speech from other voices, measured leave-one-out: writes docs/other_voices.md (issue #25).

One person's face (bases and viseme shapes learnt from one clip, with its
transcript) is driven by the sound of every other shared clip: GRID s2's by the
other GRID speakers (and s2's second sentence), CREMA-D 1001's neutral clip by his
happy one and back. The output is rendered, its mouth re-detected (mediapipe), and
its opening correlated with the opening tracked on the real clip whose sound drove
it, over all frames.

    .venv/bin/python experiments/other_voices.py [--data ../shared/data] [--out docs]

Besides the drives lipgl ships, three changes that might follow another voice
better are measured on the same drives, and on the learning clips driven by their
own sound (the tuning drives: the only place a change may be chosen on):

- *phones trimmed to the voiced span*: the aligner sometimes stretches the last
  vowel over the silence after the speech (swiz3n: "now" held 0.5 s open while the
  real lips are shut); every phone is cut back to the span louder than 10 % of the
  peak;
- *... and loudness gain 0.4*: the audio's loudness scales the distance from rest
  (``1 - g + g * loudness``, as audio-only drives do at 0.2) on the transcript drive too;
- *acoustic predictor*: the opening predicted from the sound alone, by a ridge
  regression of the tracked opening on four log band energies (80-300, 300-1000,
  1000-2500, 2500-7000 Hz, relative to the utterance's loud part) fitted on the
  learning clip: audio features -> opening for this person.

Where the data folder is absent the script says so and exits with status 0.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))

from transcript_fit import SENTENCES  # noqa: E402 (each shared clip's sentence, one table)

GRID_LEARN = "grid/id2_vcd_swwp2s.mpg"
#: (learning clip, driving clip): the scored drives.
DRIVES = [(GRID_LEARN, c) for c in SENTENCES if c.startswith("grid/") and c != GRID_LEARN] + [
    ("cremad/1001_DFA_NEU_XX.flv", "cremad/1001_DFA_HAP_XX.flv"),
    ("cremad/1001_DFA_HAP_XX.flv", "cremad/1001_DFA_NEU_XX.flv"),
]
#: Each learning clip driven by its own sound: where a change could honestly be chosen.
TUNING = [(GRID_LEARN, GRID_LEARN), DRIVES[5][:1] * 2, DRIVES[6][:1] * 2]
METHODS = [
    "speech + transcript",
    "speech, audio only",
    "loudness",
    "transcript, phones trimmed to the voiced span",
    "audio only, phones trimmed to the voiced span",
    "transcript, trimmed, loudness gain 0.4",
    "acoustic predictor",
]
TARGETS = {  # the acceptance: (GRID mean, GRID lowest, CREMA-D mean)
    "speech + transcript": (0.72, 0.55, 0.82),
    "speech, audio only": (0.68, None, 0.78),
}
BANDS = ((80, 300), (300, 1000), (1000, 2500), (2500, 7000))
WHAT_IT_SHOWS = """## What it shows

- On the CREMA-D pair (one man, two emotions) both speech drives pass the issue's
  figures; on the other GRID speakers neither does, and no change measured here gets
  there: the issue's #25 item 2 stays open, with this page as its bound.
- Much of the gap is in the silences: about a third of each GRID clip is silence
  before and after the sentence, and each speaker holds the lips there as they like
  (bbaf2n closed until 0.4 s before speaking, swiz3n and lbax4n parted throughout,
  brbk7n half open), which the sound does not tell. The face's own habit (s2 parts
  the lips before speaking: the learnt lead-in) is right for s2's face and scored
  wrong against a speaker who does not.
- The aligner holds the last vowel over the silence after the sentence on swiz3n
  ("now" open for 0.5 s while the real lips are shut): trimming the phones to the
  voiced span mends that drive but costs the tuning drives a little, so by this
  project's rule (a change is chosen on the tuning drives only) it is not adopted.
- An acoustic predictor of the opening, fitted on the person's own clip, follows
  other voices far worse than the phones do: one clip of one speaker is not enough
  to learn an inversion from sound to lips that carries over to other vocal tracts.
- What would move it: an audio-to-lips model trained on many speakers (e.g. GRID's
  34 or LRS3), which needs data and training this project does not ship; or an
  acceptance measured over the speech frames only, where the silences' habits do
  not count.
"""


def trimmed(phones, samples):
    """``phones`` with every spoken phone cut back to the span louder than 10 % of the peak."""
    from lipgl.speech.audio import voiced_span
    from lipgl.speech.phones import SILENCE, Phone

    start, end = voiced_span(samples)
    spoken = []
    for p in phones:
        if p.label != SILENCE:
            s, e = max(p.start, min(start, p.end - 0.03)), min(p.end, max(end, p.start + 0.03))
            spoken.append(Phone(p.label, s, e))
    out, t = [], 0.0
    for p in spoken:
        if p.start > t + 1e-6:
            out.append(Phone(SILENCE, t, p.start))
        out.append(p)
        t = p.end
    if phones[-1].end > t + 1e-6:
        out.append(Phone(SILENCE, t, phones[-1].end))
    return out


def band_features(samples: np.ndarray, fps: float, frames: int) -> np.ndarray:
    """(frames, 6) log band energies over two-frame windows, relative to the loud part, + 1."""
    from lipgl.speech.audio import RATE

    x = samples.astype(np.float64)
    step = RATE / fps
    win = int(2 * step)
    hann = np.hanning(win)
    freqs = np.fft.rfftfreq(win, 1 / RATE)
    rows = []
    for i in range(frames):
        a = max(0, int((i + 0.5) * step) - win // 2)
        seg = np.pad(x[a : a + win], (0, max(0, win - len(x[a : a + win]))))
        power = np.abs(np.fft.rfft(seg * hann)) ** 2
        rows.append([np.log(power[(freqs >= lo) & (freqs < hi)].sum() + 1e3) for lo, hi in BANDS])
    f = np.array(rows)
    f -= np.percentile(f.max(axis=1), 95)
    shape = f - f.max(axis=1, keepdims=True)
    return np.hstack([f, shape[:, 1:2] - shape[:, 2:3], np.ones((frames, 1))])


def acoustic_predictor(learn: dict):
    """Ridge (lambda 0.1) of the learning clip's tracked opening on its band features."""
    from speech import _measures

    x = band_features(learn["samples"], learn["fps"], len(learn["points"]))
    y = _measures(learn["points"])[0]
    ok = np.isfinite(y)
    w = np.linalg.solve(x[ok].T @ x[ok] + 0.1 * np.eye(x.shape[1]), x[ok].T @ y[ok])
    return lambda c: band_features(c["samples"], c["fps"], len(c["points"])) @ w


def load(data: Path) -> tuple[dict, dict]:
    """Every clip's track, sound and phones; each learning clip's bases and visemes."""
    from lipgl.realface import landmarks as lm
    from lipgl.realface.bases import select_bases
    from lipgl.speech.align import align, recognise
    from lipgl.speech.audio import read_audio
    from lipgl.speech.learn import learn_visemes

    clips = {}
    for rel, text in SENTENCES.items():
        track = lm.track_video(data / rel)
        samples = read_audio(data / rel)
        clips[rel] = dict(
            points=track.points, fps=float(track.track.fps), samples=samples,
            phones=align(samples, text)[0], heard=recognise(samples),
        )  # fmt: skip
        print(f"tracked {rel}", flush=True)
    learnt = {}
    for rel in {learn for learn, _ in DRIVES}:
        bases = select_bases(data / rel, m=6).baseset
        learnt[rel] = dict(bases=bases, visemes=learn_visemes(data / rel, bases, SENTENCES[rel]))
    return clips, learnt


def motions(c: dict, learn: dict, learn_clip: dict) -> dict:
    """Each method's Motion for the drive by clip ``c`` on the learnt face."""
    import lipgl.speech.driver as driver_module
    from lipgl.drive.base import Motion
    from lipgl.drive.keyframe import KeyframeDriver
    from lipgl.model.shape import ShapeModel
    from lipgl.speech.audio import rms_envelope
    from lipgl.speech.driver import SpeechDriver

    bases, visemes, fps = learn["bases"], learn["visemes"], c["fps"]
    count = len(c["points"])
    duration = count / fps

    def drive(phones, loudness=None):
        return SpeechDriver(phones, fps, duration, visemes=visemes, loudness=loudness).motion(bases)

    samples = c["samples"]
    said, heard = trimmed(c["phones"], samples), trimmed(c["heard"], samples)
    out = {
        "speech + transcript": drive(c["phones"]),
        "speech, audio only": drive(c["heard"], samples),
        "transcript, phones trimmed to the voiced span": drive(said),
        "audio only, phones trimmed to the voiced span": drive(heard, samples),
    }
    shipped = driver_module.LOUDNESS_GAIN
    try:
        driver_module.LOUDNESS_GAIN = 0.4
        out["transcript, trimmed, loudness gain 0.4"] = drive(said, samples)
    finally:
        driver_module.LOUDNESS_GAIN = shipped
    model = ShapeModel.from_baseset(bases)
    keys = KeyframeDriver([(0.0, visemes["N"]), (1.0, visemes["A"])], fps=1.0)
    closed, open_ = keys.key_coefficients(model)

    def along(level):  # the N -> A line, as experiments/speech.py's loudness baseline
        level = np.clip(level / np.percentile(level, 95), 0, 1)
        return Motion(model, closed + level[:, None] * (open_ - closed), fps)

    out["loudness"] = along(rms_envelope(samples, fps, count))
    predicted = acoustic_predictor(learn_clip)(c)
    out["acoustic predictor"] = along(np.clip(predicted - np.percentile(predicted, 5), 0, None))
    return out


def score(drives, clips, learnt) -> dict:
    """(learn, clip) -> method -> opening r of the re-detected output with the real clip."""
    from speech import _corr, _detect, _measures

    from lipgl.drive.base import Motion
    from lipgl.settings import Settings
    from lipgl.synth import Synthesizer

    table = {}
    for learn, clip in drives:
        c = clips[clip]
        count = len(c["points"])
        real = _measures(c["points"])[0]
        row = {}
        with Synthesizer(learnt[learn]["bases"], settings=Settings(power=3.0)) as synth:
            for method, motion in motions(c, learnt[learn], clips[learn]).items():
                coeffs = motion.coeffs[:count]
                if len(coeffs) < count:
                    coeffs = np.vstack([coeffs, np.repeat(coeffs[-1:], count - len(coeffs), 0)])
                frames = synth.frames(Motion(motion.model, coeffs, c["fps"]))
                row[method] = _corr(_measures(_detect(list(frames)))[0], real)
        table[(learn, clip)] = row
        print(f"scored {clip} on {learn}", flush=True)
    return table


def _name(rel: str) -> str:
    return Path(rel).stem.replace("_XX", "")


def page(scored: dict, tuning: dict) -> list[str]:
    names = " | ".join(_name(c) for _, c in scored)
    lines = [f"| method | {names} | GRID mean | GRID lowest | CREMA-D mean |"]
    lines.append("|---" * (len(scored) + 4) + "|")
    for method in METHODS:
        values = [scored[d][method] for d in scored]
        grid = [scored[d][method] for d in scored if d[1].startswith("grid")]
        crema = [scored[d][method] for d in scored if d[1].startswith("cremad")]
        cells = [f"{v:.3f}" for v in values]
        cells += [f"{np.mean(grid):.3f}", f"{min(grid):.3f}", f"{np.mean(crema):.3f}"]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    lines += ["", "Tuning drives (each learning clip driven by its own sound):", ""]
    lines += ["| method | " + " | ".join(_name(c) for _, c in tuning) + " |"]
    lines += ["|---" * (len(tuning) + 1) + "|"]
    for method in METHODS:
        cells = " | ".join(f"{tuning[d][method]:.3f}" for d in tuning)
        lines.append(f"| {method} | {cells} |")
    lines += ["", "Against the issue's acceptance:", ""]
    for method, (grid_mean, grid_low, crema_mean) in TARGETS.items():
        grid = [scored[d][method] for d in scored if d[1].startswith("grid")]
        crema = [scored[d][method] for d in scored if d[1].startswith("cremad")]
        parts = [f"GRID mean {np.mean(grid):.3f} (target {grid_mean})"]
        if grid_low is not None:
            parts.append(f"GRID lowest {min(grid):.3f} (target {grid_low})")
        parts.append(f"CREMA-D mean {np.mean(crema):.3f} (target {crema_mean})")
        lines.append(f"- {method}: " + ", ".join(parts))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    args = parser.parse_args(argv)
    if not all((args.data / rel).is_file() for rel in SENTENCES):
        print(f"experiments/other_voices.py: no data folder at {args.data}; nothing to measure")
        return 0
    from lipgl._io import atomic_write_text

    clips, learnt = load(args.data)
    lines = ["# Speech from other voices: measured leave-one-out", ""]
    lines += ["Made by `.venv/bin/python experiments/other_voices.py` (see its docstring)."]
    lines += [" ".join(__doc__.split("\n\n")[1].split()), ""]
    lines += page(score(DRIVES, clips, learnt), score(TUNING, clips, learnt))
    lines += ["", *WHAT_IT_SHOWS.splitlines()]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "other_voices.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
