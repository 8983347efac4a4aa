"""A contact sheet: rendered frames side by side in one PNG, each labelled with its file name.

Frames are scaled to one cell width (``width / columns``), keeping their aspect
(the first frame's sets the cell height), laid out row by row on transparent
black; a frame of another size is fitted into the cell, centred.
"""

import os

import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..io.atomic import atomic_write_bytes

__all__ = ["contact_sheet", "write_contact_sheet"]

_LABEL_H = 14  # pixels under each cell for its label


def _read(path):
    img = cv2.imread(os.fspath(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise VideoSpritesError(f"{path}: not an image that can be read", path=os.fspath(path))
    if img.dtype != np.uint8:
        img = (img / 257).astype(np.uint8) if img.dtype == np.uint16 else img.astype(np.uint8)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGRA)
    elif img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2BGRA)
    return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)


def contact_sheet(png_paths, columns=4, width=960, labels=True):
    """Lay out images in a grid.

    Parameters
    ----------
    png_paths : sequence of str
        Image files (PNG or anything OpenCV reads), in order.
    columns : int
        Cells per row (fewer when there are fewer images).
    width : int
        Width of the sheet in pixels.
    labels : bool
        Write each file's name under its cell.

    Returns
    -------
    ndarray (H, W, 4) uint8
        RGBA; cell ``k`` is at row ``k // columns``, column ``k % columns``.
    """
    paths = [os.fspath(p) for p in png_paths]
    if not paths:
        raise VideoSpritesError("contact sheet: no images")
    if columns < 1 or width < columns:
        raise VideoSpritesError(f"contact sheet: {columns} columns do not fit {width} pixels")
    images = [_read(p) for p in paths]
    cols = min(int(columns), len(images))
    cell_w = int(width) // cols
    h0, w0 = images[0].shape[:2]
    cell_h = max(1, int(round(cell_w * h0 / w0)))
    label_h = _LABEL_H if labels else 0
    rows = (len(images) + cols - 1) // cols
    sheet = np.zeros((rows * (cell_h + label_h), cols * cell_w, 4), np.uint8)
    for k, (path, img) in enumerate(zip(paths, images)):
        r, c = divmod(k, cols)
        h, w = img.shape[:2]
        scale = min(cell_w / w, cell_h / h)
        tw, th = max(1, int(round(w * scale))), max(1, int(round(h * scale)))
        small = cv2.resize(img, (tw, th), interpolation=cv2.INTER_AREA)
        y0 = r * (cell_h + label_h) + (cell_h - th) // 2
        x0 = c * cell_w + (cell_w - tw) // 2
        sheet[y0:y0 + th, x0:x0 + tw] = small
        if labels:
            y = r * (cell_h + label_h) + cell_h
            sheet[y:y + label_h, c * cell_w:(c + 1) * cell_w] = (0, 0, 0, 255)
            cv2.putText(sheet, os.path.basename(path), (c * cell_w + 3, y + label_h - 4),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255, 255), 1, cv2.LINE_AA)
    return sheet


def write_contact_sheet(path, png_paths, columns=4, width=960, labels=True):
    """Write :func:`contact_sheet` of ``png_paths`` to ``path`` (PNG, atomically); returns the sheet."""
    sheet = contact_sheet(png_paths, columns, width, labels)
    ok, data = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGBA2BGRA))
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 RGBA
        raise VideoSpritesError(f"{path}: the contact sheet could not be encoded", path=os.fspath(path))
    folder = os.path.dirname(os.path.abspath(os.fspath(path)))
    if not os.path.isdir(folder):
        raise VideoSpritesError(f"cannot write {path}: folder {folder} does not exist", path=os.fspath(path))
    atomic_write_bytes(path, data.tobytes())
    return sheet
