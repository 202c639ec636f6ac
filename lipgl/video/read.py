"""Reading video (PyAV): :func:`read_frames` and :func:`probe`, with truncation reported."""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import av
import numpy as np

from lipgl.errors import LipglWarning, VideoError

__all__ = ["read_frames", "probe"]


def _open_video(path: str | os.PathLike[str]) -> tuple[Any, Any]:
    """Open ``path`` and return (container, first video stream) or raise VideoError."""
    name = str(path)
    if not Path(name).is_file():
        raise VideoError(f"video file {name!r} does not exist")
    try:
        container = av.open(name, mode="r")
    except (av.FFmpegError, OSError, UnicodeDecodeError) as exc:
        raise VideoError(f"{name!r} could not be read as a video ({exc})") from exc
    if not container.streams.video:
        container.close()
        raise VideoError(f"{name!r} has no video stream")
    return container, container.streams.video[0]


def read_frames(path: str | os.PathLike[str]) -> Iterator[np.ndarray]:
    """Yield the frames of a video file, in order.

    A file that ends early (a truncated copy) still yields the frames it holds,
    and then warns with :class:`~lipgl.errors.LipglWarning` naming how many were
    read: when the header gives a frame count or duration that decoding fell
    short of by more than two frames, or when an MPEG program stream's last
    packet runs past the end of the file (MPEG-PS records no length).

    Parameters
    ----------
    path : str or Path
        Any video FFmpeg decodes (MP4/H.264, MPEG-1, FLV/VP6, ...).

    Yields
    ------
    frame : (H, W, 3) uint8
        RGB image at the video's stored size.
    """
    container, stream = _open_video(path)
    stream.thread_type = "AUTO"
    index = 0
    try:
        expected = _expected_frames(container, stream)
        is_program_stream = container.format.name == "mpeg"
        for frame in container.decode(stream):
            yield frame.to_ndarray(format="rgb24")
            index += 1
    except av.FFmpegError as exc:
        raise VideoError(f"{str(path)!r}: decoding failed at frame {index}: {exc}") from exc
    finally:
        container.close()
    # Reached only when every frame was read (not when the caller stopped early).
    if expected is not None and index < expected - _SHORT_BY:
        warnings.warn(
            f"{str(path)!r}: read {index} frames of the {expected} its header gives; the "
            "file ends early (a truncated copy?)",
            LipglWarning,
            stacklevel=2,
        )
    elif is_program_stream and _program_stream_cut(Path(path)):
        warnings.warn(
            f"{str(path)!r}: read {index} frames; the file ends early (its last MPEG "
            "packet is cut off: a truncated copy?)",
            LipglWarning,
            stacklevel=2,
        )


# Decoders may drop a frame or two at the end (B-frames, a damaged last picture):
# only a larger shortfall means the file ends early.
_SHORT_BY = 2

# Containers whose header records the length (MP4/MOV and AVI count the frames, FLV's
# onMetaData and Matroska give a duration). For the others (MPEG-PS/TS, raw streams)
# FFmpeg estimates the duration from the file itself, which shrinks with a cut file.
_HEADER_DURATION_FORMATS = frozenset(
    {"flv", "matroska,webm", "mov,mp4,m4a,3gp,3g2,mj2", "avi", "asf"}
)


def _expected_frames(container: Any, stream: Any) -> int | None:
    """The frame count the file's header promises, or None when it does not say."""
    if stream.frames:
        return int(stream.frames)
    if container.format.name not in _HEADER_DURATION_FORMATS or not container.duration:
        return None
    rate = stream.average_rate or stream.guessed_rate
    if not rate:
        return None
    return round(container.duration / av.time_base * float(rate))


def _program_stream_cut(path: Path) -> bool:
    """True when an MPEG program stream's last pack or packet runs past the end of the file.

    Walks the stream by its units' own lengths (pack headers, system headers, PES
    packets); bytes that are not a unit (padding, an unknown structure) or the
    program end code end the walk without a verdict (False).
    """
    size = path.stat().st_size
    pos = 0
    with path.open("rb") as file:
        while pos < size:
            file.seek(pos)
            head = file.read(14)
            if len(head) < 4 or head[:3] != b"\x00\x00\x01":
                return False
            code = head[3]
            if code == 0xB9:  # program end code
                return False
            if code == 0xBA:  # pack header: MPEG-2 (14 bytes + stuffing) or MPEG-1 (12)
                if len(head) < 14:
                    return True
                length = 14 + (head[13] & 0x07) if head[4] >> 6 == 1 else 12
            elif code >= 0xBB:  # system header or PES packet: a 16-bit length follows
                if len(head) < 6:
                    return True
                length = 6 + int.from_bytes(head[4:6], "big")
            else:
                return False
            pos += length
    return pos > size


def probe(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Describe a video file.

    Returns
    -------
    dict
        ``codec`` (e.g. ``"h264"``), ``pix_fmt``, ``width``, ``height``, ``frames``
        (the stream's frame count, counted by demuxing when the header lacks it),
        ``fps`` (float), ``duration`` (seconds of video, frames / fps), ``has_audio``,
        ``audio_codec`` and ``audio_duration`` (seconds, or None without audio).
    """
    container, stream = _open_video(path)
    try:
        ctx = stream.codec_context
        rate = stream.average_rate or stream.guessed_rate or stream.base_rate
        fps = float(rate) if rate else 0.0
        frames = int(stream.frames or 0)
        audio = container.streams.audio[0] if container.streams.audio else None
        audio_duration = None
        if audio is not None and audio.duration is not None and audio.time_base is not None:
            audio_duration = float(audio.duration * audio.time_base)
        if frames == 0 or (audio is not None and audio_duration is None):
            frames, counted_audio = _count_packets(container, stream, audio)
            if audio is not None and audio_duration is None:
                audio_duration = counted_audio
        return {
            "codec": ctx.name,
            "pix_fmt": ctx.pix_fmt,
            "width": ctx.width,
            "height": ctx.height,
            "frames": frames,
            "fps": fps,
            "duration": frames / fps if fps else None,
            "has_audio": audio is not None,
            "audio_codec": audio.codec_context.name if audio is not None else None,
            "audio_duration": audio_duration,
        }
    except av.FFmpegError as exc:
        raise VideoError(f"{str(path)!r} could not be probed: {exc}") from exc
    finally:
        container.close()


def _count_packets(container: Any, video: Any, audio: Any) -> tuple[int, float | None]:
    """Count the video packets (one per frame) and sum the audio packets' durations."""
    streams = [video] if audio is None else [video, audio]
    frames = 0
    audio_ticks = 0
    for packet in container.demux(streams):
        if packet.size == 0:
            continue  # the demuxer's end-of-stream marker
        if packet.stream.index == video.index:
            frames += 1
        elif packet.duration:
            audio_ticks += packet.duration
    if audio is None or audio.time_base is None:
        return frames, None
    return frames, float(audio_ticks * audio.time_base)
