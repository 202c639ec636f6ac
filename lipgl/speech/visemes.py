"""Phones -> viseme labels, and each viseme's shape on a base set.

The default map sends ARPAbet onto the paper's six bases: the vowels onto
A I U E O, silence and the bilabials M B P onto N (closed lips), and the other
consonants onto ``None``: they have no lip target of their own and take their
neighbours' vowel shapes through coarticulation. A JSON map file gives other
label sets: ``{"AA": "A", "M": "N", "F": {"N": 0.5, "I": 0.5}, "T": null}``
(a label, base weights, or null). Base sets whose labels are not visemes
(``B0``..``B5`` of ``lipgl bases``) carry learned shapes in ``visemes.json``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from lipgl._io import atomic_write_text, read_text_file
from lipgl.model.baseset import VISEMES, VISEMES_JSON
from lipgl.model.provenance import Scheme
from lipgl.speech.phones import SILENCE, SpeechError

__all__ = [
    "BILABIALS",
    "CONSONANT_CLASSES",
    "PHONE_PREFIX",
    "LEAD_IN",
    "learned_map",
    "DEFAULT_MAP",
    "RHUBARB_MAP",
    "RHUBARB_SHAPES",
    "VISEMES",
    "VISEMES_JSON",
    "load_map",
    "load_visemes",
    "rhubarb_shape",
    "save_visemes",
    "target_keys",
    "viseme_of",
]

#: Phones that close the lips: their targets are reached, not approached.
BILABIALS = frozenset({"M", "B", "P"})
#: Rhubarb Lip Sync's mouth shapes (A closed .. H tongue, X rest).
RHUBARB_SHAPES = ("A", "B", "C", "D", "E", "F", "G", "H", "X")

_VOWELS = {
    "AA": "A", "AE": "A", "AH": "A", "AY": "A", "AW": "A",
    "IY": "I", "IH": "I", "Y": "I",
    "UW": "U", "UH": "U", "W": "U",
    "EH": "E", "EY": "E", "ER": "E",
    "AO": "O", "OW": "O", "OY": "O",
}  # fmt: skip
_CONSONANTS = "CH D DH F G HH JH K L N NG R S SH T TH V Z ZH".split()

#: ARPAbet (no stress digits) -> lipgl viseme label, or None (takes its neighbours').
DEFAULT_MAP: dict[str, object] = {
    **_VOWELS,
    **{c: None for c in _CONSONANTS},
    "M": "N", "B": "N", "P": "N",
    SILENCE: "N",
    "NN": "N",  # Japanese moraic nasal (romaji "n"): the paper's closed N
}  # fmt: skip

#: Consonant classes by place of articulation: a base set's learned table (``lipgl
#: visemes``) holds a shape for each class its clip says, and the consonants then take
#: it (with a lower dominance than vowels) instead of only their neighbours' shapes.
CONSONANT_CLASSES = {
    **{c: "c-alveolar" for c in ("T", "D", "S", "Z", "N", "L")},
    **{c: "c-velar" for c in ("K", "G", "NG", "HH")},
    **{c: "c-labiodental" for c in ("F", "V")},
    **{c: "c-dental" for c in ("TH", "DH")},
    **{c: "c-postalveolar" for c in ("SH", "ZH", "CH", "JH")},
    "R": "c-r",
}


#: Prefix of a learned table's per-phone shapes (``"p-IY"``: the clip's own "ee").
PHONE_PREFIX = "p-"

#: A learned table's shape of the silence before the first phone: speakers part their
#: lips to breathe in before they speak (all four shared clips open 0.05-0.18 IOD there),
#: so that silence is not the closed rest pose N the silence after speech settles on.
LEAD_IN = "s-lead"


def learned_map(visemes: Mapping[str, object] | None) -> dict[str, object]:
    """:data:`DEFAULT_MAP`, each phone sent to the most specific shape ``visemes`` holds.

    A phone the learning clip said has its own shape (``"p-IY"``); else a consonant
    takes its class's (``"c-alveolar"``); else the default (a vowel's viseme, or
    none). Closures and silence keep N, the clip's closed mouth; the silence before
    speech takes :data:`LEAD_IN` where the table holds it (the key ``LEAD_IN`` of the
    map, read by :func:`lipgl.speech.driver.segments_for`).
    """
    mapping = dict(DEFAULT_MAP)
    if not visemes:
        return mapping
    if LEAD_IN in visemes:
        mapping[LEAD_IN] = LEAD_IN
    for phone in DEFAULT_MAP:
        if phone in BILABIALS or phone in (SILENCE, "NN"):
            continue
        if PHONE_PREFIX + phone in visemes:
            mapping[phone] = PHONE_PREFIX + phone
        elif CONSONANT_CLASSES.get(phone) in visemes:
            mapping[phone] = CONSONANT_CLASSES[phone]
    return mapping


#: Rhubarb's shapes as mixes of the six (its documented meaning of each shape).
RHUBARB_MAP: dict[str, object] = {
    "A": "N",  # closed: M B P
    "B": {"I": 0.5, "N": 0.5},  # slightly open, clenched teeth: most consonants, EE
    "C": "E",  # open: EH AE
    "D": "A",  # wide open: AA
    "E": "O",  # slightly rounded: AO ER
    "F": "U",  # puckered: UW OW W
    "G": {"N": 0.6, "I": 0.4},  # F V: upper teeth on the lower lip
    "H": "E",  # L: tongue up, mouth open
    "X": "N",  # idle, at rest
}

# Phone -> Rhubarb shape, for exporting cues to animation tools.
_TO_RHUBARB = {
    **{p: "B" for p in _CONSONANTS},
    "M": "A", "B": "A", "P": "A", "F": "G", "V": "G", "L": "H",
    "IY": "B", "IH": "B", "Y": "B",
    "EH": "C", "AE": "C", "AH": "C", "EY": "C", "AY": "D", "AA": "D", "AW": "D",
    "AO": "E", "ER": "E", "OY": "E", "UW": "F", "OW": "F", "W": "F", "UH": "F",
    SILENCE: "X", "NN": "A",
}  # fmt: skip


def viseme_of(phone: str, mapping: Mapping[str, object] = DEFAULT_MAP) -> object:
    """The target of a phone: a label, base weights, or None (no target of its own).

    Raises
    ------
    SpeechError
        A phone the map does not name.
    """
    try:
        return mapping[phone]
    except KeyError:
        raise SpeechError(
            f"the viseme map has no entry for {phone!r} (it maps {sorted(mapping)})"
        ) from None


def rhubarb_shape(phone: str) -> str:
    """The Rhubarb mouth shape (A-H, X) of an ARPAbet phone."""
    return _TO_RHUBARB.get(phone, "B")


def load_map(path: str | os.PathLike[str]) -> dict[str, object]:
    """A viseme map from a JSON file: ``{phone: label | {label: weight} | null}``.

    Raises
    ------
    SpeechError
        Unreadable JSON, or a value that is no label, weights or null (named).
    """
    try:
        # utf-8-sig: a byte-order mark, as Windows editors write, is no JSON
        doc = json.loads(read_text_file(path, encoding="utf-8-sig"))
    except (OSError, ValueError, RecursionError) as exc:
        # ValueError: not UTF-8, not JSON, an integer of over 4300 digits; RecursionError:
        # nesting too deep
        raise SpeechError(f"viseme map {path}: cannot read it as JSON ({exc})") from None
    if isinstance(doc, dict) and isinstance(doc.get("map"), dict):
        doc = doc["map"]
    if not isinstance(doc, dict) or not doc:
        raise SpeechError(f"viseme map {path}: must be a JSON object of phone -> label")
    for phone, value in doc.items():
        ok = (
            value is None
            or (isinstance(value, str) and value)
            or (
                isinstance(value, dict)
                and value
                and all(
                    isinstance(w, int | float) and not isinstance(w, bool) for w in value.values()
                )
            )
        )
        if not ok:
            raise SpeechError(
                f"viseme map {path}: {phone!r} maps to {value!r}; give a label, "
                '{"label": weight, ...} or null'
            )
        for label, weight in value.items() if isinstance(value, dict) else ():
            if not _finite(weight):
                shown = (
                    repr(weight) if len(repr(weight)) <= 24 else f"of {len(repr(weight))} digits"
                )
                raise SpeechError(
                    f"viseme map {path}: {phone!r} gives {label!r} a weight {shown}; "
                    "weights must be finite numbers"
                )
    return dict(doc)


def _finite(number: int | float) -> bool:
    try:
        return math.isfinite(number)
    except OverflowError:  # an integer too long for a float
        return False


def _labels_needed(targets) -> set[str]:
    needed: set[str] = set()
    for value in targets:
        if isinstance(value, str):
            needed.add(value)
        elif isinstance(value, Mapping):
            needed.update(value)
    return needed


def load_visemes(baseset) -> dict[str, np.ndarray] | None:
    """The learned shapes stored beside a loaded base set (``visemes.json``), or None.

    Returns
    -------
    dict of label -> (n, 2) float64 points in the bases' frame, or None when the
    base set was not loaded from a folder or has no ``visemes.json``.
    """
    if baseset.source is None:
        return None
    path = Path(baseset.source).parent / VISEMES_JSON
    if not path.is_file():
        return None
    try:
        # utf-8-sig: a byte-order mark, as Windows editors write, is no JSON
        doc = json.loads(read_text_file(path, encoding="utf-8-sig"))
        items = doc["shapes"].items()
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError) as exc:
        raise SpeechError(f"{path}: not a lipgl viseme table ({exc})") from None
    shapes = {}
    for key, value in items:
        try:
            shapes[str(key)] = np.asarray(value, dtype=np.float64)
        except (ValueError, TypeError, OverflowError, RecursionError) as exc:
            # OverflowError: an integer too long for a float
            raise SpeechError(
                f"{path}: viseme {str(key)!r} is no list of [x, y] points ({exc}): learn "
                "them again with lipgl visemes"
            ) from None
    for label, points in shapes.items():
        if points.shape != (baseset.n, 2) or not np.isfinite(points).all():
            raise SpeechError(
                f"{path}: viseme {label!r} has points of shape {points.shape}, the base set "
                f"{baseset.n} points: learn them again with lipgl visemes"
            )
    if doc.get("scheme") is not None:
        learned = Scheme.from_json(doc["scheme"], str(path), SpeechError)
        if baseset.scheme not in (None, learned):
            raise SpeechError(
                f"{path}: learned on the scheme {doc['scheme']!r}, not the base set's"
            )
    return shapes


def save_visemes(
    folder: str | os.PathLike[str],
    shapes: Mapping[str, np.ndarray],
    scheme: str | None = None,
    source: str | None = None,
) -> Path:
    """Write learned viseme shapes as ``visemes.json`` in a base-set folder (atomically).

    Parameters
    ----------
    shapes : dict of label -> (n, 2) float points in the bases' frame
    """
    doc = {
        "format": "lipgl-visemes",
        "version": 1,
        "scheme": scheme,
        "source": source,
        "shapes": {k: np.round(np.asarray(v, float), 3).tolist() for k, v in shapes.items()},
    }
    return atomic_write_text(Path(folder) / VISEMES_JSON, json.dumps(doc) + "\n")


def target_keys(
    baseset,
    mapping: Mapping[str, object] = DEFAULT_MAP,
    visemes: Mapping[str, np.ndarray] | None = None,
) -> dict[str, object]:
    """The keyframe shape (lipgl.drive.keyframe ``Key``) of every label the map needs.

    A label that is a base of ``baseset`` is that base; otherwise its learned
    shape (``visemes``, default :func:`load_visemes`).

    Returns
    -------
    dict of label -> base label or (n, 2) points

    Raises
    ------
    SpeechError
        A label neither a base nor learned: names the missing labels and what to do.
    """
    needed = _labels_needed(mapping.values())
    if visemes is None:
        visemes = load_visemes(baseset) or {}
    keys: dict[str, object] = {}
    missing = []
    for label in sorted(needed):
        if label in baseset.labels:
            keys[label] = label
        elif label in visemes:
            keys[label] = np.asarray(visemes[label], dtype=np.float64)
        else:
            missing.append(label)
    if missing:
        raise SpeechError(
            f"the base set has no base labelled {missing} (its labels are "
            f"{list(baseset.labels)}) and no {VISEMES_JSON} with them: learn them from a clip "
            "of the same person with `lipgl visemes CLIP --bases DIR`, or give a mapping= "
            "onto its labels"
        )
    return keys
