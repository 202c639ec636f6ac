"""The CLI's progress bar: shown only on a terminal, only for work longer than the delay."""

import io

from lipgl.cli.progress import Progress


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_drawn_on_a_terminal_after_the_delay():
    stream = FakeTerminal()
    bar = Progress(10, stream=stream, delay=0.0)
    for done in range(1, 11):
        bar(done)
    bar.close()
    text = stream.getvalue()
    assert "10/10 frames" in text and text.endswith("\n")


def test_no_bar_when_not_a_terminal():
    stream = io.StringIO()
    bar = Progress(10, stream=stream, delay=0.0)
    bar(5)
    bar(10)
    bar.close()
    assert stream.getvalue() == ""


def test_no_bar_when_quiet_or_quick():
    quiet, quick = FakeTerminal(), FakeTerminal()
    Progress(10, stream=quiet, enabled=False, delay=0.0)(10)
    bar = Progress(10, stream=quick, delay=60.0)
    bar(3)  # well before the delay, and not finished: nothing drawn
    bar.close()
    assert quiet.getvalue() == "" and quick.getvalue() == ""


def test_total_learned_late():
    stream = FakeTerminal()
    bar = Progress(0, stream=stream, delay=0.0)
    bar(4, 8)
    assert "4/8 frames" in stream.getvalue()
