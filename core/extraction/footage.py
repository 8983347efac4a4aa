"""Reading footage: a video file, a folder of images, or a printf pattern.

Frames are streamed one at a time (never all in memory). Decoding is OpenCV's:
``cv2.VideoCapture`` for video files and printf patterns, ``cv2.imread`` for
the files of a folder (kept in name order, alpha channels preserved).
"""

import os
import re

import cv2
import numpy as np

from ..errors import VideoSpritesError

__all__ = ["Footage", "open_footage", "IMAGE_EXTENSIONS"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".exr", ".webp")
_PRINTF = re.compile(r"%0?\d*d")


def _natural_key(name):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


class Footage:
    """An opened clip.

    Attributes
    ----------
    path : str
        What was opened.
    fps : float
        Frames per second (30 when the source does not say).
    size : (int, int)
        Width and height.
    count : int
        Number of frames (for video, as the container reports it; reading
        may stop earlier).
    channels : int
        3 (BGR) or 4 (BGRA, image sequences with alpha).
    """

    def __init__(self, path, kind, fps, size, count, channels, files=None):
        self.path = path
        self.kind = kind
        self.fps = fps
        self.size = size
        self.count = count
        self.channels = channels
        self._files = files

    def frames(self, start=0, step=1):
        """Yield ``(index, frame)`` with ``frame`` uint8 BGR or BGRA.

        Parameters
        ----------
        start : int
            First frame index.
        step : int
            Yield every ``step``-th frame (the others are still decoded for
            video, since seeking is not reliable across codecs).
        """
        if self._files is not None:
            for i in range(start, len(self._files), step):
                yield i, self._read_image(i)
            return
        yield from self._decode(lambda i: i >= start and (i - start) % step == 0)

    def frames_at(self, indices):
        """Yield ``(index, frame)`` for the given frame indices, in increasing order.

        One pass over a video (the frames between are grabbed, not decoded
        into images); indices past the end are left out.
        """
        wanted = sorted({int(i) for i in indices if int(i) >= 0})
        if not wanted:
            return
        if self._files is not None:
            for i in wanted:
                if i < len(self._files):
                    yield i, self._read_image(i)
            return
        keep = set(wanted)
        yield from self._decode(keep.__contains__, last=wanted[-1])

    def _decode(self, keep, last=None):
        """Yield ``(index, frame)`` of a video's frames for which ``keep(index)``, up to ``last``.

        The frames between are grabbed, not decoded into images.
        """
        cap = cv2.VideoCapture(self.path)
        if not cap.isOpened():
            raise VideoSpritesError(f"{self.path}: cannot be opened for reading")
        try:
            i = 0
            while last is None or i <= last:
                if not keep(i):
                    if not cap.grab():
                        break
                    i += 1
                    continue
                ok, frame = cap.read()
                if not ok:
                    break
                yield i, self._check_frame(frame, i)
                i += 1
        finally:
            cap.release()

    def read(self, index):
        """Read one frame by index (slow for video: decodes from the start)."""
        for i, frame in self.frames(start=index):
            return frame
        raise VideoSpritesError(f"{self.path}: frame {index} cannot be read (the clip has fewer frames)")

    def _read_image(self, i):
        f = self._files[i]
        img = cv2.imread(f, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise VideoSpritesError(f"{f}: not a readable image (frame {i} of {self.path})")
        return self._check_frame(img, i, f)

    def _check_frame(self, frame, i, name=None):
        if frame.dtype != np.uint8:
            if frame.dtype == np.uint16:
                frame = (frame >> 8).astype(np.uint8)
            else:
                frame = np.clip(frame * 255.0, 0, 255).astype(np.uint8)
        if frame.ndim == 2:
            frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        if frame.shape[2] != self.channels:
            frame = cv2.cvtColor(frame, cv2.COLOR_BGR2BGRA if self.channels == 4 else cv2.COLOR_BGRA2BGR)
        if (frame.shape[1], frame.shape[0]) != self.size:
            raise VideoSpritesError(f"{name or self.path}: frame {i} is {frame.shape[1]}x{frame.shape[0]}, "
                                    f"the clip is {self.size[0]}x{self.size[1]}")
        return frame


def open_footage(path, fps=None):
    """Open a video file, an image folder, or a printf pattern such as ``shots/f_%04d.png``.

    Parameters
    ----------
    path : str
        The footage.
    fps : float, optional
        Frame rate for image sequences (default 30) or to override a video's.

    Returns
    -------
    Footage

    Raises
    ------
    VideoSpritesError
        Missing path, empty folder, unreadable file or unknown codec, or a
        clip without a single decodable frame; the message names the path.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        names = sorted((n for n in os.listdir(path) if n.lower().endswith(IMAGE_EXTENSIONS)), key=_natural_key)
        if not names:
            raise VideoSpritesError(f"{path}: folder holds no images ({', '.join(IMAGE_EXTENSIONS)})")
        files = [os.path.join(path, n) for n in names]
        first = cv2.imread(files[0], cv2.IMREAD_UNCHANGED)
        if first is None:
            raise VideoSpritesError(f"{files[0]}: not a readable image (frame 0 of {path})")
        channels = 4 if first.ndim == 3 and first.shape[2] == 4 else 3
        size = (first.shape[1], first.shape[0])
        return Footage(path, "images", float(fps or 30.0), size, len(files), channels, files=files)
    if _PRINTF.search(path):
        folder = os.path.dirname(path) or "."
        if not os.path.isdir(folder):
            raise VideoSpritesError(f"{path}: folder {folder} does not exist")
    elif not os.path.exists(path):
        raise VideoSpritesError(f"{path}: no such file")
    elif os.path.getsize(path) == 0:
        raise VideoSpritesError(f"{path}: file is empty")
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            raise VideoSpritesError(f"{path}: cannot be decoded (not a video, or an unknown codec)")
        ok, frame = cap.read()
        if not ok or frame is None:
            raise VideoSpritesError(f"{path}: no frame can be decoded (empty clip or unknown codec)")
        src_fps = cap.get(cv2.CAP_PROP_FPS)
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    if not src_fps or not np.isfinite(src_fps) or src_fps <= 0 or src_fps > 1000:
        src_fps = 30.0
    size = (frame.shape[1], frame.shape[0])
    return Footage(path, "video", float(fps or src_fps), size, max(count, 1), 3)
