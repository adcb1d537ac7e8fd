"""The one video writer: RGB frames streamed to ``.mp4`` (H.264) or ``.gif``, atomically.

:class:`VideoWriter` picks the format by the file's suffix. MP4 goes through the ffmpeg
binary that the ``imageio-ffmpeg`` wheel ships (no network, no system ffmpeg): libx264,
yuv420p, quality 7, ``+faststart``, an odd height or width padded by one black row or
column (yuv420p needs even sizes). GIF goes through Pillow: each frame quantised to 128
colours (median cut), one frame every ``round(1000 / fps)`` ms, looping, not optimised.

The video is written under :func:`cildrive.core.io.temp_path_for`'s temporary name beside
the destination and moved into place by :meth:`VideoWriter.close`; on an error (or
:meth:`VideoWriter.abort`) the temporary file is removed and the destination is left as
it was. Used as a context manager it closes on success and aborts on an exception.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from cildrive.core.checks import positive
from cildrive.core.errors import CildriveError
from cildrive.core.io import temp_path_for

try:
    import imageio_ffmpeg
except ImportError:  # a declared dependency, but only MP4 needs it: GIFs still work
    imageio_ffmpeg = None

VIDEO_SUFFIXES = (".mp4", ".gif")
GIF_COLOURS = 128  # palette size of each GIF frame
MP4_QUALITY = 7  # imageio-ffmpeg's quality scale, 0..10


class VideoWriter:
    """Frames to ``path`` (``.mp4`` or ``.gif``) at ``fps``; see the module docstring.

    ``error`` is the exception type raised for a bad path or frame (its message starts
    with the path), e.g. :class:`~cildrive.core.errors.DatasetError` for a dataset's video.
    The output file is opened on the first frame, whose size every later frame must have.
    """

    def __init__(self, path: str | os.PathLike[str], *, fps: float,
                 error: type[CildriveError] = CildriveError) -> None:
        self.path = Path(path)
        self.error = error
        self.suffix = self.path.suffix.lower()
        if self.suffix not in VIDEO_SUFFIXES:
            raise error(f"{self.path}: unknown video type {self.path.suffix!r}; use one of "
                        f"{VIDEO_SUFFIXES}")
        if self.suffix == ".mp4" and imageio_ffmpeg is None:
            raise error(f"{self.path}: writing .mp4 needs the imageio-ffmpeg package; write "
                        f"a .gif instead")
        self.fps = positive(fps, "fps", error=error)
        self.tmp = temp_path_for(self.path)
        self.frames = 0  # frames sent so far
        self._shape: tuple[int, ...] | None = None  # (H, W, 3) of the first frame
        self._gif: list[Image.Image] = []
        self._mp4: Any = None  # imageio-ffmpeg's frame generator, once open
        self._pad = (0, 0)  # rows, columns of padding to even sizes (mp4)
        self._done = False

    def send(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 RGB frame."""
        if self._done:
            raise self.error(f"{self.path}: the video is already closed")
        frame = np.asarray(frame)
        if self._shape is None:
            if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
                raise self.error(f"{self.path}: frames must be (H, W, 3) uint8, got "
                                 f"{frame.shape} {frame.dtype}")
            self._shape = frame.shape
            if self.suffix == ".mp4":
                self._open_mp4(frame.shape[0], frame.shape[1])
        elif frame.shape != self._shape or frame.dtype != np.uint8:
            raise self.error(f"{self.path}: frame {self.frames} is {frame.shape} "
                             f"{frame.dtype}, the first was {self._shape} uint8")
        if self.suffix == ".gif":
            self._gif.append(Image.fromarray(frame).quantize(
                colors=GIF_COLOURS, method=Image.Quantize.MEDIANCUT))
        else:
            if any(self._pad):
                frame = np.pad(frame, ((0, self._pad[0]), (0, self._pad[1]), (0, 0)))
            self._mp4.send(np.ascontiguousarray(frame))
        self.frames += 1

    def _open_mp4(self, h: int, w: int) -> None:
        self._pad = (h % 2, w % 2)  # H.264 in yuv420p needs even sizes
        self._mp4 = imageio_ffmpeg.write_frames(
            str(self.tmp), (w + self._pad[1], h + self._pad[0]), fps=self.fps,
            codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=MP4_QUALITY,
            macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-movflags", "+faststart"])
        self._mp4.send(None)  # start the generator (and ffmpeg)

    def close(self) -> Path:
        """Finish the file and move it into place; returns the path."""
        if self._done:
            return self.path
        try:
            if self.frames == 0:
                raise self.error(f"{self.path}: no frames to write")
            if self.suffix == ".gif":
                self._gif[0].save(self.tmp, format="GIF", save_all=True,
                                  append_images=self._gif[1:],
                                  duration=round(1000 / self.fps), loop=0, optimize=False)
            else:
                mp4, self._mp4 = self._mp4, None
                mp4.close()  # ffmpeg finishes the file and exits
            os.replace(self.tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._done = True
        self._gif = []
        return self.path

    def abort(self) -> None:
        """Stop without a video: the temporary file is removed, the path left as it was."""
        self._done = True
        self._gif = []
        mp4, self._mp4 = self._mp4, None
        try:
            if mp4 is not None:
                mp4.close()
        finally:
            self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
