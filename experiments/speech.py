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
from lipgl.drive.track import TrackDriver
from lipgl.geometry import Similarity
from lipgl.model.shape import ShapeModel
from lipgl.realface import landmarks as lm
from lipgl.realface.bases import select_bases
from lipgl.settings import Settings
from lipgl.speech.align import align, recognise
from lipgl.speech.audio import RATE, read_audio, rms_envelope
from lipgl.speech.driver import SpeechDriver
from lipgl.speech.learn import learn_visemes
from lipgl.speech.tts import synthesize_timed
from lipgl.speech.visemes import BILABIALS, LEAD_IN
from lipgl.synth import Synthesizer

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
DRIVES = [
    ("GRID s2", DATA / "grid/id2_vcd_swwp2s.mpg", "set white with p two soon",
     DATA / "grid/pwij3p.mpg", "place white in j three please"),
    ("CREMA-D 1001", DATA / "cremad/1001_DFA_NEU_XX.flv", "don't forget a jacket",
     DATA / "cremad/1001_DFA_HAP_XX.flv", "don't forget a jacket"),
]  # fmt: skip
# The other direction of each pair: extra checks, reported but outside the acceptance means.
CHECKS = [
    ("GRID s2, reversed", DATA / "grid/pwij3p.mpg", "place white in j three please",
     DATA / "grid/id2_vcd_swwp2s.mpg", "set white with p two soon"),
    ("CREMA-D 1001, reversed", DATA / "cremad/1001_DFA_HAP_XX.flv", "don't forget a jacket",
     DATA / "cremad/1001_DFA_NEU_XX.flv", "don't forget a jacket"),
]  # fmt: skip
METHODS = [
    "speech + transcript",
    "speech, audio only",
    "loudness",
    "step visemes",
    "step visemes, audio only",
    "video-driven",
    "speech + transcript, no lead-in",
    "speech, audio only, no loudness",
]
ABLATIONS = METHODS[-2:]  # this version's two changes taken out again: outside the acceptance
LAGS = range(-5, 6)  # frames the output is shifted by when its lag to the real clip is measured
INNER_RIGHT, INNER_LEFT = lm.SCHEME.index("lip_inner_right"), lm.SCHEME.index("lip_inner_left")


INTRO = """# Speech drives the face: measured

Made by `.venv/bin/python experiments/speech.py` (this page and `docs/speech_sheet.png`).

Same person, new sentence. Bases (6, chosen automatically: labels B0..B5) and the
viseme shapes (`lipgl visemes`: the clip's speech aligned to its transcript, its
lips tracked, shapes averaged per viseme, consonant class and phone, and the lips'
shape in the silence before the speech) are learnt from the first clip; the face is
then driven by the audio of a *different* clip of the same person, so no scored frame
is a base frame or a frame the visemes came from. The mouth is re-detected (mediapipe)
on the rendered output and compared with the mouth tracked on the real second clip,
frame by frame.

- opening: inner-lip gap / inter-ocular distance (IOD); width: inner-lip corners / IOD;
  r is the Pearson correlation over frames with the real clip's;
- mouth error: mean mouth-point distance after a similarity on the stable points, % IOD;
- bilabials closed: share of M/B/P phones (aligned to the true transcript) whose
  centre frame has an opening < 0.03 IOD; fps: rendering speed of the motion.
- Baselines, same bases, visemes and renderer: *loudness* (the RMS envelope moves the
  mouth along N -> A), *step visemes* (each phone's viseme held, no coarticulation:
  Rhubarb-style poses) on the transcript's aligned phones, and *step visemes, audio
  only* on the phones recognised from the audio (the same phones the audio-only drive
  gets), and *video-driven* (the lipgl fit to the real clip's tracked points: the
  upper bound).
- *opening r, points* and *width r, points*: the same correlations on the motion's own
  points (the shape model's reconstruction), before rendering and re-detection.
- *... no lead-in* and *... no loudness*: this version's two changes to the motion
  taken out again (the learnt lead-in shape; the loudness gain of audio-only drives),
  to show what each brings; outside the acceptance.

What was chosen on what (so that the scores below do not grade their own tuning):

- the dominance constants (`lipgl/speech/coarticulation.py`) and the loudness gain of
  audio-only drives (`LOUDNESS_GAIN` in `lipgl/speech/driver.py`, 0.2 of 0, 0.1, 0.2,
  0.3, 0.5) were chosen on the learning clips, each driven by its own audio and scored
  on its own tracked points (the constants in an earlier version, the gain in this one).
  A re-search of the dominance constants by coordinate descent, on those drives and
  once more on those plus the reversed checks below, raised the tuning drives' mean
  opening + width r by at most 0.04 and moved the scored drives' by -0.05 ... +0.03
  (tracked points); the constants were left as they were. That choice was made after
  seeing the scored drives' numbers, so it is no independent check.
- the pocketsphinx phone-recognition settings were searched the same way (phone LM
  weight 1, 2, 4, 6.5; context-independent or triphone phones; scored by frame-level
  viseme agreement with the learning clips' alignment): the best on the learning
  clips (weight 4) was worse on the scored clips and triphones are slower than real
  time on this machine, so the weight stays at pocketsphinx's allphone example (2),
  again a choice made with the scored numbers in view.
- the lead-in shape (the lips part to breathe in before speaking: open 0.05-0.18 IOD
  in the silence before the first word of all four shared clips, closed after the last)
  was found on the GRID learning clip driven by its own audio; it is learnt per person
  from the learning clip, like every other shape.
- the rounded-lip fallback for SH ZH CH JH R when the learning clip never says them
  (`CLASS_FALLBACKS` in `lipgl/speech/learn.py`) is textbook phonetics (English
  postalveolars and /r/ are labialised), but it was added after looking at the GRID
  drive, whose learning clip has none of them and whose scored clip narrows the lips
  at "j" and "three": **its gain there (width r ~0.66 -> ~0.77 on tracked points) was
  seen on a scored clip**, and no other drive lacks those classes, so it has no
  independent check here."""


LAG_TEXT = """## Audio-visual lag

The shift of the rendered output (speech + transcript) against the real clip that
maximises the opening correlation (searched over +-5 frames; +: the output lags). A
constant lead of the lips over the aligned phones would show here as a steady
negative lag."""


LIMITS = """What holds the scores back, as far as measured:

- *Timing is not it.* The lag that best lines the output up with the real clip is
  0 or one frame (table above); shifting all phone times by -40 ... +40 ms (20 ms
  steps) lowered the learning clips' own opening + width r (each driven by its own
  audio, on its tracked points), so no lead is applied.
- *The silences were.* Before this version the silence before the first word was the
  closed rest pose; all four clips part their lips there (to breathe in): compare the
  rows *speech + transcript* and *... no lead-in*.
  What is left of it is expression: CREMA-D's happy clip keeps its lips parted in a
  smile before and after the sentence (0.07-0.17 IOD), which the neutral learning clip
  never shows, so the drive cannot either (the step baseline shares this).
- *One learning clip of 2-3 s.* A phone said once gives its shape from one or two
  frames, in one context; a consonant class the clip never says has no shape of its
  own (GRID's learning clip has no L, R, SH-like sound: see the fallback above).
- *Rendering and re-detection.* Compare each row's scores with its *points* columns:
  the rendered output's are mostly a few hundredths lower; where a comparison is lost
  by less than that, the motion may still be the better one on its points.
- *Audio only* loses where the phone recogniser misses phones: it has no words to
  constrain it (CREMA-D "don't forget a jacket" is heard as "D OW V ER N EH IH JH AE
  HH EY"). A word recogniser (pocketsphinx's en-us LM) then aligned was tried: better
  on CREMA-D, worse on GRID (it hears a "the" in the in-breath), and 1.7-4.0 s for
  these 2-3 s clips on this shared machine (no 2x real time), so it is not used.
- *The loudness gain* of audio-only drives was nearly flat on the learning clips where
  it was chosen; here it helps the two drives above a little and costs the reversed
  checks a little (rows *speech, audio only* against *... no loudness*): within the
  noise of these few clips. It is kept as chosen, not re-chosen on these rows.
- *Other voices*: this page is one speaker's face driven by the same speaker's
  sound. Driven by other speakers' sound (leave-one-out over the shared clips) the
  openings follow less well; measured, with what was tried: [other_voices.md](other_voices.md)
  (`experiments/other_voices.py`)."""


CHECK_INTRO = """## Checks: the other direction

Each pair once more, learnt from the scored clip and driven by the audio of the
learning clip. Nothing was tuned on these either; they are outside the acceptance
means (the issue's drives are the two above)."""


ACCEPTANCE_NOTE = """The issue asks that both speech drives beat both baselines. For audio only, the
like-for-like step baseline is the one fed the same recognised phones (Rhubarb works
from the audio alone too); the step baseline fed the *transcript* has information
the audio-only drive lacks, and the last comparison row holds audio only against it
as the stricter reading."""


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
    heard = recognise(samples)
    no_lead = {k: v for k, v in visemes.items() if k != LEAD_IN}
    drivers = {
        "speech + transcript": SpeechDriver(truth_phones, fps, duration, visemes=visemes),
        "speech, audio only": SpeechDriver(heard, fps, duration, visemes=visemes, loudness=samples),
        "step visemes": SpeechDriver(truth_phones, fps, duration, visemes=visemes, model="step"),
        "step visemes, audio only": SpeechDriver(
            heard, fps, duration, visemes=visemes, model="step"
        ),
        "speech + transcript, no lead-in": SpeechDriver(
            truth_phones, fps, duration, visemes=no_lead
        ),
        "speech, audio only, no loudness": SpeechDriver(heard, fps, duration, visemes=visemes),
    }
    model = ShapeModel.from_baseset(bases)
    motions = {key: d.motion(bases) for key, d in drivers.items()}
    keys = KeyframeDriver([(0.0, visemes["N"]), (1.0, visemes["A"])], fps=1.0)
    closed, open_ = keys.key_coefficients(model)
    env = rms_envelope(samples, fps, count)
    env = np.clip(env / np.percentile(env, 95), 0, 1)
    motions["loudness"] = Motion(model, closed + env[:, None] * (open_ - closed), fps)
    rows, sheets, lag = {}, {}, None
    # the fit of the real clip's tracked points, as they are (the upper bound)
    motions["video-driven"] = TrackDriver(real_track.track, method="joint", align=True).motion(
        bases
    )
    with Synthesizer(bases, settings=Settings(method="joint", power=3.0)) as synth:
        real_open, real_width = _measures(real)
        times = np.arange(count) / fps
        bilabial = [p for p in truth_phones if p.label in BILABIALS]
        for method in METHODS:
            motion = motions[method]
            coeffs = motion.coeffs[:count]
            if len(coeffs) < count:
                coeffs = np.vstack([coeffs, np.repeat(coeffs[-1:], count - len(coeffs), 0)])
            start = time.perf_counter()
            frames = list(synth.frames(Motion(motion.model, coeffs, fps)))
            seconds = time.perf_counter() - start
            found = _detect(frames)
            opening, width = _measures(found)
            closed_share = np.mean([
                opening[int(np.argmin(np.abs(times - p.centre)))] < 0.03 for p in bilabial
            ]) if bilabial else float("nan")  # fmt: skip
            # the motion's own points too: what rendering and re-detection take away
            point_open, point_width = _measures(motion.model.reconstruct(coeffs))
            rows[method] = (
                _corr(opening, real_open), _corr(width, real_width),
                _mouth_error(found, real), 100 * closed_share, count / seconds,
                _corr(point_open, real_open), _corr(point_width, real_width),
            )  # fmt: skip
            sheets[method] = frames
            if method == "speech + transcript":
                lag = _best_lag(opening, real_open) / fps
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
    return rows, 100 * real_closed, (real_frames, sheets, box), len(samples) / RATE, lag


def _best_lag(output: np.ndarray, real: np.ndarray) -> int:
    """Frames by which the output's opening trails the real one's most alike (+: it lags)."""

    def shifted(k: int) -> float:
        a, b = (output[k:], real[: len(real) - k]) if k >= 0 else (output[:k], real[-k:])
        return _corr(a, b)

    return max(LAGS, key=shifted)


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

    # Each speech method against the loudness baseline and the step baseline of its own
    # input (the transcript's phones, or the phones recognised from the audio alone);
    # audio only is also held against the step baseline that has the transcript.
    pairs = [
        ("speech + transcript", ("loudness", "step visemes")),
        ("speech, audio only", ("loudness", "step visemes, audio only")),
        ("speech, audio only", ("step visemes",)),
    ]
    beats = []
    for name, rows in per_drive:
        for row, (method, bases) in enumerate(pairs):
            for base in bases:
                for i, what in ((0, "opening"), (1, "width")):
                    won = rows[method][i] > rows[base][i]
                    beats.append((row, won, f"{name}: {method} vs {base} ({what})"))

    def count(rows_wanted) -> tuple[str, list[str]]:
        chosen = [b for b in beats if b[0] in rows_wanted]
        lost = [text for _, won, text in chosen if not won]
        return f"{len(chosen) - len(lost)} of {len(chosen)} comparisons", lost

    fair, fair_lost = count({0, 1})
    strict, strict_lost = count({2})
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
        "| both beat both baselines on every drive (opening and width), each against the "
        f"step baseline of its own input | {fair} | {verdict(not fair_lost)} |",
        "| ... and audio only also against the step baseline fed the transcript | "
        f"{strict} | {verdict(not strict_lost)} |",
        f"| >= 90 % of bilabial phones closed | {np.mean(closed):.0f} % (drives with bilabials) | "
        f"{verdict(np.mean(closed) >= 90)} |",
        "",
        "Comparisons lost: " + ("; ".join(fair_lost + strict_lost) or "none") + ".",
        "",
        ACCEPTANCE_NOTE,
        "",
    ]


def _drive_section(name, learn_clip, clip, text, rows, real_closed, seconds) -> list[str]:
    lines = [
        f"## {name}: learn from `{learn_clip.name}`, drive from the audio of `{clip.name}`",
        "",
        f'Transcript: "{text}" ({seconds:.2f} s). The real clip\'s own mouth is closed at '
        f"{_share(real_closed)} % of its bilabials by the same test.",
        "",
        "| method | opening r | width r | mouth error % IOD | bilabials closed % | fps "
        "| opening r, points | width r, points |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method, (o, w, e, c, f, po, pw) in rows.items():
        lines.append(
            f"| {method} | {o:.3f} | {w:.3f} | {e:.2f} | {_share(c)} | {f:.0f} "
            f"| {po:.3f} | {pw:.3f} |"
        )
    return lines + [""]


def _means_table(means) -> list[str]:
    lines = ["| method | opening r | width r | bilabials closed % |", "|---|---|---|---|"]
    for method, values in means.items():
        o, w, c = np.nanmean(np.array(values), axis=0)
        lines.append(f"| {method} | {o:.3f} | {w:.3f} | {_share(c)} |")
    return lines + [""]


def main() -> int:
    if not DATA.is_dir():
        print(
            "experiments/speech.py: ../shared/data is absent; nothing to measure", file=sys.stderr
        )
        return 0
    lines = INTRO.splitlines() + [""]
    sheet_parts = []
    means = {m: [] for m in METHODS}
    check_means = {m: [] for m in METHODS}
    per_drive, lags, check_lines = [], [], []
    for drive in DRIVES + CHECKS:
        name, learn_clip, learn_text, clip, text = drive
        rows, real_closed, (real_frames, sheets, box), seconds, lag = run_drive(*drive)
        section = _drive_section(name, learn_clip, clip, text, rows, real_closed, seconds)
        scored = drive in DRIVES
        for method, (o, w, _, c, *_) in rows.items():
            (means if scored else check_means)[method].append((o, w, c))
        lags.append((name, lag))
        if scored:
            lines += section
            per_drive.append((name, rows))
            sheet_parts.append(_sheet(name, real_frames, sheets, box))
        else:
            check_lines += section
    lines += ["## Means over the drives", ""]
    lines += _means_table(means)
    lines += _acceptance(means, per_drive)
    lines += CHECK_INTRO.splitlines() + [""] + check_lines
    lines += ["Means over the reversed drives:", ""] + _means_table(check_means)
    lines += LAG_TEXT.splitlines() + ["", "| drive | lag ms |", "|---|---|"]
    lines += [f"| {name} | {1000 * lag:+.0f} |" for name, lag in lags] + [""]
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
