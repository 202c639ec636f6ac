"""The CLI's progress bar (tqdm): a terminal only, after the delay, an ETA for a known total.

Issue #26: ``lipgl dub`` showed ``[###...###] 64/1 frames`` (a full bar from the
start, the unknown total taken as 1) and ``lipgl bases clip.mpg`` showed no bar
while it tracked the clip.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import pytest

from lipgl.cli.main import main
from lipgl.cli.progress import Progress

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA") or REPO.parent / "shared" / "data")
CLIP = DATA / "grid" / "bbaf2n.mpg"


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _lines(stream: io.StringIO) -> list[str]:
    """Each state the bar was drawn in (tqdm redraws the line after a carriage return)."""
    return [line.strip() for line in stream.getvalue().replace("\n", "\r").split("\r") if line]


def test_an_unknown_total_is_a_count_never_n_of_1():
    # dub's bar: Progress(0) and then bar(done) with no total. The old bar took the
    # total as 1: "[######...] 64/1 frames", full from the first frame, "ETA" 0:00.
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(0, label="dubbing", stream=stream, delay=0.0, clock=clock)
    for done in range(1, 65):
        clock.now += 0.04  # 25 frames a second
        bar(done)
    bar.close()
    lines = _lines(stream)
    assert lines[-1] == "dubbing: 64 frames [00:02, 25.00 frames/s]"
    for line in lines:
        assert "/1 " not in line and "%" not in line and "<" not in line  # no bar, no ETA


def test_a_known_total_shows_the_rate_and_the_time_left_without_the_start_up():
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(100, stream=stream, delay=0.0, clock=clock)
    clock.now += 30.0  # start-up: opening files, the GL context, the first frame
    bar(1)
    assert _lines(stream)[-1].endswith("1/100 frames [00:30<?, ? frames/s]")  # one item: no rate
    clock.now += 5.0  # then 10 frames a second
    bar(51)
    # 50 frames in 5 s: 10 a second (not 51 in 35 s), 49 left: 4.9 s
    assert _lines(stream)[-1].endswith("51/100 frames [00:35<00:04, 10.00 frames/s]")
    clock.now += 4.9
    bar(100)
    bar.close()
    assert stream.getvalue().endswith("\n")
    assert _lines(stream)[-1] == (
        "rendering: 100%|##########| 100/100 frames [00:39<00:00, 10.00 frames/s]"
    )


def test_the_total_learnt_late_gives_a_bar_and_a_count_past_it_a_count():
    # a tracker learns the frame count once the video is open; a probe may undercount
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(0, label="tracking", stream=stream, delay=0.0, clock=clock)
    clock.now += 1.0
    bar(4, 8)
    assert "4/8 frames" in _lines(stream)[-1]
    clock.now += 1.0
    bar(9, 8)
    assert _lines(stream)[-1].startswith("tracking: 9 frames [00:02,")


def test_no_bar_when_not_a_terminal():
    stream = io.StringIO()
    bar = Progress(10, stream=stream, delay=0.0)
    bar(5)
    bar(10)
    bar.close()
    assert stream.getvalue() == ""


def test_no_bar_when_quiet():
    stream = FakeTerminal()
    bar = Progress(10, stream=stream, enabled=False, delay=0.0)
    bar(5)
    bar(10)
    bar.close()
    assert stream.getvalue() == ""


def test_the_delay_holds_the_bar_back():
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(10, stream=stream, delay=5.0, clock=clock)
    clock.now += 1.0
    bar(1)
    clock.now += 2.0
    bar(3)
    assert stream.getvalue() == ""  # 3 s in: nothing yet
    clock.now += 3.0
    bar(6)
    # 5 frames in the 5 s since the first: 1 a second, 4 left
    assert _lines(stream)[-1].endswith("6/10 frames [00:06<00:04,  1.00 frames/s]")
    bar.close()


def test_a_quick_step_draws_nothing_at_all():
    stream, clock = FakeTerminal(), FakeClock()
    bar = Progress(10, stream=stream, delay=1.0, clock=clock)
    for done in range(1, 11):
        clock.now += 0.05
        bar(done)
    bar.close()  # finished within the delay: no final line either
    assert stream.getvalue() == ""


def test_a_subclass_counts_its_own_items_with_a_note():
    # lipgl batch's bar counts clips and says how many failed
    from lipgl.cli.batch import _JobBar

    stream, clock = FakeTerminal(), FakeClock()
    bar = _JobBar(4, label="batch", stream=stream, delay=0.0, clock=clock)
    clock.now += 2.0
    bar(1)
    bar.failed = 1
    clock.now += 2.0
    bar(2)
    bar.close()
    assert _lines(stream)[-1].endswith("2/4 clips [00:04<00:04,  0.50 clips/s, (1 failed)]")


def test_lipgl_bases_passes_a_tracking_bar_and_closes_it(tmp_path, monkeypatch):
    # The old cmd_bases tracked the clip with no bar at all.
    from lipgl.cli import bases

    made = []

    class Recorder:
        def __init__(self, args, total, label="rendering"):
            self.label, self.calls, self.closed = label, [], False
            made.append(self)

        def __call__(self, done, total=None):
            self.calls.append((done, total))

        def close(self):
            self.closed = True

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.close()

    def tracking(video, progress=None, **kwargs):
        progress(1, 2)
        progress(2, 2)
        raise bases.InputError("stop after the tracking")

    monkeypatch.setattr(bases, "progress_bar", Recorder)
    monkeypatch.setattr(bases, "bases_from_video", tracking)
    clip = tmp_path / "clip.mpg"
    clip.write_bytes(b"")
    assert main(["bases", str(clip), "-o", str(tmp_path / "set")]) == 1
    (bar,) = made
    assert bar.label == "tracking" and bar.calls == [(1, 2), (2, 2)] and bar.closed


@pytest.mark.realdata
def test_bases_from_video_reports_the_tracking():
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    if not CLIP.is_file():
        pytest.skip(f"shared clip {CLIP} not found (set LIPGL_DATA)")
    from lipgl import video
    from lipgl.realface.bases import bases_from_video

    calls: list[tuple[int, int]] = []
    bases = bases_from_video(CLIP, m=4, progress=lambda done, total: calls.append((done, total)))
    frames = video.probe(CLIP)["frames"]
    assert bases.m == 4
    assert calls == [(i, frames) for i in range(1, frames + 1)]
