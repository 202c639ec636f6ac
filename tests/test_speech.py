"""lipgl.speech: maps, coarticulation, cues, romaji, errors, and `lipgl speak` end to end."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from lipgl.cli.main import main
from lipgl.model.baseset import BaseSet
from lipgl.speech import Phone, SpeechDriver, SpeechError
from lipgl.speech.coarticulation import Segment, dominance_curve
from lipgl.speech.cues import phones_to_cues, read_cues, write_cues
from lipgl.speech.phones import normalise_text
from lipgl.speech.romaji import morae, romaji_phones
from lipgl.speech.visemes import load_map, target_keys, viseme_of

ROOT = Path(__file__).resolve().parents[1]
FACE = ROOT / "assets" / "demo" / "face_a"
GRID = ROOT.parent / "shared" / "data" / "grid"


def _phones(*spec):
    out, t = [], 0.0
    for label, length in spec:
        out.append(Phone(label, t, t + length))
        t += length
    return out


def test_default_map_vowels_closures_and_neighbours():
    assert viseme_of("AA") == "A" and viseme_of("IY") == "I" and viseme_of("UW") == "U"
    assert viseme_of("EH") == "E" and viseme_of("OW") == "O"
    assert all(viseme_of(p) == "N" for p in ("M", "B", "P", "SIL"))
    assert viseme_of("T") is None and viseme_of("S") is None  # neighbours' shapes
    with pytest.raises(SpeechError, match="no entry for 'QQ'"):
        viseme_of("QQ")


def test_map_file_and_missing_labels(tmp_path):
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"AA": "X1", "M": None}))
    assert load_map(path) == {"AA": "X1", "M": None}
    path.write_text(json.dumps({"AA": 3}))
    with pytest.raises(SpeechError, match="'AA' maps to 3"):
        load_map(path)
    baseset = BaseSet.load(FACE)
    with pytest.raises(SpeechError, match=r"no base labelled \['X1'\].*lipgl visemes"):
        target_keys(baseset, {"AA": "X1"})


def test_coarticulation_is_continuous_and_closures_close():
    targets = np.array([[0.0], [10.0], [5.0]])  # N (closed), A (open), U
    segments = [
        Segment(0.0, 0.2, 0, "silence"),
        Segment(0.2, 0.4, 1, "vowel"),
        Segment(0.4, 0.46, 0, "closure"),
        Segment(0.46, 0.7, 2, "vowel"),
        Segment(0.7, 1.0, 0, "silence"),
    ]
    times = np.arange(0, 1.0, 0.01)
    curve = dominance_curve(segments, targets, times)[:, 0]
    assert np.abs(np.diff(curve)).max() < 2.5  # no jumps at 100 fps
    assert curve[np.argmin(np.abs(times - 0.43))] == 0.0  # the lips meet
    assert curve[np.argmin(np.abs(times - 0.3))] > 6.0  # the vowel is approached (undershoot)
    assert curve[np.argmin(np.abs(times - 0.95))] < 0.5  # rest pose in the silence
    # anticipation: the open vowel shows before it starts
    assert curve[np.argmin(np.abs(times - 0.17))] > 0.5


def test_speech_driver_on_the_demo_face():
    baseset = BaseSet.load(FACE)
    phones = _phones(
        ("SIL", 0.2), ("HH", 0.05), ("AA", 0.2), ("M", 0.08), ("IY", 0.2), ("SIL", 0.3)
    )
    motion = SpeechDriver(phones, fps=25.0).motion(baseset)
    assert motion.T == round(phones[-1].end * 25)
    closed = motion.model.from_base_weights(np.eye(baseset.m)[baseset.index("N")])
    centre = int(round(phones[3].centre * 25))
    assert np.allclose(motion.coeffs[centre], closed)
    step = SpeechDriver(phones, fps=25.0, model="step").motion(baseset)
    assert step.T == motion.T


def test_rhubarb_round_trip(tmp_path):
    phones = _phones(("SIL", 0.2), ("M", 0.1), ("AA", 0.2), ("UW", 0.2), ("SIL", 0.1))
    cues = phones_to_cues(phones, "rhubarb")
    assert [c.label for c in cues] == ["X", "A", "D", "F", "X"]
    for name, fmt in (("c.tsv", "tsv"), ("c.json", "json"), ("c.xml", "xml")):
        write_cues(tmp_path / name, cues)
        back, found = read_cues(tmp_path / name)
        assert found == fmt
        assert [c.label for c in back] == [c.label for c in cues]
        assert np.allclose([c.start for c in back], [c.start for c in cues], atol=0.006)
    lipgl_cues = phones_to_cues(_phones(("SIL", 0.1), ("T", 0.1), ("AA", 0.2)), "lipgl")
    assert [c.label for c in lipgl_cues] == ["N", "A"]


def test_bad_cue_files(tmp_path, capsys):
    path = tmp_path / "bad.tsv"
    path.write_text("0.00\tX\n0.50\tA\n0.30\tD\n")
    with pytest.raises(SpeechError, match="out of order"):
        read_cues(path)
    path.write_text("0.00\tQ\n0.50\tX\n")
    out = tmp_path / "o.mp4"
    assert main(["speak", str(FACE), "--cues", str(path), "-o", str(out), "-q"]) == 1
    assert not out.exists()
    err = capsys.readouterr().err
    assert "bad.tsv: unknown cue label(s) ['Q']" in err and len(err.strip().splitlines()) == 1
    # unreadable audio: one line naming the file
    noise = tmp_path / "noise.wav"
    noise.write_bytes(b"RIFF not really a wave file" * 20)
    assert main(["speak", str(FACE), "--audio", str(noise), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "noise.wav" in err and "cannot decode" in err and len(err.strip().splitlines()) == 1


def test_text_normalisation_and_romaji():
    assert normalise_text("Hello, 42 cats! Don't.") == ["hello", "forty", "two", "cats", "don't"]
    with pytest.raises(SpeechError, match="empty"):
        normalise_text(" ,.! ")
    assert morae("konnichiwa") == ["ko", "n", "ni", "chi", "wa"]
    phones = romaji_phones("konnichiwa", 0.0, 1.0)
    assert phones[-1].end == pytest.approx(1.0) and "NN" in [p.label for p in phones]
    with pytest.raises(SpeechError, match="not a romaji mora"):
        morae("xq")


def test_cues_drive_a_silent_video(tmp_path):
    path = tmp_path / "cues.tsv"
    path.write_text("0.0 0.2 N\n0.2 0.5 A\n0.5 0.8 O\n")
    out = tmp_path / "cues.mp4"
    assert main(["speak", str(FACE), "--cues", str(path), "-o", str(out), "-q"]) == 0
    assert out.stat().st_size > 0


needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng missing")
needs_speech = pytest.mark.skipif(
    importlib.util.find_spec("pocketsphinx") is None,
    reason="the speech extra (pocketsphinx) is not installed",
)


@needs_espeak
@needs_speech
@pytest.mark.parametrize(
    "args", [["--text", "hello, how are you"], ["--text", "konnichiwa", "--lang", "ja"]]
)
def test_speak_text_end_to_end(tmp_path, args):
    from lipgl.video import probe

    out = tmp_path / "say.mp4"
    assert main(["speak", str(FACE), *args, "-o", str(out), "-q"]) == 0
    info = probe(out)
    assert info["codec"] == "h264" and info["audio_codec"] == "aac"
    assert abs(info["audio_duration"] - info["duration"]) <= 1.0 / info["fps"] + 1e-6


@needs_speech
def test_bad_speech_inputs(tmp_path, capsys):
    silent = tmp_path / "silent.wav"
    import wave

    with wave.open(str(silent), "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(16000)
        w.writeframes(b"\0\0" * 16000)
    out = tmp_path / "o.mp4"
    assert main(["speak", str(FACE), "--audio", str(silent), "-o", str(out)]) == 1
    assert "is silent" in capsys.readouterr().err
    assert main(["speak", str(FACE), "--text", " ... ", "-o", str(out)]) == 1
    assert "empty" in capsys.readouterr().err
    assert not out.exists()


@needs_speech
@pytest.mark.skipif(not GRID.is_dir(), reason="../shared/data is absent: no GRID clip to align")
@pytest.mark.parametrize("words", ["", "   ", " ,. "])
def test_an_empty_transcript_is_refused_like_a_blank_one(tmp_path, capsys, words):
    # "" used to run audio-only without a word, while "   " was refused
    clip = str(GRID / "id2_vcd_swwp2s.mpg")
    for args in (["speak", str(FACE), "--audio", clip], ["cues", clip]):
        out = tmp_path / ("o.mp4" if args[0] == "speak" else "o.tsv")
        assert main([*args, "--transcript", words, "-o", str(out)]) == 1, args
        err = capsys.readouterr().err
        assert err.endswith("is empty: it holds no words to say\n"), err
        assert not out.exists()
    # with --text, any --transcript (even an empty one) is refused: --text makes its own audio
    out = tmp_path / "t.mp4"
    assert main(["speak", str(FACE), "--text", "hello", "--transcript", "", "-o", str(out)]) == 1
    assert "--text makes its own audio" in capsys.readouterr().err


@needs_speech
@pytest.mark.skipif(not GRID.is_dir(), reason="../shared/data is absent: no GRID clip to align")
def test_alignment_matches_grid_align_file():
    from lipgl.speech.align import align
    from lipgl.speech.audio import read_audio

    samples = read_audio(GRID / "id2_vcd_swwp2s.mpg")
    _, words = align(samples, "set white with p two soon")
    truth = []
    for line in (GRID / "swwp2s.align").read_text().split("\n"):
        if line.strip() and line.split()[2] != "sil":
            start, end, word = line.split()
            truth.append((word, int(start) / 25000.0, int(end) / 25000.0))
    assert [w for w, _, _ in words] == [w for w, _, _ in truth]
    for (_, s, e), (_, ts, te) in zip(words, truth, strict=True):
        assert abs(s - ts) < 0.08 and abs(e - te) < 0.08
    with pytest.raises(SpeechError, match="not in the pronouncing dictionary"):
        align(samples, "set white zqxjv")


#: CMUdict pronunciations of the GRID sentence's words (pocketsphinx's en-us dictionary
#: has both variants of "white").
GRID_PRONUNCIATIONS = {
    "set": [("S", "EH", "T")],
    "white": [("W", "AY", "T"), ("HH", "W", "AY", "T")],
    "with": [("W", "IH", "TH"), ("W", "IH", "DH")],
    "p": [("P", "IY")],
    "two": [("T", "UW")],
    "soon": [("S", "UW", "N")],
}


@needs_speech
@pytest.mark.skipif(not GRID.is_dir(), reason="../shared/data is absent: no GRID clip to align")
def test_aligned_phones_tile_each_word_of_the_grid_clip() -> None:
    """Phone times, not only word times: each word's phones span it to the 10 ms frame.

    GRID's hand-checked .align gives word times only (1/25000 s: 1/1000 of a 25 fps
    frame), and the aligner's words differ from them by up to 50 ms, so a 10 ms shift
    of the phones cannot be seen against .align alone. Against the aligner's own word
    times it can: the phones come from the same alignment, so a word's first phone
    starts on the word's start and its last ends on the word's end (exactly, in 10 ms
    frames); the words themselves are held to .align as the test above does.
    """
    from lipgl.speech.align import align
    from lipgl.speech.audio import RATE, read_audio

    samples = read_audio(GRID / "id2_vcd_swwp2s.mpg")
    phones, words = align(samples, "set white with p two soon")
    frame = 0.01
    assert phones[0].start == 0.0 and phones[-1].end == pytest.approx(len(samples) / RATE)
    for before, after in zip(phones, phones[1:], strict=False):
        assert after.start == pytest.approx(before.end, abs=1e-9)  # no gap, no overlap
    truth = {}
    for line in (GRID / "swwp2s.align").read_text().split("\n"):
        if line.strip() and line.split()[2] != "sil":
            start, end, word = line.split()
            truth[word] = (int(start) / 25000.0, int(end) / 25000.0)
    assert [w for w, _, _ in words] == list(truth)
    for word, start, end in words:
        inside = [p for p in phones if start - frame / 2 <= p.start < end - frame / 2]
        assert inside, f"no phone starts inside {word!r} ({start:.2f}-{end:.2f} s)"
        assert inside[0].start == pytest.approx(start, abs=frame / 2), (word, inside)
        assert inside[-1].end == pytest.approx(end, abs=frame / 2), (word, inside)
        assert tuple(p.label for p in inside) in GRID_PRONUNCIATIONS[word], (word, inside)
        assert all(p.duration >= frame - 1e-9 for p in inside)
        ts, te = truth[word]
        assert abs(inside[0].start - ts) < 0.08 and abs(inside[-1].end - te) < 0.08, word
    # Before the first word and after the last: silence, on the words' own boundaries.
    assert phones[0].label == "SIL" and phones[0].end == pytest.approx(words[0][1], abs=1e-9)
    assert phones[-1].label == "SIL" and phones[-1].start == pytest.approx(words[-1][2], abs=1e-9)


def test_visemes_refuse_another_landmark_scheme():
    from lipgl.speech.learn import learn_visemes

    # the demo face has its own 30-point scheme: learning mediapipe shapes for it is refused
    with pytest.raises(Exception, match="scheme"):
        learn_visemes(FACE / "A.png", BaseSet.load(FACE))


@needs_speech
@pytest.mark.skipif(not GRID.is_dir(), reason="../shared/data is absent: no GRID clip to align")
def test_a_transcript_that_does_not_fit_is_refused():
    from lipgl.speech.align import align
    from lipgl.speech.audio import read_audio

    samples = read_audio(GRID / "id2_vcd_swwp2s.mpg")
    with pytest.raises(SpeechError, match="does not match the audio.*audio alone"):
        align(samples, "the quick brown fox jumps over the lazy dog again and again and again")


def test_lead_in_silence_takes_its_learned_shape():
    from lipgl.speech.driver import segments_for
    from lipgl.speech.learn import lead_in_shape
    from lipgl.speech.visemes import LEAD_IN, learned_map

    phones = _phones(("SIL", 0.4), ("AA", 0.2), ("SIL", 0.2), ("IY", 0.2), ("SIL", 0.4))
    # learning: the frames before the first phone (0 .. 0.4 s at 10 fps), and only those
    points = np.zeros((14, 3, 2))
    points[:4] = 1.0
    points[4:] = 7.0
    assert np.allclose(lead_in_shape(phones, points, 10.0), 1.0)
    at_once = _phones(("AA", 0.6), ("SIL", 0.8))
    assert lead_in_shape(at_once, points, 10.0) is None  # the speech starts at once
    # speaking: only the silence before speech takes it; later silences keep the rest pose N
    mapping = learned_map({LEAD_IN: np.zeros((3, 2))})
    segments, targets = segments_for(phones, mapping)
    assert [targets[s.target] for s in segments] == [LEAD_IN, "A", "N", "I", "N"]
    assert segments[0].kind == "silence"
    segments, targets = segments_for(phones, learned_map(None))
    assert targets[segments[0].target] == "N"  # no learned lead-in: the rest pose
    segments, targets = segments_for(_phones(("SIL", 1.0)), mapping)
    assert targets[segments[0].target] == "N"  # no speech at all: rest, not a breath


def test_labialised_consonants_fall_back_to_rounded_lips():
    from lipgl.speech.learn import CLASS_FALLBACKS
    from lipgl.speech.visemes import CONSONANT_CLASSES

    assert {CONSONANT_CLASSES[p] for p in ("SH", "ZH", "CH", "JH", "R")} == set(CLASS_FALLBACKS)
    assert set(CLASS_FALLBACKS.values()) == {"U"}


def test_a_lone_short_noise_between_silences_is_not_speech():
    from lipgl.speech.align import _drop_noise

    phones = _phones(("SIL", 0.3), ("TH", 0.1), ("SIL", 0.2), ("B", 0.1), ("AH", 0.2), ("SIL", 0.3))
    out = _drop_noise(phones)
    assert [p.label for p in out] == ["SIL", "B", "AH", "SIL"]
    assert out[0].start == 0.0 and out[0].end == pytest.approx(0.6)
    # a longer sound alone, and a short phone next to speech, are kept
    kept = _phones(("SIL", 0.3), ("AA", 0.3), ("SIL", 0.2), ("T", 0.05), ("IY", 0.2))
    assert [p.label for p in _drop_noise(kept)] == ["SIL", "AA", "SIL", "T", "IY"]


def test_loudness_steadies_an_audio_only_motion():
    from lipgl.speech.driver import LOUDNESS_GAIN, loudness_gain

    rate, fps = 16000, 25.0
    samples = np.zeros(rate, dtype=np.int16)
    samples[rate // 2 :] = (8000 * np.sin(np.arange(rate // 2) * 0.3)).astype(np.int16)
    gain = loudness_gain(samples, fps, 25)
    assert gain.shape == (25,)
    assert np.allclose(gain[:12], 1 - LOUDNESS_GAIN) and np.allclose(gain[13:], 1.0, atol=1e-3)
    assert np.allclose(loudness_gain(np.zeros(rate, np.int16), fps, 25), 1.0)  # no level
    # the motion is pulled toward rest where the audio is quiet, untouched where loud
    baseset = BaseSet.load(FACE)
    phones = _phones(("SIL", 0.1), ("AA", 0.8), ("SIL", 0.1))
    plain = SpeechDriver(phones, fps=fps).motion(baseset)
    steadied = SpeechDriver(phones, fps=fps, loudness=samples).motion(baseset)
    closed = plain.model.from_base_weights(np.eye(baseset.m)[baseset.index("N")])
    quiet, loud = 8, 20
    assert np.allclose(steadied.coeffs[loud], plain.coeffs[loud], atol=1e-2)
    assert np.allclose(
        steadied.coeffs[quiet] - closed, (1 - LOUDNESS_GAIN) * (plain.coeffs[quiet] - closed)
    )


def test_visemes_for_learns_only_what_the_bases_lack(tmp_path):
    """Bases with viseme labels (or a visemes.json) need nothing learnt; automatic ones
    without shapes learn them from the clip, and a clip with no sound says what to do."""
    from lipgl.demo import grid_face_dir
    from lipgl.speech.learn import visemes_for
    from lipgl.video import read_frames, write_video

    missing = tmp_path / "nothing.mp4"  # never read: the bases have what speech needs
    assert visemes_for(BaseSet.load(FACE), missing) is None  # labels A I U E O N
    assert visemes_for(BaseSet.load(grid_face_dir()), missing) is None  # its visemes.json
    bare = tmp_path / "bare"
    shutil.copytree(grid_face_dir(), bare)
    (bare / "visemes.json").unlink()
    frames = [f for _, f in zip(range(5), read_frames(bare / "B0.png"), strict=False)]
    silent = write_video(tmp_path / "silent.mp4", frames * 3, fps=25)
    with pytest.raises(SpeechError) as caught:
        visemes_for(BaseSet.load(bare), silent)
    message = str(caught.value)
    assert message.startswith(
        "the base set has no viseme shapes for speech (labels ['B0', 'B1', 'B2', 'B3', 'B4', "
        f"'B5'], no visemes.json), and they could not be learnt from {silent}: "
    )
    assert message.endswith(
        "learn them from a clip of the same person with `lipgl visemes CLIP --bases DIR`"
    )
