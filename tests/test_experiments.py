"""The experiment scripts' own parts that need no shared clips."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the class is made
    spec.loader.exec_module(module)
    return module


def test_blink_experiment_skips_cleanly_without_data(tmp_path, capsys):
    out = tmp_path / "docs"
    assert _script("blink").main(["--data", str(tmp_path / "absent"), "--out", str(out)]) == 0
    assert "no data folder at" in capsys.readouterr().out
    assert not out.exists()


class _Echo:
    """A renderer that returns the weights it is asked to draw with."""

    def render(self, shape, weights):
        return np.asarray(weights)


def _lips(y: float) -> np.ndarray:
    """(48, 2) a shape whose lip points all sit at height y."""
    shape = np.zeros((48, 2))
    shape[:20, 1] = y
    return shape


def test_learned_weights_come_from_the_partner_drive_only():
    mouth = _script("mouth")
    lips = list(range(20))
    # The partner drive: shut lips (y=0) were best drawn by base 0, open (y=10) by base 1.
    partner = [(_lips(y)[lips], np.array([1.0, 0.0])) for y in (0.0, 0.2, -0.2)]
    partner += [(_lips(y)[lips], np.array([0.0, 1.0])) for y in (10.0, 10.2, 9.8)]
    # The drive's own table says the opposite: it must never be read.
    own = [(s, w[::-1]) for s, w in partner]
    learned = mouth.Learned({"x within": own, "x cross": partner}, {"x within": "x cross"})
    learned.drive = "x within"

    def draw(y: float) -> np.ndarray:
        return learned(
            SimpleNamespace(shape=_lips(y), weights=np.array([0.5, 0.5]), renderer=_Echo())
        )

    assert draw(0.1)[0] > 0.99
    assert draw(9.9)[1] > 0.99
    # far from every training frame: lipgl's own weights
    np.testing.assert_allclose(draw(500.0), [0.5, 0.5])


def test_dub_experiment_reads_its_data_and_out_options(tmp_path, capsys):
    dub = _script("dub")
    out = tmp_path / "docs"
    assert dub.main(["--data", str(tmp_path / "absent"), "--out", str(out)]) == 0
    assert f"{tmp_path / 'absent' / 'grid'} is missing" in capsys.readouterr().err
    assert not out.exists()
    assert dub.DOC == out / "dub.md" and dub.FOOTAGE == tmp_path / "absent" / "grid" / "pwij3p.mpg"
    # the Speed section alone needs a page to rewrite
    assert dub.main(["--out", str(out), "--speed-only"]) == 2
    assert "run without --speed-only first" in capsys.readouterr().out


def test_interrupt_commands_quick_mode(tmp_path):
    """The 120-run script's quick mode: render and batch, interrupted, nothing damaged."""
    interrupt_commands = _script("interrupt_commands")
    page = tmp_path / "page.md"
    argv = ["--runs", "2", "--commands", "render,batch", "--within", "2", "--out", str(page)]
    assert interrupt_commands.main(argv) == 0
    text = page.read_text()
    assert "All commands: 2 of 2 runs passed." in text
    assert "| render | 1 | 1 |" in text and "| batch | 1 | 1 |" in text


def test_other_voices_experiment_skips_cleanly_without_data(tmp_path, capsys):
    out = tmp_path / "docs"
    argv = ["--data", str(tmp_path / "absent"), "--out", str(out)]
    assert _script("other_voices").main(argv) == 0
    assert "no data folder at" in capsys.readouterr().out
    assert not out.exists()


def test_other_voices_trims_phones_to_the_voiced_span():
    """The aligner's last vowel held over the silence after the speech is cut back."""
    from lipgl.speech.audio import RATE
    from lipgl.speech.phones import Phone

    samples = np.zeros(RATE, np.int16)  # 1 s: loud from 0.2 s to 0.6 s only
    samples[int(0.2 * RATE) : int(0.6 * RATE)] = 8000
    phones = [Phone("SIL", 0.0, 0.1), Phone("AA", 0.1, 0.9), Phone("SIL", 0.9, 1.0)]
    got = _script("other_voices").trimmed(phones, samples)
    assert [(p.label, round(p.start, 2), round(p.end, 2)) for p in got] == [
        ("SIL", 0.0, 0.2),
        ("AA", 0.2, 0.6),
        ("SIL", 0.6, 1.0),
    ]
