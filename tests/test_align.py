"""lipgl.speech.align in this process: its pure helpers by hand-made cases, its message
paths with a stand-in decoder, and both searches on the shared GRID clips (pocketsphinx)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from lipgl.speech import align as align_module
from lipgl.speech.align import (
    NOISE_LENGTH,
    Word,
    _drop_noise,
    _plausible,
    _tidy,
    align,
    phone_label,
    recognise,
)
from lipgl.speech.audio import RATE, read_audio
from lipgl.speech.phones import SILENCE, Phone, SpeechError

GRID = Path(__file__).resolve().parents[2] / "shared" / "data" / "grid"
SENTENCES = {  # GRID names encode the sentence (../shared/data/README.md)
    "id2_vcd_swwp2s.mpg": "set white with p two soon",
    "pwij3p.mpg": "place white in j three please",
    "bbaf2n.mpg": "bin blue at f two now",
    "brbk7n.mpg": "bin red by k seven now",
    "lbax4n.mpg": "lay blue at x four now",
    "swiz3n.mpg": "set white in z three now",
}
needs_grid = pytest.mark.skipif(not GRID.is_dir(), reason="../shared/data is absent: no GRID clip")


def P(label: str, start: float, end: float) -> Phone:
    return Phone(label, start, end)


# ------------------------------------------------------------------ pure helpers
@pytest.mark.parametrize(
    ("name", "label"),
    [
        ("AH0", "AH"),
        ("ey1", "EY"),
        ("ER2", "ER"),
        ("B", "B"),
        ("SIL", SILENCE),
        ("sil", SILENCE),
        ("<sil>", SILENCE),
        ("+NSN+", SILENCE),
        ("+SPN+", SILENCE),
        ("[NOISE]", SILENCE),
    ],
)
def test_phone_label(name, label):
    assert phone_label(name) == label


def test_word_is_a_tuple_of_name_and_float_seconds():
    word = Word("two", 1, 2)
    assert word == ("two", 1.0, 2.0) and isinstance(word[1], float) and isinstance(word[2], float)


def test_tidy_tiles_the_audio_from_zero_to_its_end():
    phones = [P("T", 0.30, 0.40), P("S", 0.10, 0.32), P("SIL", 0.40, 0.50), P("SIL", 0.5, 0.6)]
    assert _tidy(phones, 1.0) == [
        P(SILENCE, 0.0, 0.10),  # the gap before the first phone
        P("S", 0.10, 0.32),
        P("T", 0.32, 0.40),  # its overlap with S cut off
        P(SILENCE, 0.40, 1.0),  # silences merged, and carried to the end
    ]
    assert _tidy([P("A", 0.0, 2.0)], 1.5) == [P("A", 0.0, 1.5)]  # cut at the audio's end
    assert _tidy([P("A", 0.2, 0.2), P("B", 0.0, 1.0)], 1.0) == [P("B", 0.0, 1.0)]  # no empty
    assert _tidy([P("A", 0.0, 1.0)], 1.0 + 5e-7) == [P("A", 0.0, 1.0)]  # below 1 us: no tail
    assert _tidy([P("A", 0.0, 1.0), P("SIL", 1.0, 1.2)], 2.0) == [
        P("A", 0.0, 1.0),
        P(SILENCE, 1.0, 2.0),
    ]
    assert _tidy([], 0.5) == [P(SILENCE, 0.0, 0.5)]


def test_tidy_gap_and_tail_are_silence():
    out = _tidy([P("A", 0.0, 0.2), P("B", 0.5, 0.7)], 1.0)
    assert out == [P("A", 0.0, 0.2), P(SILENCE, 0.2, 0.5), P("B", 0.5, 0.7), P(SILENCE, 0.7, 1.0)]
    starts = [p.start for p in out][1:]
    assert starts == [p.end for p in out][:-1]  # no gap, no overlap


def test_plausible_allows_one_short_word_in_four():
    def words(durations):
        t, out = 0.0, []
        for d in durations:
            out.append(Word("w", t, t + d))
            t += d
        return out

    assert _plausible(words([0.3, 0.01]))  # one short word: always allowed
    assert not _plausible(words([0.3, 0.01, 0.02]))  # two of three
    assert _plausible(words([0.3] * 6 + [0.01, 0.02]))  # two of eight: 8 // 4
    assert not _plausible(words([0.3] * 5 + [0.01, 0.02, 0.03]))  # three of eight
    assert _plausible(words([0.3] * 7 + [0.01, 0.01]))  # 9 // 4 = 2
    assert not _plausible(words([0.3] * 8 + [0.01, 0.01, 0.01]))  # 11 // 4 = 2 < 3
    assert _plausible(words([0.3] * 3 + [0.045, 0.046]))  # 45 ms is not short: < 0.045 is
    late = [Word("a", 5.0, 5.3), Word("b", 5.3, 5.32), Word("c", 5.32, 5.34)]
    assert not _plausible(late)  # a word's length, not where it ends


def test_noise_is_a_lone_short_phone_between_silences():
    short = NOISE_LENGTH - 0.01
    assert _drop_noise([P(SILENCE, 0, 1), P("TH", 1, 1 + short), P(SILENCE, 1 + short, 2)]) == [
        P(SILENCE, 0, 2)
    ]
    assert _drop_noise([P("TH", 0, short), P(SILENCE, short, 1)]) == [P(SILENCE, 0, 1)]  # first
    assert _drop_noise([P(SILENCE, 0, 1), P("TH", 1, 1 + short)]) == [P(SILENCE, 0, 1 + short)]
    end = 0.5 + NOISE_LENGTH
    assert end - 0.5 >= NOISE_LENGTH
    kept = [P(SILENCE, 0, 0.5), P("AA", 0.5, end), P(SILENCE, end, 2)]
    assert _drop_noise(kept) == kept  # as long as NOISE_LENGTH: speech
    pair = [P(SILENCE, 0, 1), P("T", 1, 1.05), P("UW", 1.05, 1.1), P(SILENCE, 1.1, 2)]
    assert _drop_noise(pair) == pair  # not alone


# ----------------------------------------------------------- message paths, stand-in
class _Unit:
    def __init__(self, name, start, duration):
        self.name, self.start, self.duration = name, start, duration


class _Entry(_Unit):
    def __init__(self, name, start, duration, units=()):
        super().__init__(name, start, duration)
        self._units = [_Unit(*u) for u in units]

    def __iter__(self):
        return iter(self._units)


class _Decoder:
    """Answers align()'s calls with a given alignment (frames of 10 ms)."""

    def __init__(self, entries, hyp="words"):
        self.entries, self._hyp = entries, hyp

    def lookup_word(self, word):
        return "W"

    def set_align_text(self, text):
        pass

    def start_utt(self):
        pass

    def process_raw(self, data, full_utt=False):
        pass

    def end_utt(self):
        pass

    def hyp(self):
        return self._hyp

    def set_alignment(self):
        pass

    def get_alignment(self):
        return self.entries


def _standing_in(monkeypatch, decoder):
    monkeypatch.setattr(align_module, "_decoder", lambda **options: (None, decoder))


SECOND = np.zeros(RATE, np.int16)


def test_sentence_markers_fillers_and_silences_are_not_words(monkeypatch):
    entries = [
        _Entry("<s>", 0, 10, [("SIL", 0, 10)]),
        _Entry("<sil>", 10, 10, [("SIL", 10, 10)]),
        _Entry("two", 20, 30, [("T", 20, 10), ("UW1", 30, 20)]),
        _Entry("[NOISE]", 50, 10, [("+NSN+", 50, 10)]),
        _Entry("soon(2)", 60, 30, [("S", 60, 10), ("UW", 70, 10), ("N", 80, 10)]),
        _Entry("</s>", 90, 10, [("SIL", 90, 10)]),
    ]
    _standing_in(monkeypatch, _Decoder(entries))
    phones, words = align(SECOND, "two soon")
    assert words == [Word("two", 0.2, 0.5), Word("soon", 0.6, 0.9)]
    assert [(p.label, round(p.start, 9), round(p.end, 9)) for p in phones] == [
        (SILENCE, 0.0, 0.2),
        ("T", 0.2, 0.3),
        ("UW", 0.3, 0.5),
        (SILENCE, 0.5, 0.6),
        ("S", 0.6, 0.7),
        ("UW", 0.7, 0.8),
        ("N", 0.8, 0.9),
        (SILENCE, 0.9, 1.0),
    ]


MISMATCH = (
    "the transcript does not match the audio (aligned {} of {} words, or words squeezed "
    "into a few frames); check the words, or drive from the audio alone (no transcript)"
)


def test_other_words_or_squeezed_words_are_refused_whole(monkeypatch):
    other = [_Entry("two", 0, 30, [("T", 0, 30)]), _Entry("now", 30, 30, [("N", 30, 30)])]
    _standing_in(monkeypatch, _Decoder(other))  # plausible lengths, the wrong words
    with pytest.raises(SpeechError) as info:
        align(SECOND, "two soon")
    assert str(info.value) == MISMATCH.format(2, 2)
    squeezed = [_Entry(w, i, 1, [("T", i, 1)]) for i, w in enumerate(["two", "soon", "now"])]
    _standing_in(monkeypatch, _Decoder(squeezed))  # the right words, 10 ms each
    with pytest.raises(SpeechError) as info:
        align(SECOND, "two soon now")
    assert str(info.value) == MISMATCH.format(3, 3)


def test_no_word_path_is_refused_whole(monkeypatch):
    _standing_in(monkeypatch, _Decoder([], hyp=None))
    with pytest.raises(SpeechError) as info:
        align(SECOND, "two soon")
    assert str(info.value) == (
        "the transcript does not match the audio (the aligner failed: no word path); check "
        "the words, or drive from the audio alone (no transcript)"
    )


def test_without_pocketsphinx_the_extra_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "pocketsphinx", None)  # import pocketsphinx fails
    with pytest.raises(SpeechError) as info:
        recognise(SECOND)
    assert str(info.value) == (
        "aligning speech needs pocketsphinx; install the speech extra: pip install 'lipgl[speech]'"
    )


# ------------------------------------------------------------ pocketsphinx, for real
def test_a_missing_phone_model_is_named(monkeypatch):
    from types import SimpleNamespace

    elsewhere = SimpleNamespace(get_model_path=lambda *folder: "/nowhere")
    monkeypatch.setattr(align_module, "_pocketsphinx", lambda: elsewhere)
    with pytest.raises(SpeechError) as info:
        recognise(SECOND)
    assert str(info.value) == (
        "pocketsphinx's phone language model is missing: /nowhere/en-us/en-us-phone.lm.bin; "
        "install the speech extra: pip install 'lipgl[speech]'"
    )


def test_silence_has_no_speech():
    """Digital silence is refused before pocketsphinx, which hears one long S in it."""
    with pytest.raises(SpeechError, match=r"^no speech was recognised in the audio \(it is dig"):
        recognise(SECOND)
    with pytest.raises(SpeechError, match=r"^no speech was recognised in the audio \(it is dig"):
        recognise(np.zeros(0, np.int16))
    hiss = np.random.default_rng(0).normal(0, 30, 2 * RATE).astype(np.int16)
    with pytest.raises(SpeechError, match=r"^no speech was recognised in the audio$"):
        recognise(hiss)


def _frames(phones: list[Phone], count: int) -> np.ndarray:
    """The label of each 10 ms frame."""
    out = np.full(count, SILENCE, dtype=object)
    for p in phones:
        out[int(round(p.start * 100)) : int(round(p.end * 100))] = p.label
    return out


@needs_grid
def test_recognised_phones_agree_with_the_forced_alignment():
    """Audio alone against the transcript's alignment, frame by frame, on six speakers'
    clips: speech where it is speech (0.958 here), the same phone on 0.552 of it (without
    the phone LM weight 0.909 and 0.435; without the phone LM 0.954 and 0.525)."""
    speech, same = [], []
    for name, sentence in SENTENCES.items():
        samples = read_audio(GRID / name)
        count = len(samples) // 160
        heard = recognise(samples)
        assert heard[0].start == 0.0 and heard[-1].end == pytest.approx(len(samples) / RATE)
        assert all(a.end == b.start for a, b in zip(heard, heard[1:], strict=False))
        aligned = _frames(align(samples, sentence)[0], count)
        guessed = _frames(heard, count)
        speech.append(np.mean((aligned == SILENCE) == (guessed == SILENCE)))
        same.append(np.mean((aligned == guessed)[aligned != SILENCE]))
    assert np.mean(speech) >= 0.93, speech
    assert np.mean(same) >= 0.5, same


@needs_grid
def test_any_integer_samples_are_read_as_int16(capfd):
    samples = read_audio(GRID / "id2_vcd_swwp2s.mpg")
    sentence = SENTENCES["id2_vcd_swwp2s.mpg"]
    capfd.readouterr()
    phones, words = align(samples, sentence)
    heard = recognise(samples)
    assert capfd.readouterr() == ("", "")  # pocketsphinx's log goes nowhere
    assert align(samples.astype(np.int32), sentence) == (phones, words)
    assert recognise(samples.astype(np.int64)) == heard


def test_a_long_sentence_aligns():
    """Seven seconds of espeak-ng: pocketsphinx's bestpath search, on by default, fails it."""
    import shutil

    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng missing")
    from lipgl.speech.tts import synthesize_timed

    text = (
        "the quick brown fox jumps over the lazy dog and then it runs far away into "
        "the deep green forest where nobody can find it again"
    )
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        samples = read_audio(synthesize_timed(text, Path(folder) / "long.wav")[0])
    assert len(samples) / RATE > 6.5
    phones, words = align(samples, text)
    assert [w for w, _, _ in words] == text.split()
    assert words[-1][2] > 6.0


def test_helpers_at_their_exact_bounds():
    """Each bound of _tidy, _drop_noise and _plausible, met exactly (times chosen so the
    float subtraction is exact)."""
    # _tidy: a phone of exactly 1 us is dropped; a gap of exactly 1 us is not silence
    assert _tidy([P("A", 0.0, 1e-6), P("B", 1e-6, 1.0)], 1.0) == [P("B", 1e-6, 1.0)]
    after = 0.5 + 1e-6
    assert _tidy([P("A", 0.0, 0.5), P("B", after, 1.0)], 1.0) == [
        P("A", 0.0, 0.5),
        P("B", after, 1.0),
    ]
    assert _tidy([P("A", 0.0, 1.0)], 1.0 + 1e-6) == [P("A", 0.0, 1.0)]  # no 1 us tail
    # an empty phone in the middle is skipped, and the ones after it kept
    assert _tidy([P("A", 0.0, 0.5), P("X", 0.5, 0.5), P("B", 0.5, 1.0)], 1.0) == [
        P("A", 0.0, 0.5),
        P("B", 0.5, 1.0),
    ]
    # _drop_noise: exactly NOISE_LENGTH is speech; the first phone has silence before it
    assert _drop_noise([P("TH", 0.0, NOISE_LENGTH), P(SILENCE, NOISE_LENGTH, 1.0)]) == [
        P("TH", 0.0, NOISE_LENGTH),
        P(SILENCE, NOISE_LENGTH, 1.0),
    ]
    first = [P("TH", 0.0, 0.05), P(SILENCE, 0.05, 1.0), P("AA", 1.0, 2.0)]
    assert _drop_noise(first) == [P(SILENCE, 0.0, 1.0), P("AA", 1.0, 2.0)]
    second = [P("AA", 0.0, 1.0), P("TH", 1.0, 1.05), P(SILENCE, 1.05, 2.0)]
    assert _drop_noise(second) == second  # after a vowel: not alone
    # _plausible: a word of exactly 45 ms is not short
    assert _plausible([Word("a", 0.0, 0.045), Word("b", 0.0, 0.045), Word("c", 0.0, 0.3)])


class _Segment:
    def __init__(self, word, start_frame, end_frame):
        self.word, self.start_frame, self.end_frame = word, start_frame, end_frame


class _Recogniser(_Decoder):
    def __init__(self, segments):
        super().__init__([])
        self.segments = segments

    def seg(self):
        return self.segments


def test_recognised_segments_become_phones_to_the_frame(monkeypatch):
    """pocketsphinx's segments count frames inclusively: frames 10..29 end at 0.30 s."""
    segments = [_Segment("sil", 0, 9), _Segment("T", 10, 29), _Segment("UW1", 30, 59)]
    monkeypatch.setattr(align_module, "_decoder", lambda **options: (None, _Recogniser(segments)))
    hiss = np.random.default_rng(1).normal(0, 30, RATE).astype(np.int16)  # one second
    phones = recognise(hiss)
    assert [(p.label, round(p.start, 9), round(p.end, 9)) for p in phones] == [
        (SILENCE, 0.0, 0.1),
        ("T", 0.1, 0.3),
        ("UW", 0.3, 0.6),
        (SILENCE, 0.6, 1.0),
    ]
