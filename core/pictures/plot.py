"""The convergence plot of a solve: total cost against seconds, as an RGBA image.

Drawn with OpenCV so that it needs no plotting library in Blender. The image
is top row first (flip it for ``bpy.types.Image.pixels``, which starts at the
bottom).
"""

import math
import os

import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..io.atomic import atomic_write_bytes

__all__ = ["convergence_plot", "write_png"]

_BACKGROUND = (250, 250, 250, 255)
_AXIS = (90, 90, 90, 255)
_TEXT = (40, 40, 40, 255)
_CURVE = (30, 110, 220, 255)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SCALE = 0.35
#: a cost range wider than this factor gets a log axis
_LOG_RANGE = 20.0
_SHIFT = 4  # sub-pixel bits for cv2 drawing


def _label(v):
    return f"{v:.4g}"


def _history(history):
    rows = [h for h in (history if history is not None else [])]
    out = []
    for k, h in enumerate(rows):
        try:
            t, _, c = h
        except (TypeError, ValueError):
            raise VideoSpritesError(f"history entry {k} must be (seconds, try, cost), got {h!r}") from None
        if c is None or t is None:
            continue  # a non-finite cost is stored as null in the solution JSON
        t, c = float(t), float(c)
        if math.isfinite(t) and math.isfinite(c):
            out.append((t, c))
    return np.array(out, np.float64).reshape(-1, 2)


def convergence_plot(history, width=400, height=160):
    """Draw the total cost of a solve against time.

    The cost is drawn as steps (it holds between accepted changes), on a log
    axis when it spans more than a factor of 20 and stays positive. The left
    margin labels the first and the final cost at their heights, the bottom
    the start and end time.

    Parameters
    ----------
    history : sequence of (float, int, float)
        ``(seconds, try, total cost)``, as in ``SolveResult.history`` or the
        solution's ``history``; non-finite (or null) costs are skipped. May be
        empty.
    width, height : int
        Image size in pixels (at least 160 by 80).

    Returns
    -------
    ndarray of uint8, (height, width, 4)
        RGBA, opaque, top row first.
    """
    for name, v, lo in (("width", width, 160), ("height", height, 80)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise VideoSpritesError(f"plot {name} must be an integer of at least {lo} pixels, got {v!r}")
    pts = _history(history)
    img = np.empty((height, width, 4), np.uint8)
    img[:] = _BACKGROUND
    (_, th), _ = cv2.getTextSize("0", _FONT, _SCALE, 1)
    x0, x1 = 52, width - 10  # plot area; the left margin holds the cost labels
    y0, y1 = th + 8, height - th - 10
    cv2.line(img, (x0, y1), (x1, y1), _AXIS, 1)
    cv2.line(img, (x0, y0), (x0, y1), _AXIS, 1)
    if len(pts) == 0:
        cv2.putText(img, "no cost history", (x0 + 8, (y0 + y1) // 2), _FONT, _SCALE, _TEXT, 1, cv2.LINE_AA)
        return img
    t, c = pts[:, 0], pts[:, 1]
    lo, hi = float(c.min()), float(c.max())
    log = lo > 0 and hi / lo > _LOG_RANGE
    y = np.log10(c) if log else c
    ylo, yhi = float(y.min()), float(y.max())
    if yhi - ylo < 1e-12:
        pad = 0.1 if log else max(abs(yhi) * 0.1, 1.0)
        ylo, yhi = ylo - pad, yhi + pad
    tlo, thi = float(t.min()), float(t.max())
    # A little room after the last entry, so that the final level shows as a step too.
    span = (thi - tlo) * 1.03 if thi - tlo > 1e-12 else 1.0
    px = x0 + 1 + (t - tlo) / span * (x1 - x0 - 2)
    py = y1 - 1 - (y - ylo) / (yhi - ylo) * (y1 - y0 - 2)
    # Steps: the cost holds until the next accepted change.
    sx = np.append(np.repeat(px, 2)[1:], x1 - 1.0)
    sy = np.append(np.repeat(py, 2)[:-1], py[-1])
    poly = np.round(np.column_stack([sx, sy]) * (1 << _SHIFT)).astype(np.int32)
    cv2.polylines(img, [poly], False, _CURVE, 2, cv2.LINE_AA, _SHIFT)
    # The first and final cost at their heights, kept a line apart.
    ya, yb = float(py[0]), float(py[-1])
    if abs(ya - yb) < th + 3:
        mid = (ya + yb) / 2
        up = ya <= yb
        ya, yb = (mid - (th + 3) / 2, mid + (th + 3) / 2) if up else (mid + (th + 3) / 2, mid - (th + 3) / 2)
    for v, yy in ((c[0], ya), (c[-1], yb))[:1 if len(c) == 1 else 2]:
        yy = int(round(min(max(yy + th / 2, th + 1), height - 2)))
        cv2.putText(img, _label(v), (3, yy), _FONT, _SCALE, _TEXT, 1, cv2.LINE_AA)
    cv2.putText(img, "cost (log)" if log else "cost", (x0 + 4, th + 3), _FONT, _SCALE, _TEXT, 1, cv2.LINE_AA)
    end = f"{thi:.3g} s"
    (ew, _), _ = cv2.getTextSize(end, _FONT, _SCALE, 1)
    cv2.putText(img, f"{tlo:.3g} s", (x0, height - 4), _FONT, _SCALE, _TEXT, 1, cv2.LINE_AA)
    if thi > tlo:
        cv2.putText(img, end, (x1 - ew, height - 4), _FONT, _SCALE, _TEXT, 1, cv2.LINE_AA)
    return img


def write_png(path, rgba):
    """Write an RGBA image (top row first) as a PNG, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    rgba : ndarray of uint8, (h, w, 4)
    """
    a = np.asarray(rgba)
    if a.ndim != 3 or a.shape[2] != 4 or a.dtype != np.uint8 or a.shape[0] == 0 or a.shape[1] == 0:
        raise VideoSpritesError(f"cannot write {path}: need an (h, w, 4) uint8 RGBA image, "
                                f"got {a.dtype} {a.shape}", path=os.fspath(path))
    folder = os.path.dirname(os.path.abspath(os.fspath(path)))
    if not os.path.isdir(folder):
        raise VideoSpritesError(f"cannot write {path}: folder {folder} does not exist", path=os.fspath(path))
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGBA2BGRA))
    if not ok:
        raise VideoSpritesError(f"cannot write {path}: PNG encoding failed", path=os.fspath(path))
    atomic_write_bytes(path, buf.tobytes())
