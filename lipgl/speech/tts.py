"""Text -> speech WAV with espeak-ng (the Debian package ``espeak-ng``).

The WAV becomes the video's sound; its phone times come from aligning it to
the text (:func:`lipgl.speech.align.align`) for English, and from the mora
timing model over its voiced span for Japanese (:mod:`lipgl.speech.romaji`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from lipgl._io import atomic_write
from lipgl.speech.phones import SpeechError, normalise_text
from lipgl.speech.romaji import to_kana

__all__ = ["LANGUAGES", "synthesize", "espeak_path"]

#: Languages of ``speak --text``: espeak-ng voice per lipgl language.
LANGUAGES = {"en": "en-us", "ja": "ja"}


def espeak_path() -> str:
    """The espeak-ng executable, or a SpeechError saying how to install it."""
    found = shutil.which("espeak-ng")
    if found is None:
        raise SpeechError(
            "speech from text needs espeak-ng: apt-get install espeak-ng (tools/bootstrap.sh "
            "installs it), or give the audio instead"
        )
    return found


def synthesize(
    text: str, path: str | os.PathLike[str], lang: str = "en", words_per_minute: int = 150
) -> Path:
    """Speak ``text`` into the WAV file ``path`` (written atomically).

    Parameters
    ----------
    text : str
        English text, or Japanese romaji for ``lang="ja"`` (read as kana).
    lang : {"en", "ja"}
    words_per_minute : int
        espeak-ng's rate (its ``-s``).

    Raises
    ------
    SpeechError
        Empty text, an unknown language, espeak-ng missing or failing.
    """
    if lang not in LANGUAGES:
        raise SpeechError(f"lang must be one of {sorted(LANGUAGES)}, got {lang!r}")
    if lang == "ja":
        spoken = to_kana(text)  # refuses text without morae
    else:
        normalise_text(text)  # refuses text without words, before espeak-ng says nothing
        spoken = text
    program = espeak_path()

    def write(temp: Path) -> None:
        command = [program, "-v", LANGUAGES[lang], "-s", str(words_per_minute), "-w", str(temp)]
        done = subprocess.run(
            [*command, "--", spoken], capture_output=True, text=True, timeout=120, check=False
        )
        if done.returncode != 0 or temp.stat().st_size <= 44:
            raise SpeechError(f"espeak-ng failed on {text!r}: {done.stderr.strip()[:200]}")

    return atomic_write(path, write)
