"""The CLI's progress bar: shown only on a terminal, only for work longer than the delay."""

import io

from lipgl.cli.progress import Progress, format_duration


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


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_rate_leaves_out_start_up_and_the_eta_follows_from_it():
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(100, stream=stream, delay=0.0, clock=clock)
    clock.now += 30.0  # start-up: opening files, the GL context, the first frame
    bar(1)
    clock.now += 9.0  # then 10 frames a second
    bar(91)
    last = stream.getvalue().split("\r")[-1]
    assert "91/100 frames" in last
    assert " 10.0 fps" in last  # not 91 / 39 s = 2.3 fps
    assert "0:39 elapsed" in last  # elapsed counts from the start, start-up included
    assert "ETA 0:00" in last or "ETA 0:01" in last  # 9 frames at 10 fps: 0.9 s
    clock.now += 0.9
    bar(100)
    final = stream.getvalue().split("\r")[-1]
    assert "100/100 frames" in final and "ETA" not in final and "0:39 elapsed" in final


def test_no_rate_or_eta_before_a_second_item():
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(10, stream=stream, delay=0.0, clock=clock)
    clock.now += 5.0
    bar(1)
    last = stream.getvalue().split("\r")[-1]
    assert "--- fps" in last and "ETA --:--" in last and "0:05 elapsed" in last


def test_a_shorter_line_covers_the_longer_one_before_it():
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(10, stream=stream, delay=0.0, clock=clock)
    bar(1)  # "--- fps ... ETA --:--": the longest form
    clock.now += 1.0
    bar(5)
    first, second = stream.getvalue().split("\r")[1:]
    assert len(second) >= len(first.rstrip())


def test_format_duration():
    assert format_duration(0) == "0:00"
    assert format_duration(75.9) == "1:15"
    assert format_duration(3725) == "1:02:05"
