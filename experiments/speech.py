"""Speech drives the face, measured: writes docs/speech.md (and docs/speech_sheet.png).

Same person, new sentence: visemes and bases are learnt from one clip and the
face is driven by the AUDIO of a different clip of the same person, so no scored
frame is a base frame. Scores compare the mouth re-detected on the output with
the mouth tracked on the real clip.

    .venv/bin/python experiments/speech.py
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from lipgl import video
from lipgl._io import atomic_write, atomic_write_text
from lipgl.drive.base import Motion
from lipgl.drive.keyframe import KeyframeDriver
from lipgl.geometry import Similarity
from lipgl.model.shape import ShapeModel
from lipgl.realface import landmarks as lm
from lipgl.realface.bases import select_bases
from lipgl.speech.align import align, recognise
from lipgl.speech.audio import RATE, read_audio, rms_envelope
from lipgl.speech.driver import SpeechDriver
from lipgl.speech.learn import learn_visemes
from lipgl.speech.tts import synthesize_timed
from lipgl.speech.visemes import BILABIALS
from lipgl.synth import Synthesizer

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
DRIVES = [
    ("GRID s2", DATA / "grid/id2_vcd_swwp2s.mpg", "set white with p two soon",
     DATA / "grid/pwij3p.mpg", "place white in j three please"),
    ("CREMA-D 1001", DATA / "cremad/1001_DFA_NEU_XX.flv", "don't forget a jacket",
     DATA / "cremad/1001_DFA_HAP_XX.flv", "don't forget a jacket"),
]  # fmt: skip
METHODS = ["speech + transcript", "speech, audio only", "loudness", "step visemes", "video-driven"]
INNER_RIGHT, INNER_LEFT = lm.SCHEME.index("lip_inner_right"), lm.SCHEME.index("lip_inner_left")


INTRO = """# Speech drives the face: measured

Made by `.venv/bin/python experiments/speech.py` (this page and `docs/speech_sheet.png`).

Same person, new sentence. Bases (6, chosen automatically: labels B0..B5) and the
viseme shapes (`lipgl visemes`: the clip's speech aligned to its transcript, its
lips tracked, shapes averaged per viseme, consonant class and phone) are learnt from the
first clip; the face is then driven by the audio of a *different* clip of the same
person, so no scored frame is a base frame or a frame the visemes came from. The
mouth is re-detected (mediapipe) on the rendered output and compared with the mouth
tracked on the real second clip, frame by frame.

- opening: inner-lip gap / inter-ocular distance (IOD); width: inner-lip corners / IOD;
  r is the Pearson correlation over frames with the real clip's;
- mouth error: mean mouth-point distance after a similarity on the stable points, % IOD;
- bilabials closed: share of M/B/P phones (aligned to the true transcript) whose
  centre frame has an opening < 0.03 IOD; fps: rendering speed of the motion.
- Baselines, same bases and renderer: *loudness* (the RMS envelope moves the mouth
  along N -> A), *step visemes* (each phone's viseme held, no coarticulation), and
  *video-driven* (the lipgl fit to the real clip's tracked points: the upper bound).
- The dominance constants (`lipgl/speech/coarticulation.py`) were chosen on the
  learning clips (each driven by its own audio, scored on its tracked points), never
  on the scored clips."""


LIMITS = """What holds the scores back, as far as measured: the motion is a blend of shapes
averaged over a 2-3 s learning clip (a phone said once gives its shape from one or two
frames), so an expression the learning clip lacks (CREMA-D's happy smile, driven from
its neutral clip) cannot appear, and the same viseme is the same shape in every word.
Even the learning clips' own speech, driven through the same model and scored on their
own tracked points (how the dominance constants were chosen), reaches only opening r
~0.68 and width r ~0.83 on the points, so more tuning of the constants would not close
the gap; longer learning clips (more phones, said more than once) or a learned mapping
from audio to shape might. Audio-only drives lose where the
phone recogniser misses phones (it has no words to constrain it)."""


BENCHMARK = """## Speed

`benchmarks/speech.py` (its numbers: `benchmarks/results/speech.json`) times speech ->
MP4 at 512x512 on the demo face, everything included (speech made and timed, motion,
one GL pass per frame, H.264 + AAC), against the length of the speech."""


def _measures(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    iod = lm.inter_ocular(points)
    width = np.linalg.norm(points[:, INNER_LEFT] - points[:, INNER_RIGHT], axis=-1)
    return lm.mouth_opening(points) / iod, width / iod


def _detect(frames: list[np.ndarray]) -> np.ndarray:
    out, last = [], None
    for frame in frames:
        found = lm.detect_landmarks(frame)
        last = found if found is not None else last
        out.append(last if last is not None else np.full((lm.SCHEME.n, 2), np.nan))
    return np.stack(out)


def _mouth_error(a: np.ndarray, b: np.ndarray) -> float:
    """Mean mouth-point distance after a similarity on the stable points, in % of the IOD."""
    errors = []
    stable, mouth = list(lm.STABLE), list(lm.MOUTH)
    for p, q in zip(a, b, strict=True):
        if not (np.isfinite(p).all() and np.isfinite(q).all()):
            continue
        moved = Similarity.from_points(p[stable], q[stable])(p)
        d = np.linalg.norm(moved[mouth] - q[mouth], axis=-1).mean()
        errors.append(100 * d / lm.inter_ocular(q[None])[0])
    return float(np.mean(errors))


def _corr(a, b) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def run_drive(name, learn_clip, learn_text, clip, text):
    selection = select_bases(learn_clip, m=6)
    bases = selection.baseset
    visemes = learn_visemes(learn_clip, bases, learn_text)
    real_track = lm.track_video(clip)
    real = real_track.points
    fps, count = float(real_track.track.fps), len(real)
    samples = read_audio(clip)
    truth_phones, _ = align(samples, text)
    duration = count / fps
    drivers = {
        "speech + transcript": SpeechDriver(truth_phones, fps, duration, visemes=visemes),
        "speech, audio only": SpeechDriver(recognise(samples), fps, duration, visemes=visemes),
        "step visemes": SpeechDriver(truth_phones, fps, duration, visemes=visemes, model="step"),
    }
    model = ShapeModel.from_baseset(bases)
    motions = {key: d.motion(bases) for key, d in drivers.items()}
    keys = KeyframeDriver([(0.0, visemes["N"]), (1.0, visemes["A"])], fps=1.0)
    closed, open_ = keys.key_coefficients(model)
    env = rms_envelope(samples, fps, count)
    env = np.clip(env / np.percentile(env, 95), 0, 1)
    motions["loudness"] = Motion(model, closed + env[:, None] * (open_ - closed), fps)
    rows, sheets = {}, {}
    with Synthesizer(bases, method="joint", power=3.0, align=True) as synth:
        motions["video-driven"] = synth.motion(real_track.track)  # the fit (upper bound)
        real_open, real_width = _measures(real)
        times = np.arange(count) / fps
        bilabial = [p for p in truth_phones if p.label in BILABIALS]
        for method in METHODS:
            motion = motions[method]
            coeffs = motion.coeffs[:count]
            if len(coeffs) < count:
                coeffs = np.vstack([coeffs, np.repeat(coeffs[-1:], count - len(coeffs), 0)])
            start = time.perf_counter()
            frames = list(synth.render_motion(Motion(motion.model, coeffs, fps)))
            seconds = time.perf_counter() - start
            found = _detect(frames)
            opening, width = _measures(found)
            closed_share = np.mean([
                opening[int(np.argmin(np.abs(times - p.centre)))] < 0.03 for p in bilabial
            ]) if bilabial else float("nan")  # fmt: skip
            rows[method] = (
                _corr(opening, real_open), _corr(width, real_width),
                _mouth_error(found, real), 100 * closed_share, count / seconds,
            )  # fmt: skip
            sheets[method] = frames
        real_closed = np.mean([
            real_open[int(np.argmin(np.abs(times - p.centre)))] < 0.03 for p in bilabial
        ]) if bilabial else float("nan")  # fmt: skip
    real_frames = []
    for i, frame in enumerate(video.read_frames(clip)):
        real_frames.append(frame)
        if i + 1 >= count:
            break
    # The sheet shows the lower face: the box of the real clip's mean jaw, lips and nose.
    mean = real.mean(axis=0)
    (x0, y0), (x1, y1) = mean.min(axis=0), mean.max(axis=0)
    pad = 0.15 * (x1 - x0)
    box = (int(max(x0 - pad, 0)), int(max(y0 - pad, 0)), int(x1 + pad), int(y1 + pad))
    return rows, 100 * real_closed, (real_frames, sheets, box), len(samples) / RATE


def _sheet(name, real_frames, sheets, box, picks=4) -> np.ndarray:
    idx = np.linspace(len(real_frames) * 0.2, len(real_frames) * 0.8, picks).astype(int)
    rows = []
    x0, y0, x1, y1 = box
    for i in idx:
        tiles = [real_frames[i], sheets["speech + transcript"][i], sheets["video-driven"][i]]
        tiles = [t[y0:y1, x0:x1] for t in tiles]
        h = min(t.shape[0] for t in tiles)
        rows.append(
            np.hstack(
                [
                    np.asarray(Image.fromarray(t).resize((t.shape[1] * h // t.shape[0], h)))
                    for t in tiles
                ]
            )
        )
    w = min(r.shape[1] for r in rows)
    return np.vstack([r[:, :w] for r in rows])


SENTENCES = [
    "hello, how are you",
    "place white in j three please",
    "don't forget a jacket",
    "I am a face made of six photographs, and I can say anything you type.",
]


def _text_timing() -> list[str]:
    """How far a pocketsphinx alignment of espeak-ng's WAV falls from espeak-ng's own times."""
    lines = [
        "## Text: espeak-ng's own phone times or an alignment of its WAV",
        "",
        "espeak-ng's phoneme events give the times of the phones it synthesised, exactly;",
        "aligning the same WAV to the text with pocketsphinx gives other times. Per",
        "sentence: the distance from each aligned phone boundary to the nearest espeak-ng",
        "boundary (ms). `lipgl speak --text` uses espeak-ng's times (no alignment to pay).",
        "",
        "| sentence | boundaries | mean ms | median ms | 90th pct ms |",
        "|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as work:
        for i, sentence in enumerate(SENTENCES):
            path, events = synthesize_timed(sentence, Path(work) / f"{i}.wav")
            aligned, _ = align(read_audio(path), sentence)
            ours = np.array([p.start for p in events[1:]])
            theirs = np.array([p.start for p in aligned[1:]])
            gaps = 1000 * np.min(np.abs(theirs[:, None] - ours[None, :]), axis=1)
            lines.append(
                f"| {sentence} | {len(theirs)} | {gaps.mean():.0f} | {np.median(gaps):.0f} | "
                f"{np.percentile(gaps, 90):.0f} |"
            )
    return lines + [""]


def _share(value: float) -> str:
    return "n/a (no M/B/P)" if not np.isfinite(value) else f"{value:.0f}"


def _benchmark_table() -> list[str]:
    path = ROOT / "benchmarks/results/speech.json"
    if not path.is_file():
        return ["(no benchmark results yet: run benchmarks/speech.py)", ""]
    doc = json.loads(path.read_text())
    lines = ["| run | speech s | wall s | x real time |", "|---|---|---|---|"]
    for run in doc["runs"]:
        speech, wall, rate = run["speech_s"], run["wall_s"], run["x_real_time"]
        lines.append(f"| {run['run']} | {speech:.2f} | {wall:.2f} | {rate:.2f} |")
    load = ", ".join(f"{x:.2f}" for x in doc["load_average_before"])
    return lines + ["", f"Load average before the run: {load} (2 cores, shared).", ""]


def _acceptance(means, per_drive) -> list[str]:
    """The issue's acceptance figures, met or not, as measured above (no re-scoring)."""
    m = {k: np.nanmean(np.array(v), axis=0) for k, v in means.items()}

    def verdict(ok) -> str:
        return "met" if ok else "**not met**"

    beats = []
    for name, rows in per_drive:
        for method in ("speech + transcript", "speech, audio only"):
            for base in ("loudness", "step visemes"):
                for i, what in ((0, "opening"), (1, "width")):
                    beats.append((rows[method][i] > rows[base][i], name, method, base, what))
    lost = [f"{n}: {m_} vs {b} ({w})" for ok, n, m_, b, w in beats if not ok]
    closed = [v[2] for v in means["speech + transcript"] if np.isfinite(v[2])]
    return [
        "## Acceptance, as measured",
        "",
        "| target | measured | |",
        "|---|---|---|",
        f"| mean opening r with transcript >= 0.8 | {m['speech + transcript'][0]:.3f} | "
        f"{verdict(m['speech + transcript'][0] >= 0.8)} |",
        f"| mean width r with transcript >= 0.7 | {m['speech + transcript'][1]:.3f} | "
        f"{verdict(m['speech + transcript'][1] >= 0.7)} |",
        f"| mean opening r audio only >= 0.75 | {m['speech, audio only'][0]:.3f} | "
        f"{verdict(m['speech, audio only'][0] >= 0.75)} |",
        f"| both beat both baselines on every drive (opening and width) | "
        f"{len(beats) - len(lost)} of {len(beats)} comparisons | {verdict(not lost)} |",
        f"| >= 90 % of bilabial phones closed | {np.mean(closed):.0f} % (drives with bilabials) | "
        f"{verdict(np.mean(closed) >= 90)} |",
        "",
        "Comparisons lost: " + ("; ".join(lost) if lost else "none") + ".",
        "",
    ]


def main() -> int:
    if not DATA.is_dir():
        print(
            "experiments/speech.py: ../shared/data is absent; nothing to measure", file=sys.stderr
        )
        return 0
    lines = INTRO.splitlines() + [""]
    sheet_parts = []
    means = {m: [] for m in METHODS}
    per_drive = []
    for name, learn_clip, learn_text, clip, text in DRIVES:
        rows, real_closed, (real_frames, sheets, box), seconds = run_drive(
            name, learn_clip, learn_text, clip, text
        )
        lines += [
            f"## {name}: learn from `{learn_clip.name}`, drive from the audio of `{clip.name}`",
            "",
            f'Transcript: "{text}" ({seconds:.2f} s). The real clip\'s own mouth is closed at '
            f"{_share(real_closed)} % of its bilabials by the same test.",
            "",
            "| method | opening r | width r | mouth error % IOD | bilabials closed % | fps |",
            "|---|---|---|---|---|---|",
        ]
        for method, (o, w, e, c, f) in rows.items():
            lines.append(f"| {method} | {o:.3f} | {w:.3f} | {e:.2f} | {_share(c)} | {f:.0f} |")
            means[method].append((o, w, c))
        lines.append("")
        per_drive.append((name, rows))
        sheet_parts.append(_sheet(name, real_frames, sheets, box))
    lines += [
        "## Means over the drives",
        "",
        "| method | opening r | width r | bilabials closed % |",
        "|---|---|---|---|",
    ]
    for method, values in means.items():
        o, w, c = np.nanmean(np.array(values), axis=0)
        lines.append(f"| {method} | {o:.3f} | {w:.3f} | {_share(c)} |")
    lines.append("")
    lines += _acceptance(means, per_drive)
    lines += LIMITS.splitlines() + [""]
    lines += _text_timing()
    lines += BENCHMARK.splitlines() + [""] + _benchmark_table()
    width = min(p.shape[1] for p in sheet_parts)  # each drive's rows scaled to one width
    sheet = np.vstack([
        np.asarray(Image.fromarray(p).resize((width, p.shape[0] * width // p.shape[1])))
        for p in sheet_parts
    ])  # fmt: skip
    atomic_write(
        ROOT / "docs/speech_sheet.png", lambda t: Image.fromarray(sheet).save(t, format="PNG")
    )
    lines += [
        "Contact sheet, each row: real | speech-driven (with transcript) | video-driven:",
        "",
        "![sheet](speech_sheet.png)",
        "",
    ]
    atomic_write_text(ROOT / "docs/speech.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
