"""Tests of lipgl.video.write in this process: its refusals word for word, the
boundaries of its checks, the sound it muxes, its clean-up and its encoder thread.

tests/test_video.py checks the round trip; these pin what a writer that was subtly
wrong would still get past it (a message, a boundary, a default, a thread detail).
"""

from __future__ import annotations

import os
import re
import resource
import signal
import threading
import time
import wave
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from lipgl._checks import check_video_size
from lipgl.errors import InputError, VideoError
from lipgl.video import write as vw
from lipgl.video.write import (
    VideoWriter,
    _AudioSource,
    _check_frame,
    _fps_fraction,
    check_video_output,
    write_video,
)

SOUND_HINT = "give a wav, mp3, m4a or other file with an audio track"


def grey(value: int, width: int = 32, height: int = 24) -> np.ndarray:
    """A flat grey frame."""
    return np.full((height, width, 3), value % 256, np.uint8)


def grey_noise(seed: int, width: int, height: int) -> np.ndarray:
    """Random grey pixels: neutral chroma, so crf 0 gives them back within rounding."""
    values = np.random.default_rng(seed).integers(16, 240, (height, width), dtype=np.uint8)
    return np.repeat(values[:, :, None], 3, axis=2)


def noise(seed: int) -> np.ndarray:
    """A seeded noise picture: x264 cannot squeeze it, so packets come out large."""
    return np.random.default_rng(seed).integers(0, 256, (64, 64, 3), dtype=np.uint8)


def tone_wav(path: Path, rate: int, seconds: float, channels: int = 1) -> Path:
    """A 440 Hz tone (amplitude 12000 / 32768) in every channel, 16-bit PCM."""
    t = np.arange(int(round(seconds * rate))) / rate
    samples = (np.sin(2 * np.pi * 440.0 * t) * 12_000).astype("<i2")
    return pcm_wav(path, rate, np.repeat(samples[:, None], channels, axis=1))


def pcm_wav(path: Path, rate: int, samples: np.ndarray) -> Path:
    """Write (n, channels) int16 samples as a WAV file."""
    with wave.open(str(path), "wb") as f:
        f.setnchannels(samples.shape[1])
        f.setsampwidth(2)
        f.setframerate(rate)
        f.writeframes(samples.astype("<i2").tobytes())
    return path


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".partial-" in p.name)


def x264_options(path: Path) -> dict[str, str]:
    """The settings x264 writes into the stream (its SEI), as a dict."""
    found = re.search(rb"x264 - core .*? options: (.*?)\x00", path.read_bytes(), re.S)
    assert found, f"no x264 settings in {path}"
    return dict(item.split("=", 1) for item in found.group(1).decode().split() if "=" in item)


def open_fds_on(folder: Path) -> list[str]:
    """The files inside ``folder`` this process holds open (Linux /proc)."""
    names = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:  # the listing's own descriptor, closed meanwhile
            continue
        if target.startswith(str(folder)):
            names.append(target)
    return names


_Thread = threading.Thread  # kept: one test stands in for threading.Thread


def in_thread(call, seconds: float = 30.0):
    """Run ``call()`` in a helper thread; fail (instead of hanging) if it does not return."""
    result: dict = {}

    def run() -> None:
        try:
            result["value"] = call()
        except BaseException as exc:  # handed to the test
            result["error"] = exc

    helper = _Thread(target=run, daemon=True)
    helper.start()
    helper.join(seconds)
    assert not helper.is_alive(), f"write_video did not return within {seconds} s"
    if "error" in result:
        raise result["error"]
    return result.get("value")


# --- check_video_output: each refusal, whole --------------------------------------


def test_a_folder_is_refused_with_an_example_file_name(tmp_path: Path) -> None:
    """The folder refusal names the folder and suggests a file inside it."""
    with pytest.raises(VideoError) as info:
        check_video_output(tmp_path)
    assert str(info.value) == (
        f"cannot write video {str(tmp_path)!r}: it is a folder; give a file name such as "
        f"{str(tmp_path / 'out.mp4')!r}"
    )


@pytest.mark.parametrize(
    ("name", "what"),
    [("out.avi", "suffix '.avi'"), ("out", "no suffix"), ("o.MP3", "suffix '.MP3'")],
)
def test_a_bad_suffix_is_refused_by_name(tmp_path: Path, name: str, what: str) -> None:
    """The suffix refusal says which suffix (or that there is none) and lists the good ones."""
    with pytest.raises(VideoError) as info:
        check_video_output(tmp_path / name)
    assert str(info.value) == (
        f"cannot write video {str(tmp_path / name)!r}: it has {what}; lipgl writes H.264 to "
        ".mp4, .m4v, .mov, .mkv files (the suffix picks the container)"
    )


@pytest.mark.parametrize("parent", ["missing", "afile"])
def test_a_missing_or_file_folder_is_refused_whole(tmp_path: Path, parent: str) -> None:
    """A folder that does not exist, or is a file, is refused naming the path and it."""
    (tmp_path / "afile").write_text("x")
    path = tmp_path / parent / "out.mp4"
    with pytest.raises(VideoError) as info:
        check_video_output(path)
    why = {
        "missing": f"the folder {str(path.parent)!r} does not exist; create it first or choose "
        "another output path",
        "afile": f"{str(path.parent)!r} is not a folder; choose another output path",
    }[parent]
    assert str(info.value) == f"cannot write video {str(path)!r}: {why}"


@pytest.mark.parametrize("allowed", [os.R_OK | os.X_OK, os.R_OK | os.W_OK], ids=["r-x", "rw-"])
def test_a_folder_without_write_or_search_permission_is_refused(
    tmp_path: Path, monkeypatch, allowed: int
) -> None:
    """A folder lacking either write or search (x) permission is refused, whole message.

    os.access is stood in for (as root it says yes to everything): it grants
    ``allowed`` on the folder only.
    """
    real_access = os.access
    folder = tmp_path / "locked"
    folder.mkdir()

    def access(path, mode, *args, **kwargs):
        if Path(path) == folder:
            return mode & ~allowed == 0
        return real_access(path, mode, *args, **kwargs)

    monkeypatch.setattr(vw.os, "access", access)
    path = folder / "out.mp4"
    with pytest.raises(VideoError) as info:
        check_video_output(path)
    assert str(info.value) == (
        f"cannot write video {str(path)!r}: the folder {str(folder)!r} is not writable; "
        "choose another output path"
    )
    with pytest.raises(VideoError, match="is not writable"):
        VideoWriter(path, fps=25)
    assert list(folder.iterdir()) == []


def test_a_fifo_named_like_a_video_is_refused(tmp_path: Path) -> None:
    """A FIFO at the path is refused as VideoError, naming the output as 'video'."""
    fifo = tmp_path / "pipe.mp4"
    os.mkfifo(fifo)
    message = (
        f"cannot write video {str(fifo)!r}: it is a FIFO (named pipe), not a regular file; "
        "lipgl replaces only regular files: choose a file name"
    )
    with pytest.raises(VideoError) as info:
        check_video_output(fifo)
    assert str(info.value) == message
    with pytest.raises(VideoError) as info:
        write_video(fifo, [grey(0)], fps=25, preset="ultrafast")
    assert str(info.value) == message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.mp4"]


# --- frame rate, frame checks ------------------------------------------------------


def test_the_time_base_denominator_stays_at_most_100000() -> None:
    """A rate whose best fraction needs a denominator over 100000 is rounded within it."""
    fraction = _fps_fraction(1 + 1 / 100_001)
    assert fraction.denominator <= 100_000
    assert fraction == Fraction(100_001, 100_000)  # the nearest such fraction


@pytest.mark.parametrize(
    ("shape", "size"),
    [((1, 5, 3), "5x1"), ((5, 1, 3), "1x5"), ((1, 1, 3), "1x1"), ((0, 7, 3), "7x0")],
)
def test_a_frame_under_2x2_is_refused_with_its_size(shape: tuple, size: str) -> None:
    """Either side under 2 is refused; the message gives W x H and the frame's index."""
    with pytest.raises(VideoError) as info:
        _check_frame(np.zeros(shape, np.uint8), 7)
    assert str(info.value) == f"frame 7: size {size} is too small"


@pytest.mark.parametrize("shape", [(2, 2, 3), (2, 5, 3), (5, 2, 3)])
def test_a_2_pixel_side_is_accepted(shape: tuple) -> None:
    """2 pixels is enough on either side; the frame comes back unchanged and contiguous."""
    frame = np.arange(np.prod(shape), dtype=np.uint8).reshape(shape)
    back = _check_frame(frame[:, ::-1], 0)  # a non-contiguous view
    assert back.flags.c_contiguous
    np.testing.assert_array_equal(back, frame[:, ::-1])


def test_the_dtype_refusal_is_whole_and_says_how_to_convert() -> None:
    """The dtype refusal gives the index, the dtype and the conversion."""
    with pytest.raises(VideoError) as info:
        _check_frame(np.zeros((4, 4, 3), np.float32), 3)
    assert str(info.value) == (
        "frame 3: expected dtype uint8, got float32; "
        "convert with np.clip(frame, 0, 255).astype(np.uint8)"
    )


def test_the_writer_names_the_frame_it_refuses(tmp_path: Path) -> None:
    """VideoWriter.write numbers frames from 0: the second one is 'frame 1'."""
    with VideoWriter(tmp_path / "out.mp4", fps=25, preset="ultrafast") as writer:
        writer.write(grey(0))
        with pytest.raises(VideoError) as info:
            writer.write(np.zeros((24, 32, 3)))
        assert str(info.value).startswith("frame 1: expected dtype uint8, got float64;")
    assert leftovers(tmp_path) == []


# --- the sound source --------------------------------------------------------------


def test_a_file_that_is_not_sound_is_refused_whole(tmp_path: Path) -> None:
    """A file FFmpeg cannot open: its name, FFmpeg's reason in brackets, the hint."""
    junk = tmp_path / "notes.wav"
    junk.write_text("this is not a sound file\n" * 100)
    with pytest.raises(VideoError) as info:
        _AudioSource(junk)
    pattern = rf"audio file {re.escape(repr(str(junk)))} could not be read as sound \(.+\); "
    assert re.fullmatch(pattern + re.escape(SOUND_HINT), str(info.value))


def test_a_file_without_sound_is_refused_whole(tmp_path: Path) -> None:
    """A video without a sound track is refused as 'no audio stream', with the hint."""
    silent = write_video(tmp_path / "silent.mp4", [grey(0)] * 2, 25, preset="ultrafast")
    with pytest.raises(VideoError) as info:
        _AudioSource(silent)
    assert str(info.value) == f"audio file {str(silent)!r} has no audio stream; {SOUND_HINT}"


def corrupt_adts(path: Path) -> Path:
    """An ADTS AAC file whose frame headers are intact but whose payloads are noise."""
    with av.open(str(path), "w", format="adts") as container:
        stream = container.add_stream("aac", rate=48_000)
        stream.layout = "mono"
        for i in range(12):
            samples = np.random.default_rng(i).uniform(-0.5, 0.5, (1, 1024)).astype(np.float32)
            frame = av.AudioFrame.from_ndarray(samples, format="fltp", layout="mono")
            frame.sample_rate = 48_000
            frame.pts = i * 1024
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode(None):
            container.mux(packet)
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(0)
    offset, frames = 0, 0
    while offset + 7 <= len(data):
        assert data[offset] == 0xFF and data[offset + 1] & 0xF0 == 0xF0, "not an ADTS header"
        length = ((data[offset + 3] & 3) << 11) | (data[offset + 4] << 3) | (data[offset + 5] >> 5)
        if frames >= 2:  # the first two stay good, so the stream opens as AAC
            data[offset + 7 : offset + length] = rng.integers(
                0, 256, length - 7, np.uint8
            ).tobytes()
        offset += length
        frames += 1
    path.write_bytes(bytes(data))
    return path


def test_a_sound_that_fails_to_decode_is_refused_whole(tmp_path: Path) -> None:
    """A decoding failure part way names the file and gives FFmpeg's reason."""
    bad = corrupt_adts(tmp_path / "bad.aac")
    source = _AudioSource(bad)
    try:
        with pytest.raises(VideoError) as info:
            for _ in range(100):
                source.take(4096)
    finally:
        source.close()
    pattern = rf"audio file {re.escape(repr(str(bad)))} could not be decoded: .+"
    assert re.fullmatch(pattern, str(info.value))


@pytest.mark.parametrize(
    ("source_rate", "rate"),
    [(44_100, 44_100), (22_050, 22_050), (8_000, 8_000), (48_000, 48_000), (10_000, 48_000)],
)
def test_the_sound_keeps_its_rate_if_aac_has_it_else_48k(
    tmp_path: Path, source_rate: int, rate: int
) -> None:
    """A rate AAC can encode is kept; another (10 kHz) is resampled to 48 kHz."""
    source = _AudioSource(tone_wav(tmp_path / "t.wav", source_rate, 0.1))
    try:
        assert source.rate == rate
    finally:
        source.close()


@pytest.mark.parametrize(
    ("channels", "layout", "kept"), [(1, "mono", 1), (2, "stereo", 2), (4, "stereo", 2)]
)
def test_mono_stays_mono_and_more_channels_become_stereo(
    tmp_path: Path, channels: int, layout: str, kept: int
) -> None:
    """One channel stays mono; two or more are mixed to stereo, for half a second of sound."""
    source = _AudioSource(tone_wav(tmp_path / "t.wav", 48_000, 0.5, channels))
    try:
        assert (source.layout, source.channels) == (layout, kept)
        second = source.take(48_000)
    finally:
        source.close()
    assert second.shape == (kept, 48_000) and second.dtype == np.float32
    # The tone fills the first half second in every channel, silence the rest.
    assert np.abs(second[:, 1_000:23_000]).max(axis=1).min() > 0.1
    assert not second[:, 24_100:].any()


def test_samples_come_back_exactly_and_in_order(tmp_path: Path) -> None:
    """At an AAC rate the samples are the WAV's, scaled to [-1, 1), from the first one."""
    ramp = (1000 + np.arange(3000)).astype(np.int16)[:, None]
    source = _AudioSource(pcm_wav(tmp_path / "ramp.wav", 48_000, ramp))
    try:
        first = source.take(5)
        then = source.take(2000)
        rest = source.take(1500)
        after = source.take(7)
    finally:
        source.close()
    expected = ramp[:, 0].astype(np.float32) / 32768
    np.testing.assert_allclose(first[0], expected[:5], rtol=0, atol=1e-7)
    np.testing.assert_allclose(then[0], expected[5:2005], rtol=0, atol=1e-7)
    # 995 samples left: then silence, exactly as many as asked for.
    assert rest.shape == (1, 1500) and after.shape == (1, 7)
    np.testing.assert_allclose(rest[0, :995], expected[2005:], rtol=0, atol=1e-7)
    assert not rest[0, 995:].any() and not after.any()


def test_a_resampled_sound_keeps_its_length_and_dtype(tmp_path: Path) -> None:
    """10 kHz -> 48 kHz: half a second stays half a second, float32 to the very end."""
    source = _AudioSource(tone_wav(tmp_path / "t.wav", 10_000, 0.5))
    try:
        second = source.take(48_000)
    finally:
        source.close()
    assert second.shape == (1, 48_000) and second.dtype == np.float32
    assert np.abs(second[0, 22_000:23_500]).max() > 0.2  # still the tone near 0.47 s
    assert not second[0, 24_500:].any()


# --- VideoWriter's settings --------------------------------------------------------


def test_the_writer_defaults_before_the_first_frame(tmp_path: Path) -> None:
    """crf 18, preset medium, fps as a float; nothing known about the size yet."""
    writer = VideoWriter(tmp_path / "out.mp4", fps=np.float32(25))
    try:
        assert writer.crf == 18 and writer.preset == "medium"
        assert writer.fps == 25.0 and type(writer.fps) is float
        assert writer.size is None and writer.encoded_size is None
        assert writer.padded is False
        assert writer.frames_written == 0
    finally:
        writer.abort()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("crf", [0, 0.5, 50.5, 51])
def test_crf_from_0_to_51_is_accepted(tmp_path: Path, crf: float) -> None:
    """Both ends of 0..51 are accepted (0 is lossless)."""
    writer = VideoWriter(tmp_path / "out.mp4", fps=25, crf=crf)
    writer.abort()
    assert writer.crf == crf


@pytest.mark.parametrize("crf", [-0.5, 51.5, 52, "18", None])
def test_crf_outside_0_to_51_is_refused_whole(tmp_path: Path, crf: object) -> None:
    """Past either end, or not a number: refused with the value."""
    with pytest.raises(VideoError) as info:
        VideoWriter(tmp_path / "out.mp4", fps=25, crf=crf)
    assert str(info.value) == f"crf must be a number from 0 to 51, got {crf!r}"
    assert list(tmp_path.iterdir()) == []


def test_an_unknown_preset_is_refused_with_the_list() -> None:
    """The preset refusal lists every x264 preset, comma separated."""
    with pytest.raises(VideoError) as info:
        VideoWriter("never.mp4", fps=25, preset="warp")
    assert str(info.value) == (
        "unknown x264 preset 'warp'; use one of ultrafast, superfast, veryfast, faster, "
        "fast, medium, slow, slower, veryslow, placebo"
    )


@pytest.mark.parametrize("size", [(1, 100), (100, 1), (1, 1), (0, 0)])
def test_a_size_under_2x2_is_refused_whole(tmp_path: Path, size: tuple) -> None:
    """Either side of ``size`` under 2 is refused, quoting it."""
    with pytest.raises(VideoError) as info:
        VideoWriter(tmp_path / "out.mp4", fps=25, size=size)
    assert str(info.value) == f"video size must be at least 2x2, got {size!r}"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("size", [(2, 2), (2, 50), (50, 2), (np.int64(4), 6.0)])
def test_a_2_pixel_size_is_accepted(tmp_path: Path, size: tuple) -> None:
    """2 is enough on either side; the size is kept as two ints."""
    writer = VideoWriter(tmp_path / "out.mp4", fps=25, size=size)
    writer.abort()
    assert writer.size == tuple(int(v) for v in size)
    assert all(type(v) is int for v in writer.size)


def test_a_temporary_file_that_cannot_be_made_is_a_video_error(tmp_path: Path) -> None:
    """A name so long that the hidden temporary name beside it is too long for the file
    system: VideoError naming the path, nothing left behind, the sound file released."""
    wav = tone_wav(tmp_path / "t.wav", 44_100, 0.1)
    path = tmp_path / ("a" * 246 + ".mp4")  # 250 characters: fine; its temporary name is not
    with pytest.raises(VideoError) as info:
        VideoWriter(path, fps=25, audio=wav)
    assert str(info.value) == f"cannot write {str(path)!r}: File name too long"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.wav"]
    assert open_fds_on(tmp_path) == []


def test_an_m4v_file_is_written_by_the_mp4_muxer(tmp_path: Path) -> None:
    """.m4v is MP4 (brand isom), not what FFmpeg would guess from the name."""
    brands = {}
    for suffix in (".mp4", ".m4v"):
        out = write_video(tmp_path / f"out{suffix}", [grey(0)] * 2, 25, preset="ultrafast")
        with av.open(str(out)) as container:
            brands[suffix] = container.metadata.get("major_brand")
    assert brands == {".mp4": "isom", ".m4v": "isom"}


# --- what reaches the stream ------------------------------------------------------


def test_crf_and_preset_reach_x264(tmp_path: Path) -> None:
    """The defaults (crf 18, medium) and given values reach x264, through both APIs."""
    with VideoWriter(tmp_path / "d.mp4", fps=25) as writer:
        writer.write(grey(0))
    defaults = x264_options(tmp_path / "d.mp4")
    assert defaults["crf"] == "18.0" and defaults["subme"] == "7"  # medium: subme 7
    with VideoWriter(tmp_path / "g.mp4", fps=25, crf=23.5, preset="ultrafast") as writer:
        writer.write(grey(0))
    given = x264_options(tmp_path / "g.mp4")
    assert given["crf"] == "23.5" and given["subme"] == "0"  # ultrafast: subme 0
    write_video(tmp_path / "wd.mp4", [grey(0)], 25)
    assert x264_options(tmp_path / "wd.mp4")["crf"] == "18.0"
    assert x264_options(tmp_path / "wd.mp4")["subme"] == "7"
    write_video(tmp_path / "wg.mp4", [grey(0)], 25, crf=30, preset="ultrafast")
    assert x264_options(tmp_path / "wg.mp4")["crf"] == "30.0"
    assert x264_options(tmp_path / "wg.mp4")["subme"] == "0"


def test_the_stream_is_tagged_bt709_primaries_and_transfer(tmp_path: Path) -> None:
    """Primaries and transfer are tagged BT.709 (1), as the matrix is."""
    out = write_video(tmp_path / "out.mp4", [grey(0)] * 2, 25, preset="ultrafast")
    with av.open(str(out)) as container:
        ctx = container.streams.video[0].codec_context
        assert int(ctx.color_primaries) == 1
        assert int(ctx.color_trc) == 1


@pytest.mark.parametrize(("height", "width"), [(26, 33), (33, 26), (23, 29)])
def test_odd_sides_are_padded_at_the_end_by_repeating_the_edge(
    tmp_path: Path, height: int, width: int
) -> None:
    """The picture stays where it was, and one row / column is added after the last one.

    Grey noise at crf 0 comes back within rounding, so a shift by one pixel shows.
    """
    frame = grey_noise(1, width, height)
    with VideoWriter(tmp_path / "odd.mp4", fps=25, crf=0, preset="ultrafast") as writer:
        writer.write(frame)
    encoded = (width + width % 2, height + height % 2)
    assert writer.padded is True and writer.encoded_size == encoded
    with av.open(str(tmp_path / "odd.mp4")) as container:
        back = next(container.decode(video=0)).to_ndarray(format="rgb24").astype(int)
    assert back.shape == (encoded[1], encoded[0], 3)
    expected = np.pad(frame, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
    assert np.abs(back - expected).max() <= 3


def test_frames_are_numbered_from_0_in_frame_units(tmp_path: Path) -> None:
    """Frame k is shown at k / fps."""
    out = write_video(tmp_path / "out.mp4", [grey(i * 40) for i in range(4)], 25)
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        times = [float(f.pts * stream.time_base) for f in container.decode(stream)]
    assert times == pytest.approx([0.0, 0.04, 0.08, 0.12])


@pytest.mark.parametrize(
    ("rate", "seconds", "frames"),
    [(44_100, 1.0, 25), (48_000, 1.0, 10), (22_050, 0.3, 7), (44_100, 0.2, 9)],
)
def test_the_sound_track_is_exactly_as_long_as_the_video(
    tmp_path: Path, rate: int, seconds: float, frames: int
) -> None:
    """frames / fps seconds of sound, to the sample, starting at 0, at the source's rate:
    a tail shorter than one AAC frame is muxed too, and no more than it."""
    wav = tone_wav(tmp_path / "t.wav", rate, seconds)
    out = write_video(tmp_path / "out.mp4", [grey(i) for i in range(frames)], 25, audio=wav)
    target = round(frames / 25 * rate)
    assert target % 1024 != 0  # a partial last AAC frame
    with av.open(str(out)) as container:
        stream = container.streams.audio[0]
        assert stream.codec_context.sample_rate == rate
        assert stream.time_base == Fraction(1, rate)
        assert stream.start_time == 0
        assert stream.duration == target
        packets = [(p.pts, p.duration) for p in container.demux(stream) if p.size]
    # Whole AAC frames from sample 0 (and one before it, the encoder's priming); the
    # last one ends where the video does.
    starts = [pts for pts, _ in packets]
    assert 0 in starts and all(pts % 1024 == 0 for pts in starts)
    assert packets[-1][0] + packets[-1][1] == target


# --- closing, aborting -------------------------------------------------------------


def test_no_frames_refusal_is_whole(tmp_path: Path) -> None:
    """Closing an empty writer names the path; nothing is left."""
    writer = VideoWriter(tmp_path / "out.mp4", fps=25)
    with pytest.raises(VideoError) as info:
        writer.close()
    assert (
        str(info.value)
        == f"no frames were written to {str(tmp_path / 'out.mp4')!r}; nothing to save"
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("end", ["close", "abort"])
def test_writing_after_the_end_is_refused(tmp_path: Path, end: str) -> None:
    """After close() or abort(), write() refuses, naming the path; close() gives the path."""
    path = tmp_path / "out.mp4"
    writer = VideoWriter(path, fps=25, preset="ultrafast")
    writer.write(grey(0))
    getattr(writer, end)()
    with pytest.raises(VideoError) as info:
        writer.write(grey(1))
    assert str(info.value) == f"video {str(path)!r} is already closed"
    assert writer.close() == path
    assert path.exists() is (end == "close")
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("first", ["close", "abort"])
def test_ending_twice_with_sound_is_harmless(tmp_path: Path, first: str) -> None:
    """close() or abort(), then abort() and close() again: no error, files as after the first."""
    wav = tone_wav(tmp_path / "t.wav", 44_100, 0.2)
    path = tmp_path / "out.mp4"
    writer = VideoWriter(path, fps=25, preset="ultrafast", audio=wav)
    writer.write(grey(0))
    getattr(writer, first)()
    writer.abort()
    writer.abort()
    assert writer.close() == path
    assert path.exists() is (first == "close")
    assert leftovers(tmp_path) == []


def test_abort_lets_go_of_the_temporary_file_and_the_sound(tmp_path: Path) -> None:
    """While writing, the process holds the temporary file (and the sound) open;
    after abort() it holds nothing in the folder, not even a deleted file."""
    wav = tone_wav(tmp_path / "t.wav", 44_100, 0.2)
    writer = VideoWriter(tmp_path / "out.mp4", fps=25, preset="ultrafast", audio=wav)
    for i in range(60):  # until the muxer has opened its file (x264 holds a few frames)
        writer.write(noise(i))
        held = open_fds_on(tmp_path)
        if any(".partial-" in name for name in held):
            break
    assert any(".partial-" in name for name in held), held
    assert str(wav) in held
    writer.abort()
    assert open_fds_on(tmp_path) == []
    assert list(tmp_path.iterdir()) == [wav]


def test_a_failing_write_is_a_video_error_naming_the_frame(tmp_path: Path, file_size_limit) -> None:
    """When the file cannot grow, write() raises VideoError with the frame and the path."""
    path = tmp_path / "out.mp4"
    path.write_bytes(b"old")
    writer = VideoWriter(path, fps=25, preset="ultrafast")
    writer.write(noise(0))
    file_size_limit(0)
    with pytest.raises(VideoError) as info:
        for i in range(1, 40):
            writer.write(noise(i))
    file_size_limit(resource.RLIM_INFINITY)
    writer.abort()
    found = re.fullmatch(
        rf"writing frame (\d+) of {re.escape(repr(str(path)))} failed: .+", str(info.value)
    )
    assert found, str(info.value)
    assert int(found.group(1)) == writer.frames_written  # the frame that failed
    assert path.read_bytes() == b"old" and leftovers(tmp_path) == []


def test_a_failing_finish_is_a_video_error(tmp_path: Path, file_size_limit) -> None:
    """When the file cannot grow at close(), VideoError names the path; the old file stays."""
    path = tmp_path / "out.mp4"
    path.write_bytes(b"old")
    writer = VideoWriter(path, fps=25, preset="ultrafast")
    for i in range(5):
        writer.write(noise(i))
    (temp,) = [p for p in tmp_path.iterdir() if ".partial-" in p.name]
    file_size_limit(temp.stat().st_size)
    with pytest.raises(VideoError) as info:
        writer.close()
    file_size_limit(resource.RLIM_INFINITY)
    assert re.fullmatch(rf"finishing {re.escape(repr(str(path)))} failed: .+", str(info.value))
    assert path.read_bytes() == b"old" and leftovers(tmp_path) == []


# --- write_video's queue and encoder thread ---------------------------------------


def test_queue_size_below_1_is_refused_whole(tmp_path: Path) -> None:
    """queue_size 0 is refused with the value; nothing is made."""
    with pytest.raises(VideoError) as info:
        write_video(tmp_path / "out.mp4", [grey(0)], 25, queue_size=0)
    assert str(info.value) == "queue_size must be at least 1, got 0"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("queue_size", [1, 3, None])
def test_the_producer_runs_exactly_queue_size_2_frames_ahead(
    tmp_path: Path, queue_size: int | None
) -> None:
    """While the encoder is held at its first frame, the producer is asked for exactly
    queue_size + 2 frames (the one encoded, queue_size waiting, the one in hand); the
    default queue_size is 8."""
    expected = (queue_size or 8) + 2
    asked = []
    seen = []

    def progress(done: int) -> None:
        if done == 1:
            deadline = time.monotonic() + 10
            while len(asked) < expected and time.monotonic() < deadline:
                time.sleep(0.005)
            time.sleep(0.2)  # time to run further ahead, if it could
            seen.append(len(asked))

    def frames():
        for i in range(expected + 4):
            asked.append(i)
            yield grey(i)

    kwargs = {} if queue_size is None else {"queue_size": queue_size}
    write_video(tmp_path / "q.mp4", frames(), 25, preset="ultrafast", progress=progress, **kwargs)
    assert seen == [expected]


def test_each_frame_is_copied_when_taken(tmp_path: Path) -> None:
    """A producer that refills one buffer gets every frame encoded as it was yielded."""
    buffer = grey(0)
    values = [30 * i + 20 for i in range(7)]

    def frames():
        for value in values:
            buffer[:] = value
            yield buffer

    def progress(done: int) -> None:
        time.sleep(0.03)  # a slow encoder: the producer refills while frames wait

    out = write_video(tmp_path / "out.mp4", frames(), 25, crf=0, progress=progress, queue_size=4)
    with av.open(str(out)) as container:
        means = [f.to_ndarray(format="rgb24").mean() for f in container.decode(video=0)]
    assert means == pytest.approx(values, abs=2)


def test_a_slow_producer_is_waited_for(tmp_path: Path) -> None:
    """Pauses between frames (rendering taking long) do not end the encoder."""

    def frames():
        for i in range(3):
            time.sleep(0.3)
            yield grey(i)

    out = in_thread(lambda: write_video(tmp_path / "out.mp4", frames(), 25, preset="ultrafast"))
    with av.open(str(out)) as container:
        assert container.streams.video[0].frames == 3


def _one_slot_write(tmp_path: Path, frames, progress) -> Path:
    """write_video with a queue of one slot, in a thread of its own (see in_thread)."""
    return in_thread(
        lambda: write_video(
            tmp_path / "out.mp4",
            iter(frames),
            25,
            preset="ultrafast",
            progress=progress,
            queue_size=1,
        )
    )


def test_a_slow_encoder_is_waited_for(tmp_path: Path) -> None:
    """A producer waiting for a free slot waits on, and hands over every frame."""

    def progress(done: int) -> None:
        time.sleep(0.15)

    frames = [grey(i * 30) for i in range(5)]
    out = _one_slot_write(tmp_path, frames, progress)
    with av.open(str(out)) as container:
        assert container.streams.video[0].frames == 5


def test_an_encoder_failure_reaches_a_producer_waiting_for_a_slot(tmp_path: Path) -> None:
    """The encoder fails (frame 1 has another size) while the producer waits for a slot:
    the producer notices and raises the encoder's own error; nothing is left."""

    def progress(done: int) -> None:
        if done == 1:
            time.sleep(0.3)  # meanwhile the producer hands frame 1 and waits with frame 2

    frames = [grey(0), grey(1, width=40), grey(2), grey(3)]
    with pytest.raises(VideoError) as info:
        _one_slot_write(tmp_path, frames, progress)
    assert str(info.value) == (
        "frame 1: size 40x24 differs from the video's 32x24; every frame must have the same size"
    )
    assert list(tmp_path.iterdir()) == []


def test_an_encoder_that_ends_without_a_word_is_reported(tmp_path: Path, monkeypatch) -> None:
    """An encoder thread that stops without reporting an error (stood in for by a thread
    that does nothing): the producer says so once no slot comes free; nothing is left."""

    class Silent(threading.Thread):
        def run(self) -> None:
            pass

    monkeypatch.setattr(vw.threading, "Thread", Silent)
    frames = [grey(i) for i in range(4)]
    with pytest.raises(VideoError) as info:
        in_thread(lambda: write_video(tmp_path / "out.mp4", iter(frames), 25, queue_size=1))
    assert str(info.value) == "the video encoder stopped unexpectedly"
    assert list(tmp_path.iterdir()) == []


def test_the_encoder_is_a_named_daemon_thread(tmp_path: Path) -> None:
    """Encoding runs in a daemon thread named lipgl-video-encoder (called from the main thread)."""
    threads = []
    write_video(
        tmp_path / "out.mp4",
        [grey(0)] * 2,
        25,
        preset="ultrafast",
        progress=lambda done: threads.append(threading.current_thread()),
    )
    assert threading.current_thread() is threading.main_thread()
    assert {(t.name, t.daemon) for t in threads} == {("lipgl-video-encoder", True)}
    assert threads[0] is not threading.main_thread()


def test_a_set_up_failure_leaves_no_file(tmp_path: Path) -> None:
    """A failure before the encoder thread exists (range() of a float queue_size) still
    removes the temporary file, and is the error raised."""
    with pytest.raises(TypeError):
        write_video(tmp_path / "out.mp4", [grey(0)], 25, queue_size=2.5)
    assert list(tmp_path.iterdir()) == []


def slow_last_frame(wait: float):
    """A progress callback that sleeps ``wait`` at frame 2 and records when it is done."""
    started, finished = threading.Event(), threading.Event()

    def progress(done: int) -> None:
        if done == 2:
            started.set()
            time.sleep(wait)
            finished.set()

    return progress, started, finished


def test_a_producer_failure_waits_for_the_encoder(tmp_path: Path) -> None:
    """The producer fails while the encoder is busy: write_video raises only once the
    encoder has finished (the file is never closed under it)."""
    progress, started, finished = slow_last_frame(0.4)

    def frames():
        yield grey(0)
        yield grey(1)
        assert started.wait(10)
        raise RuntimeError("renderer broke")

    with pytest.raises(RuntimeError, match="^renderer broke$"):
        write_video(tmp_path / "out.mp4", frames(), 25, preset="ultrafast", progress=progress)
    assert finished.is_set()
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def python_ctrl_c():
    """Python's own SIGINT handler (KeyboardInterrupt), whatever the runner installed."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


class CtrlC:
    """Send SIGINT (Ctrl-C) to the main thread ``seconds`` after start(), unless disarmed
    first: a writer that returned too early must not get a stray Ctrl-C into pytest."""

    def __init__(self, seconds: float) -> None:
        self.armed = threading.Event()
        self.timer = threading.Timer(seconds, self.fire)

    def fire(self) -> None:
        if self.armed.is_set():
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

    def start(self) -> None:
        self.armed.set()
        self.timer.start()

    def disarm(self) -> None:
        self.armed.clear()
        self.timer.cancel()
        self.timer.join()


def _ctrl_c_while_the_encoder_is_busy(tmp_path: Path, failure: Exception | None, expected):
    """Frames 0 and 1, then (once frame 2's encoder work has begun, 0.6 s of it) a Ctrl-C
    0.15 s later, the generator ending or raising ``failure``: ``expected`` is raised only
    once the encoder is done, and no file is left."""
    progress, started, finished = slow_last_frame(0.6)
    ctrl_c = CtrlC(0.15)

    def frames():
        yield grey(0)
        yield grey(1)
        assert started.wait(10)
        ctrl_c.start()
        if failure is not None:
            raise failure

    try:
        with pytest.raises(expected):
            write_video(tmp_path / "out.mp4", frames(), 25, preset="ultrafast", progress=progress)
    finally:
        ctrl_c.disarm()
    assert finished.is_set()
    assert list(tmp_path.iterdir()) == []


def test_a_second_ctrl_c_while_cleaning_up_still_waits_for_the_encoder(
    tmp_path: Path, python_ctrl_c
) -> None:
    """The producer fails; a Ctrl-C lands while write_video waits for the busy encoder:
    it waits on, then raises the first error; the encoder was done before the file went."""
    _ctrl_c_while_the_encoder_is_busy(tmp_path, RuntimeError("renderer broke"), RuntimeError)


def test_ctrl_c_while_waiting_for_the_encoder_to_finish_waits_for_it(
    tmp_path: Path, python_ctrl_c
) -> None:
    """All frames are handed over; a Ctrl-C lands while write_video waits for the encoder
    to drain (encoder.join()): KeyboardInterrupt is raised only once the encoder is done."""
    _ctrl_c_while_the_encoder_is_busy(tmp_path, None, KeyboardInterrupt)


def _x264_opens(width: int, height: int) -> bool:
    """Whether libx264 itself opens a stream of this size (cheap: no frame is made)."""
    ctx = av.CodecContext.create("libx264", "w")
    ctx.width, ctx.height, ctx.pix_fmt = width, height, "yuv420p"
    ctx.time_base = Fraction(1, 25)
    try:
        ctx.open()
    except av.FFmpegError:
        return False
    return True


@pytest.mark.parametrize(
    "size",
    [(16128, 16128), (16254, 16254), (16256, 16256), (16384, 16128), (16384, 16130),
     (16384, 4), (16386, 4), (4, 16384), (4, 16386), (30000, 8000), (1920, 1080)],
)  # fmt: skip
def test_the_size_check_agrees_with_the_encoder_at_its_edges(size) -> None:
    # The encoder is the oracle: refusing what it opens, or passing what it cannot
    # (and so rendering gigabytes of frames before it says no), are both bugs.
    try:
        check_video_size(*size)
    except InputError:
        passed = False
    else:
        passed = True
    assert passed == _x264_opens(*size)


def test_an_oversized_video_is_refused_before_any_file(tmp_path: Path) -> None:
    out = tmp_path / "big.mp4"
    with pytest.raises(VideoError, match=r"^'.*big\.mp4': video size 16384x16384 is larger"):
        VideoWriter(out, 25, size=(16384, 16384))
    writer = VideoWriter(out, 25)  # size from the first frame: refused at that frame
    with pytest.raises(VideoError, match=r"video size 16385x2 is larger"):
        writer.write(np.zeros((2, 16385, 3), np.uint8))
    writer.abort()
    assert leftovers(tmp_path) == []
