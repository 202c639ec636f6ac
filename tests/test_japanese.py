"""Japanese speech: romaji, kana or kanji in, espeak-ng's own phone times out, ん as closed N.

The paper's language. ``speak --text ... --lang ja`` reads romaji, kana or kanji
(kanji through pykakasi), and times the phones by espeak-ng's phoneme events, as
English is: the lips follow the sound the synthesiser made, not an even share of
morae over the voiced span (which put M 180 ms after the audio and paused where the
audio does not). The moraic ん becomes ``NN`` (the closed N base) in the forms
espeak-ng says it: ``n`` before a consonant, the uvular ``N``, a nasalised vowel.
"""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest

from lipgl.cli.main import main
from lipgl.demo import demo_dir
from lipgl.model.baseset import BaseSet
from lipgl.realface.landmarks import mouth_opening
from lipgl.speech import SpeechError
from lipgl.speech import romaji as romaji_module
from lipgl.speech.audio import read_audio, rms_envelope
from lipgl.speech.inputs import from_text
from lipgl.speech.romaji import japanese_kana
from lipgl.speech.tts import synthesize_timed

FACE = demo_dir() / "face_a"  # the paper's A I U E O N bases
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng missing")


@pytest.mark.parametrize(
    ("text", "kana"),
    [
        ("konnichiwa", "こんにちわ"),  # romaji, as before
        ("こんにちは、ありがとう", "こんにちわ、ありがとう"),  # the greeting's は is said わ
        ("日本語を話します", "にほんごおはなします"),  # kanji read; the particle を said お
        ("東京へ行きます。", "とうきょうえいきます。"),  # the particle へ said え
        ("カタカナ", "かたかな"),  # katakana as hiragana
        ("テレビ desu", "てれびです"),  # a romaji word among kana
    ],
)
def test_japanese_text_becomes_the_kana_espeak_reads(text, kana):
    assert japanese_kana(text) == kana


@pytest.mark.parametrize("text", ["", "  ", "。。", "、", "ー", "ーー!"])
def test_japanese_with_nothing_to_say_is_refused(text):
    with pytest.raises(SpeechError) as caught:
        japanese_kana(text)
    assert (
        str(caught.value)
        == (f"the text {text!r} holds no Japanese to say (write it in romaji, kana or kanji)")
        or str(caught.value) == f"the text {text!r} holds no Japanese to say"
    )


def test_kanji_without_pykakasi_says_how_to_get_it(monkeypatch):
    monkeypatch.setattr(romaji_module, "_KAKASI", [])
    monkeypatch.setitem(sys.modules, "pykakasi", None)  # import fails
    with pytest.raises(SpeechError) as caught:
        japanese_kana("日本語")
    assert str(caught.value) == (
        "kana and kanji are read by pykakasi: pip install 'lipgl[speech]' "
        "(or write the text in romaji)"
    )
    assert japanese_kana("nihongo") == "にほんご"  # romaji needs no converter


def _labels(text, tmp_path):
    phones = synthesize_timed(text, tmp_path / "say.wav", lang="ja")[1]
    return [p.label for p in phones if p.label != "SIL"]


@needs_espeak
@pytest.mark.parametrize(
    ("text", "labels"),
    [
        ("sanpo", ["S", "AE", "NN", "P", "OW"]),  # ん as a nasalised vowel before p
        ("tenki", ["T", "EH", "NN", "K", "IY"]),  # the uvular N before k
        ("hon desu", ["HH", "OW", "NN", "D", "EH", "S", "UW"]),  # N\ at a word's end
        ("minna", ["M", "IY", "NN", "N", "AE"]),  # ん, then the onset n of な
        ("konnichiwa", ["K", "OW", "NN", "N", "IY", "CH", "IY", "W", "AE"]),
    ],
)
def test_the_moraic_nasal_is_closed_n_and_an_onset_n_is_not(tmp_path, text, labels):
    assert _labels(text, tmp_path) == labels


def test_japanese_cannot_be_aligned_by_the_english_model(tmp_path):
    with pytest.raises(SpeechError, match=r"^timing='align' is for English .* not lang='ja'$"):
        from_text("konnichiwa", tmp_path / "x.wav", lang="ja", timing="align")
    assert not (tmp_path / "x.wav").exists()


def _lag(opening: np.ndarray, loudness: np.ndarray, most: int = 6) -> int:
    """Frames by which the opening follows the loudness (negative: it leads), by the
    peak of their cross-correlation."""
    a = (opening - opening.mean()) / opening.std()
    b = (loudness - loudness.mean()) / loudness.std()

    def corr(lag: int) -> float:
        if lag >= 0:
            return float(np.mean(a[lag:] * b[: len(b) - lag]))
        return float(np.mean(a[:lag] * b[-lag:]))

    return max(range(-most, most + 1), key=corr)


@needs_espeak
@pytest.mark.parametrize(
    "text",
    [
        "sumimasen, eki wa doko desu ka",  # the mora model lagged 4 frames here
        "ohayou gozaimasu, kyou wa ii tenki desu ne",
        "こんにちは、ありがとうございます",  # kana: refused before
    ],
)
def test_the_mouth_opens_with_its_own_sound(tmp_path, text):
    """The drawn mouth opening (the motion's points, as the renderer draws them) against
    the loudness of the audio it is muxed with: in step within one frame at 25 fps."""
    driver = from_text(text, tmp_path / "say.wav", lang="ja", fps=25.0)
    assert 2.0 <= driver.duration <= 4.0
    opening = mouth_opening(driver.motion(BaseSet.load(FACE)).shapes())
    loudness = rms_envelope(read_audio(driver.audio), 25.0, len(opening))
    assert abs(_lag(opening, loudness)) <= 1


@needs_espeak
@pytest.mark.parametrize("text", ["こんにちは", "日本語を話します"])
def test_speak_says_kana_and_kanji(tmp_path, text, capsys):
    from lipgl.video import probe

    out = tmp_path / "say.mp4"
    assert main(["speak", str(FACE), "--text", text, "--lang", "ja", "-o", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out} (")
    info = probe(out)
    assert info["audio_codec"] == "aac" and info["duration"] > 0.5
