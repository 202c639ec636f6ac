"""Video I/O: the only lipgl module that touches FFmpeg (through PyAV).

Writing
-------
:class:`VideoWriter` and :func:`write_video` write H.264 (libx264) in yuv420p to an
MP4, MOV or MKV file, the container picked by the file's suffix (``.mp4``, ``.m4v``,
``.mov``, ``.mkv``: :data:`VIDEO_SUFFIXES`). Any other suffix is refused before any
work (:func:`check_video_output`), rather than writing MP4 bytes under a name
that says otherwise.

* **Atomic output.** The file is written through :class:`lipgl._io.PendingFile`,
  lipgl's one atomic writer: under a temporary name in the same folder
  (``.NAME.partial-XXXXXXXX.SUFFIX``, mode 0o666 less the umask), flushed to disk
  and renamed onto ``path`` only once it is complete. On any error, including
  ``KeyboardInterrupt``, the temporary file is removed and a file already at
  ``path`` is left untouched.
* **Odd frame sizes.** yuv420p stores colour at half resolution, so x264 needs an
  even width and height. A frame with an odd width or height is padded by one
  column / row that repeats the last one (no black line, no resampling of the
  picture); :attr:`VideoWriter.padded` then says so and
  :attr:`VideoWriter.encoded_size` gives the size in the file.
* **Frame size.** Every frame must have the size of the first one (or of ``size``
  when given); a different one raises :class:`~lipgl.errors.VideoError` naming the
  frame index.
* **Audio.** ``audio=FILE`` muxes the first audio stream of any file FFmpeg decodes
  (wav, mp3, m4a, flv, ...), re-encoded as AAC. **The video sets the length**: the
  sound is cut at the video's duration (frames / fps), and a shorter sound is
  followed by silence up to that duration. The file is checked when the writer is
  made, before any output exists.

Reading
-------
:func:`read_frames` yields ``(H, W, 3)`` uint8 RGB frames of any video FFmpeg
decodes (MPEG-1, VP6, H.264, ...); :func:`probe` describes a video file.
"""

from lipgl.video.read import probe, read_frames
from lipgl.video.write import (
    VIDEO_SUFFIXES,
    X264_PRESETS,
    VideoWriter,
    check_video_output,
    write_video,
)

__all__ = [
    "VideoWriter",
    "write_video",
    "read_frames",
    "probe",
    "check_video_output",
    "X264_PRESETS",
    "VIDEO_SUFFIXES",
]
