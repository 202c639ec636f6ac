"""Writing H.264 video (PyAV): :class:`VideoWriter` and :func:`write_video`.

See :mod:`lipgl.video` for the decisions (container by suffix, atomic output,
odd sizes, frame size, audio).
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np

from lipgl._checks import check_fps, check_video_size
from lipgl._io import PendingFile, check_output
from lipgl.errors import VideoError

__all__ = ["VideoWriter", "write_video", "check_video_output", "X264_PRESETS", "VIDEO_SUFFIXES"]

X264_PRESETS = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
    "placebo",
)

# Containers chosen by the output's suffix. Only these: each holds H.264 + AAC,
# which e.g. .avi and .webm cannot (or not without surprises), so anything else is
# refused rather than written as MP4 under a misleading name.
_MUXERS = {".mp4": "mp4", ".m4v": "mp4", ".mov": "mov", ".mkv": "matroska"}

#: The output suffixes :class:`VideoWriter` accepts (case-insensitive).
VIDEO_SUFFIXES = tuple(_MUXERS)

# AAC frames hold 1024 samples per channel.
_AAC_FRAME = 1024


def check_video_output(path: str | os.PathLike[str]) -> Path:
    """Refuse a video output that cannot be written, before any work is done.

    Parameters
    ----------
    path : str or Path
        The video file to be written.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    VideoError
        The suffix is not one of :data:`VIDEO_SUFFIXES`, the folder is missing or
        not writable, or ``path`` is a folder or another non-regular file (a
        device such as ``/dev/null``, a FIFO, a socket).
    """
    path = Path(path)
    folder = path.parent
    if path.is_dir():
        raise VideoError(
            f"cannot write video {str(path)!r}: it is a folder; give a file name such as "
            f"{str(path / 'out.mp4')!r}"
        )
    if path.suffix.lower() not in _MUXERS:
        what = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise VideoError(
            f"cannot write video {str(path)!r}: it has {what}; lipgl writes H.264 to "
            f"{', '.join(VIDEO_SUFFIXES)} files (the suffix picks the container)"
        )
    if not folder.exists():
        raise VideoError(
            f"cannot write video {str(path)!r}: the folder {str(folder)!r} does not exist; "
            "create it first or choose another output path"
        )
    if not folder.is_dir():
        raise VideoError(
            f"cannot write video {str(path)!r}: {str(folder)!r} is not a folder; "
            "choose another output path"
        )
    if not os.access(folder, os.W_OK | os.X_OK):
        raise VideoError(
            f"cannot write video {str(path)!r}: the folder {str(folder)!r} is not writable; "
            "choose another output path"
        )
    # A device, FIFO or socket at the path would be replaced by the rename.
    check_output(path, what="video", error=VideoError)
    return path


def _fps_fraction(fps: object) -> Fraction:
    """``fps`` as an exact fraction for the stream's time base (25 -> 25, 29.97 -> 2997/100).

    The rate is checked first (:func:`lipgl._checks.check_fps`): a rate beyond
    FPS_MIN..FPS_MAX is a mistake, and one near 1e19 would overflow inside the
    fraction; limit_denominator keeps 30000/1001 (NTSC) exact.
    """
    value = check_fps(fps, "fps", VideoError)
    return Fraction(value).limit_denominator(100_000)


def _check_frame(frame: Any, index: int) -> np.ndarray:
    """Return ``frame`` as a contiguous (H, W, 3) uint8 array or raise VideoError."""
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise VideoError(
            f"frame {index}: expected an (H, W, 3) RGB image, got an array of shape {arr.shape}"
        )
    if arr.dtype != np.uint8:
        raise VideoError(
            f"frame {index}: expected dtype uint8, got {arr.dtype}; "
            "convert with np.clip(frame, 0, 255).astype(np.uint8)"
        )
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise VideoError(f"frame {index}: size {arr.shape[1]}x{arr.shape[0]} is too small")
    return np.ascontiguousarray(arr)


class _AudioSource:
    """The first audio stream of a sound file, decoded to float planar samples.

    Opened (and so checked) when made; :meth:`take` returns exactly the number of
    samples asked for, with silence after the sound's end.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise VideoError(f"audio file {str(self.path)!r} does not exist")
        try:
            self._container = av.open(str(self.path), mode="r")
        except (av.FFmpegError, OSError, UnicodeDecodeError) as exc:
            raise VideoError(
                f"audio file {str(self.path)!r} could not be read as sound ({exc}); "
                "give a wav, mp3, m4a or other file with an audio track"
            ) from exc
        streams = self._container.streams.audio
        if not streams:
            self._container.close()
            raise VideoError(
                f"audio file {str(self.path)!r} has no audio stream; "
                "give a wav, mp3, m4a or other file with an audio track"
            )
        stream = streams[0]
        source_rate = stream.codec_context.sample_rate or 48_000
        aac_rates = av.Codec("aac", "w").audio_rates or (48_000,)
        self.rate = source_rate if source_rate in aac_rates else 48_000
        channels = stream.codec_context.channels or 1
        self.layout = "mono" if channels == 1 else "stereo"
        self.channels = 1 if channels == 1 else 2
        self._resampler = av.AudioResampler(format="fltp", layout=self.layout, rate=self.rate)
        self._frames = self._decode(stream)
        self._buffer = np.zeros((self.channels, 0), dtype=np.float32)
        self._ended = False

    def _decode(self, stream: Any) -> Iterator[np.ndarray]:
        try:
            for frame in self._container.decode(stream):
                for out in self._resampler.resample(frame):
                    yield out.to_ndarray().astype(np.float32, copy=False)
            for out in self._resampler.resample(None):
                yield out.to_ndarray().astype(np.float32, copy=False)
        except av.FFmpegError as exc:
            raise VideoError(f"audio file {str(self.path)!r} could not be decoded: {exc}") from exc

    def take(self, count: int) -> np.ndarray:
        """Return the next ``count`` samples, (channels, count) float32, silence-padded."""
        while self._buffer.shape[1] < count and not self._ended:
            chunk = next(self._frames, None)
            if chunk is None:
                self._ended = True
            else:
                self._buffer = np.concatenate([self._buffer, chunk.reshape(self.channels, -1)], 1)
        out = self._buffer[:, :count]
        self._buffer = self._buffer[:, count:]
        if out.shape[1] < count:
            pad = np.zeros((self.channels, count - out.shape[1]), dtype=np.float32)
            out = np.concatenate([out, pad], axis=1)
        return np.ascontiguousarray(out)

    def close(self) -> None:
        self._container.close()


class VideoWriter:
    """Write RGB frames to an H.264 / yuv420p video, atomically.

    Parameters
    ----------
    path : str or Path
        Output file, ending in one of :data:`VIDEO_SUFFIXES` (the suffix picks the
        container). Its folder must exist and be writable (checked at once).
    fps : float
        Frames per second, e.g. 25 or 29.97.
    crf : float
        x264 constant rate factor, 0 (lossless) to 51; 18 is visually lossless.
    preset : str
        x264 preset, one of :data:`X264_PRESETS`.
    audio : str or Path, optional
        Sound file to mux as AAC, cut or padded with silence to the video's length.
    size : (W, H), optional
        Expected frame size; by default the first frame's size.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from lipgl.video import probe
    >>> folder = tempfile.TemporaryDirectory()
    >>> out = pathlib.Path(folder.name) / "grey.mp4"
    >>> with VideoWriter(out, fps=25, preset="ultrafast") as writer:
    ...     for _ in range(3):
    ...         writer.write(np.full((64, 64, 3), 128, np.uint8))
    >>> probe(out)["frames"]
    3
    >>> folder.cleanup()
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        fps: float,
        crf: float = 18,
        preset: str = "medium",
        audio: str | os.PathLike[str] | None = None,
        size: tuple[int, int] | None = None,
    ) -> None:
        self.path = Path(path)
        self._rate = _fps_fraction(fps)
        self.fps = check_fps(fps, "fps", VideoError)
        if not isinstance(crf, (int, float)) or not 0 <= crf <= 51:
            raise VideoError(f"crf must be a number from 0 to 51, got {crf!r}")
        if preset not in X264_PRESETS:
            raise VideoError(
                f"unknown x264 preset {preset!r}; use one of {', '.join(X264_PRESETS)}"
            )
        if size is not None:
            width, height = (int(v) for v in size)
            if width < 2 or height < 2:
                raise VideoError(f"video size must be at least 2x2, got {size!r}")
            check_video_size(width, height, f"{str(self.path)!r}: video size", VideoError)
            size = (width, height)
        self.crf = crf
        self.preset = preset
        self.size: tuple[int, int] | None = size
        self.frames_written = 0
        self.padded = False
        self.encoded_size: tuple[int, int] | None = None

        check_video_output(self.path)
        # The sound is checked before any file exists, so a bad one leaves nothing.
        self._audio = _AudioSource(audio) if audio is not None else None
        self._pending: PendingFile | None = None
        self._container: Any = None
        self._vstream: Any = None
        self._astream: Any = None
        self._audio_done = 0  # samples of sound muxed so far
        try:
            self._pending = PendingFile(self.path, error=VideoError)
            muxer = _MUXERS[self.path.suffix.lower()]
            self._container = av.open(str(self._pending.temp), mode="w", format=muxer)
        except BaseException:
            self._abort()
            raise
        self._closed = False

    # -- context manager -------------------------------------------------------------

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # -- writing ---------------------------------------------------------------------

    def _open_streams(self, width: int, height: int) -> None:
        check_video_size(width, height, f"{str(self.path)!r}: video size", VideoError)
        # yuv420p needs even sizes: pad by repeating the last row / column.
        enc_w, enc_h = width + width % 2, height + height % 2
        self.padded = (enc_w, enc_h) != (width, height)
        self.encoded_size = (enc_w, enc_h)
        stream = self._container.add_stream("libx264", rate=self._rate)
        stream.width = enc_w
        stream.height = enc_h
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": str(self.crf), "preset": self.preset}
        # Convert with BT.709 and say so in the stream: players assume BT.709 for
        # untagged HD video, and an untagged BT.601 file would shift its colours.
        ctx = stream.codec_context
        ctx.colorspace = av.video.reformatter.Colorspace.ITU709
        ctx.color_range = av.video.reformatter.ColorRange.MPEG
        ctx.color_primaries = 1  # BT.709
        ctx.color_trc = 1  # BT.709
        self._vstream = stream
        if self._audio is not None:
            astream = self._container.add_stream("aac", rate=self._audio.rate)
            astream.layout = self._audio.layout
            self._astream = astream

    def write(self, frame: np.ndarray) -> None:
        """Encode one frame.

        Parameters
        ----------
        frame : (H, W, 3) uint8
            RGB image, the same size as every other frame of this video.
        """
        if self._closed:
            raise VideoError(f"video {str(self.path)!r} is already closed")
        index = self.frames_written
        arr = _check_frame(frame, index)
        height, width = arr.shape[:2]
        if self.size is None:
            self.size = (width, height)
        if (width, height) != self.size:
            raise VideoError(
                f"frame {index}: size {width}x{height} differs from the video's "
                f"{self.size[0]}x{self.size[1]}; every frame must have the same size"
            )
        try:
            if self._vstream is None:
                self._open_streams(*self.size)
            if self.padded:
                pad_h, pad_w = height % 2, width % 2
                arr = np.pad(arr, ((0, pad_h), (0, pad_w), (0, 0)), mode="edge")
            vframe = av.VideoFrame.from_ndarray(arr, format="rgb24").reformat(
                format="yuv420p", dst_colorspace="itu709", dst_color_range="MPEG"
            )
            vframe.pts = index
            for packet in self._vstream.encode(vframe):
                self._container.mux(packet)
            self.frames_written += 1
            # Keep the sound interleaved with the pictures as we go.
            self._mux_audio_until(self.frames_written, final=False)
        except av.FFmpegError as exc:
            raise VideoError(f"writing frame {index} of {str(self.path)!r} failed: {exc}") from exc

    def _mux_audio_until(self, frames: int, final: bool) -> None:
        """Mux sound up to the end of frame ``frames`` (whole AAC frames unless final)."""
        if self._audio is None:
            return
        target = round(frames / self._rate * self._audio.rate)
        while target - self._audio_done >= _AAC_FRAME or (final and target > self._audio_done):
            count = min(_AAC_FRAME, target - self._audio_done)
            samples = self._audio.take(count)
            aframe = av.AudioFrame.from_ndarray(samples, format="fltp", layout=self._audio.layout)
            aframe.sample_rate = self._audio.rate
            aframe.pts = self._audio_done
            aframe.time_base = Fraction(1, self._audio.rate)
            for packet in self._astream.encode(aframe):
                self._container.mux(packet)
            self._audio_done += count

    def close(self) -> Path:
        """Finish the file and rename it onto :attr:`path`; return that path."""
        if self._closed:
            return self.path
        try:
            if self.frames_written == 0:
                raise VideoError(f"no frames were written to {str(self.path)!r}; nothing to save")
            try:
                for packet in self._vstream.encode(None):
                    self._container.mux(packet)
                if self._astream is not None:
                    self._mux_audio_until(self.frames_written, final=True)
                    for packet in self._astream.encode(None):
                        self._container.mux(packet)
                self._container.close()
            except av.FFmpegError as exc:
                raise VideoError(f"finishing {str(self.path)!r} failed: {exc}") from exc
            self._container = None
            self._pending.commit()
        except BaseException:
            self._abort()
            raise
        self._abort()  # releases the sound file; the temporary name is gone already
        return self.path

    def abort(self) -> None:
        """Stop writing and delete the temporary file; ``path`` is left as it was."""
        self._abort()

    def _abort(self) -> None:
        self._closed = True
        if self._container is not None:
            try:
                self._container.close()
            except Exception:  # the file is discarded anyway
                pass
            self._container = None
        if self._audio is not None:
            self._audio.close()
            self._audio = None
        if self._pending is not None:
            self._pending.abort()  # nothing to remove once committed
            self._pending = None


_END = object()


class _Encoder:
    """:func:`write_video`'s encoder thread, and the two queues between it and the producer.

    Two C-level SimpleQueues instead of one bounded queue.Queue: a Ctrl-C lands
    between Python bytecodes, and inside queue.Queue's Python-level ``with lock:`` it
    could leave the lock held and the encoder waiting on it for ever. Free slots
    bound the frames in flight; a SimpleQueue's get/put hold no lock that an
    interruption can strand.
    """

    def __init__(
        self, writer: VideoWriter, queue_size: int, progress: Callable[[int], None] | None
    ) -> None:
        self.writer, self.progress = writer, progress
        self.handoff: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.slots: queue.SimpleQueue[None] = queue.SimpleQueue()
        for _ in range(queue_size):
            self.slots.put(None)
        self.failure: list[BaseException] = []  # the encoder thread's exception, if any
        self.stopping = threading.Event()  # set by the producer on failure
        # What the clean-up waits on, rather than join() / is_alive(): on Python 3.10
        # and 3.11 a Ctrl-C inside join() marks the running thread as stopped
        # (bpo-45274), and is_alive() then says False.
        self.started = threading.Event()  # set by the encoder as it begins
        self.finished = threading.Event()  # and as it returns
        self.thread = threading.Thread(target=self._encode, name="lipgl-video-encoder", daemon=True)

    def _encode(self) -> None:
        """The thread: write each frame handed over until the end (or a stop)."""
        self.started.set()
        try:
            while True:
                try:
                    item = self.handoff.get(timeout=0.05)
                except queue.Empty:
                    if self.stopping.is_set():
                        return
                    continue
                if item is _END or self.stopping.is_set():
                    return
                self.writer.write(item)
                self.slots.put(None)
                if self.progress is not None:
                    self.progress(self.writer.frames_written)
        except BaseException as exc:  # handed to the calling thread
            self.failure.append(exc)
        finally:
            self.finished.set()

    def hand_over(self, item: Any) -> None:
        """Wait for a free slot, but notice an encoder that died; then queue ``item``."""
        while True:
            if self.failure:
                raise self.failure[0]
            try:
                self.slots.get(timeout=0.05)
            except queue.Empty:
                if not self.thread.is_alive():
                    if self.failure:
                        raise self.failure[0] from None
                    raise VideoError("the video encoder stopped unexpectedly") from None
                continue
            self.handoff.put(item)
            return

    def finish(self) -> None:
        """Every frame is handed over: wait for the encoder, and raise its error if any."""
        self.hand_over(_END)
        self.thread.join()
        if self.failure:
            raise self.failure[0]

    def stop(self) -> None:
        """Stop the encoder and wait until it has, before the file goes.

        It may be inside ``writer.write()``, and closing the container under it would
        crash FFmpeg. A second interruption while waiting (a second Ctrl-C) must not
        skip the clean-up, so it waits on; the first exception is the one raised.
        """
        self.stopping.set()
        while self.started.is_set() and not self.finished.is_set():
            try:
                time.sleep(0.01)
            except BaseException:  # noqa: S112 - keep waiting, then clean up
                continue


def write_video(
    path: str | os.PathLike[str],
    frames: Iterable[np.ndarray],
    fps: float,
    crf: float = 18,
    preset: str = "medium",
    audio: str | os.PathLike[str] | None = None,
    progress: Callable[[int], None] | None = None,
    queue_size: int = 8,
) -> Path:
    """Stream ``frames`` into an H.264 video, rendering and encoding side by side.

    The frames iterator is consumed in the calling thread (so GL rendering stays
    there) and handed through a bounded queue to an encoder thread; at most about
    ``queue_size + 2`` frames exist at once, whatever the video's length. An error on
    either side stops both, is raised here, and leaves no output file.

    Parameters
    ----------
    path : str or Path
        Output file (see :class:`VideoWriter`).
    frames : iterable of (H, W, 3) uint8
        The frames, produced lazily. Each is copied when taken, so a producer may
        reuse its buffer.
    fps, crf, preset, audio
        As for :class:`VideoWriter`.
    progress : callable(int), optional
        Called from the encoder thread with the number of frames encoded so far.
    queue_size : int
        Frames that may wait between the producer and the encoder.

    Returns
    -------
    Path
        ``path``, complete.
    """
    if queue_size < 1:
        raise VideoError(f"queue_size must be at least 1, got {queue_size!r}")
    writer = VideoWriter(path, fps, crf=crf, preset=preset, audio=audio)
    # From here on the temporary file exists: everything, the set-up included, runs
    # inside the try, so that an interruption at any moment removes it.
    encoder: _Encoder | None = None
    try:
        encoder = _Encoder(writer, queue_size, progress)
        encoder.thread.start()
        for index, frame in enumerate(frames):
            encoder.hand_over(np.array(_check_frame(frame, index), copy=True))
        encoder.finish()
        writer.close()
    except BaseException:
        if encoder is not None:
            encoder.stop()
        writer.abort()
        raise
    return writer.path
