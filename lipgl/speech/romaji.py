"""Japanese text (the paper's language): romaji morae, kana for espeak-ng, kanji read as kana.

``konnichiwa`` -> ko n ni chi wa. Each mora is a consonant (or none) and a vowel,
the moraic nasal ``n`` (the paper's N base), or the first half of a double
consonant (``tt``: a held closure). Japanese is mora-timed, so the timing model
gives every mora the same length (:data:`MORA_SECONDS`, or the voiced span of
the audio shared out), the consonant its first third.
"""

from __future__ import annotations

import re

from lipgl.speech.phones import SILENCE, Phone, SpeechError

__all__ = ["MORA_SECONDS", "japanese_kana", "morae", "romaji_phones", "to_kana"]

#: A mora's length at an ordinary speaking rate (about 7 morae a second).
MORA_SECONDS = 0.14

_VOWEL_PHONES = {"a": "AA", "i": "IY", "u": "UW", "e": "EH", "o": "OW"}
_CONSONANT = {
    "k": "K", "g": "G", "s": "S", "sh": "SH", "z": "Z", "j": "JH", "t": "T", "ch": "CH",
    "ts": "T", "d": "D", "n": "N", "h": "HH", "f": "F", "b": "B", "p": "P", "m": "M",
    "y": "Y", "r": "R", "w": "W", "v": "V",
}  # fmt: skip
_MORA = re.compile(r"(ch|sh|ts|[kgszjtdnhfbpmyrwv]y?)?([aiueo])")


def morae(text: str) -> list[str]:
    """Split romaji into morae: ``"konnichiwa"`` -> ``["ko", "n", "ni", "chi", "wa"]``.

    Raises
    ------
    SpeechError
        Empty text, or letters that are no romaji mora (named with their position).
    """
    words = re.findall(r"[a-zA-Z']+", text)
    if not words:
        raise SpeechError(
            f"the text {text!r} holds no Japanese to say (write it in romaji, kana or kanji)"
        )
    out: list[str] = []
    for word in words:
        word = word.lower().replace("'", "")
        i = 0
        while i < len(word):
            match = _MORA.match(word, i)
            if match:
                out.append(match.group(0))
                i = match.end()
            elif word[i] == "n":
                out.append("n")
                i += 1
            elif i + 1 < len(word) and word[i] == word[i + 1]:
                out.append("q")  # sokuon: the doubled consonant is held
                i += 1
            else:
                raise SpeechError(f"{word!r}: {word[i:]!r} at letter {i + 1} is not a romaji mora")
        out.append(" ")
    return out[:-1]


def romaji_phones(text: str, start: float = 0.0, end: float | None = None) -> list[Phone]:
    """Timed phones of romaji text, morae of equal length from ``start`` to ``end``.

    Parameters
    ----------
    start, end : float
        The span to fill (seconds); default :data:`MORA_SECONDS` per mora from ``start``.
        A word break is a short pause (half a mora).

    Returns
    -------
    list of Phone
        Labels are ARPAbet (``"K"``, ``"OW"``) and ``"NN"`` for the moraic nasal.
    """
    units = morae(text)
    length = sum(0.5 if u == " " else 1.0 for u in units)
    mora = MORA_SECONDS if end is None else (end - start) / length
    phones: list[Phone] = []
    t = start
    for unit in units:
        if unit == " ":
            phones.append(Phone(SILENCE, t, t + 0.5 * mora))
            t += 0.5 * mora
            continue
        if unit == "n":
            phones.append(Phone("NN", t, t + mora))
        elif unit == "q":
            phones.append(Phone(SILENCE, t, t + mora))
        else:
            consonant, vowel = unit[:-1], unit[-1]
            split = t
            if consonant:
                key = consonant if consonant in _CONSONANT else consonant[0]
                split = t + mora / 3
                phones.append(Phone(_CONSONANT[key], t, split))
            phones.append(Phone(_VOWEL_PHONES[vowel], split, t + mora))
        t += mora
    return phones


_KANA_VOWELS = "aiueo"
_KANA = {
    "": "あいうえお", "k": "かきくけこ", "g": "がぎぐげご", "s": "さしすせそ", "z": "ざじずぜぞ",
    "t": "たちつてと", "d": "だぢづでど", "n": "なにぬねの", "h": "はひふへほ", "b": "ばびぶべぼ",
    "p": "ぱぴぷぺぽ", "m": "まみむめも", "y": "や\0ゆ\0よ", "r": "らりるれろ", "w": "わ\0\0\0を",
}  # fmt: skip
_SPECIAL = {"shi": "し", "chi": "ち", "tsu": "つ", "fu": "ふ", "ji": "じ"}
_SMALL = {"a": "ゃ", "u": "ゅ", "o": "ょ"}


def to_kana(text: str) -> str:
    """Romaji as hiragana, for espeak-ng's ``ja`` voice (which reads kana, not romaji)."""
    out = []
    for unit in morae(text):
        if unit == " ":
            out.append(" ")
        elif unit == "n":
            out.append("ん")
        elif unit == "q":
            out.append("っ")
        elif unit in _SPECIAL:
            out.append(_SPECIAL[unit])
        else:
            consonant, vowel = unit[:-1], unit[-1]
            if consonant in ("sh", "ch", "j") or (len(consonant) == 2 and consonant[1] == "y"):
                base = {"sh": "し", "ch": "ち", "j": "じ"}.get(consonant) or _KANA[consonant[0]][1]
                out.append(base + (_SMALL.get(vowel) or _KANA[""][_KANA_VOWELS.index(vowel)]))
                continue
            row = _KANA.get(consonant, _KANA.get(consonant[:1], _KANA[""]))
            kana = row[_KANA_VOWELS.index(vowel)]
            out.append(kana if kana != "\0" else _KANA[""][_KANA_VOWELS.index(vowel)])
    return "".join(out)


# Kana and kanji: everything from hiragana to the CJK ideographs, and the
# half-width katakana; a text with none of them is romaji.
_JAPANESE = re.compile(r"[\u3040-\u30ff\u3400-\u9fff\uf900-\ufaff\uff66-\uff9f]")
# The particles は, へ, を are said わ, え, お; pykakasi reads each as its own token.
_PARTICLES = {"は": "わ", "へ": "え", "を": "お"}
_KAKASI: list = []  # one converter: building its dictionary takes about 2 s


def japanese_kana(text: str) -> str:
    """Japanese in romaji, kana or kanji, as the hiragana espeak-ng's ``ja`` voice reads.

    Romaji goes through :func:`to_kana`. Text with kana or kanji is read by
    ``pykakasi`` (part of ``lipgl[speech]``): kanji and katakana become hiragana,
    the particles は, へ and を (tokens of their own) are written as said (わ, え,
    お), and romaji words among them go through :func:`to_kana`.

    Raises
    ------
    SpeechError
        Nothing to say, letters that are no romaji, or kanji without pykakasi.
    """
    if not _JAPANESE.search(text):
        return to_kana(text)
    if not _KAKASI:
        try:
            import pykakasi
        except ImportError:
            raise SpeechError(
                "kana and kanji are read by pykakasi: pip install 'lipgl[speech]' "
                "(or write the text in romaji)"
            ) from None
        _KAKASI.append(pykakasi.kakasi())
    out = []
    for token in _KAKASI[0].convert(text):
        orig = token["orig"]
        if re.search(r"[a-zA-Z]", orig) and not _JAPANESE.search(orig):
            out.append(to_kana(orig))
        else:
            out.append(_PARTICLES.get(orig, token["hira"]))
    kana = "".join(out)
    if not re.search(r"[\u3041-\u3096]", kana):
        raise SpeechError(
            f"the text {text!r} holds no Japanese to say (write it in romaji, kana or kanji)"
        )
    # the greetings end in the particle は too, though pykakasi reads them as one word
    return re.sub(r"(んにち|んばん)は", r"\1わ", kana)
