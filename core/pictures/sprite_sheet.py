"""Pictures of a library's sprites for people: a strip around one sprite, for scrubbing and tagging.

The tagging tool shows the sprite under the slider with its neighbours, each
composited over a checkerboard (so soft alpha reads as such), the one on show
framed, tagged ones underlined, and the source frame under each.
"""

import cv2
import numpy as np

__all__ = ["sprite_strip"]

_CHECK = (200, 160)  # light and dark checkerboard grey
_FRAME = (255, 200, 0)
_TAGGED = (40, 200, 80)
_LABEL_H = 14


def _over_checkerboard(rgba, cell=8):
    h, w = rgba.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    board = np.where(((yy // cell + xx // cell) % 2)[..., None] == 0, _CHECK[0], _CHECK[1]).astype(np.float32)
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    return (rgba[..., :3].astype(np.float32) * a + board * (1.0 - a) + 0.5).astype(np.uint8)


def sprite_strip(rgba, centre, count=7, tagged=None, source_frame=None, height=128):
    """The sprites around ``centre`` side by side, as an opaque RGBA picture.

    Parameters
    ----------
    rgba : ndarray, shape (N, H, W, 4), uint8
        The library's sprites (a memory map is fine: only ``count`` are read).
    centre : int
        The sprite on show; it is framed.
    count : int
        Sprites in the strip (odd counts centre it); fewer at the library's ends.
    tagged : array_like of bool, shape (N,), optional
        Sprites to underline (members of the tag being edited).
    source_frame : array_like of int, shape (N,), optional
        Footage frame of each sprite, written under it.
    height : int
        Height of each sprite in the picture, pixels.

    Returns
    -------
    ndarray, shape (height + 14, count * width, 4), uint8
    """
    n = len(rgba)
    if n == 0:
        raise ValueError("the library has no sprites")
    if not 0 <= centre < n:
        raise ValueError(f"sprite {centre} is outside 0..{n - 1}")
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    lo = int(np.clip(centre - count // 2, 0, max(n - count, 0)))
    idx = np.arange(lo, min(lo + count, n))
    h, w = rgba.shape[1:3]
    width = max(1, int(round(w * height / h)))
    tiles = []
    for i in idx:
        tile = cv2.resize(_over_checkerboard(np.asarray(rgba[i])), (width, height), interpolation=cv2.INTER_AREA)
        tile = np.concatenate([tile, np.full((_LABEL_H, width, 3), 40, np.uint8)], axis=0)
        if tagged is not None and bool(np.asarray(tagged)[i]):
            tile[height:height + 4] = _TAGGED
        if source_frame is not None:
            cv2.putText(tile, str(int(np.asarray(source_frame)[i])), (3, height + _LABEL_H - 3),
                        cv2.FONT_HERSHEY_PLAIN, 0.8, (235, 235, 235), 1, cv2.LINE_AA)
        if i == centre:
            cv2.rectangle(tile, (0, 0), (width - 1, height - 1), _FRAME, 2)
        tiles.append(tile)
    strip = np.concatenate(tiles, axis=1)
    alpha = np.full(strip.shape[:2] + (1,), 255, np.uint8)
    return np.concatenate([strip, alpha], axis=2)
