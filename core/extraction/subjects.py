"""Finding the subject(s) in a keyed frame: cleanup, components, soft alpha.

The soft alpha from the key is cut to a hard mask, cleaned with morphology,
split into connected components, and the largest ones are kept as subjects.
Each subject's final alpha is solid inside its (hole-filled) component and
keeps the key's soft values in a thin band at its edge, so noise elsewhere in
the frame never reaches the sprite and the edge stays soft.
"""

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Subject", "find_subjects", "subject_alpha"]

_K3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
_K5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


@dataclass
class Subject:
    """One connected subject in a frame.

    Attributes
    ----------
    bbox : (int, int, int, int)
        ``x0, y0, x1, y1`` (exclusive) of the component grown by the soft edge band.
    area : int
        Pixels in the cleaned component.
    centroid : (float, float)
        Alpha-weighted centre, pixels.
    touches_border : bool
        The grown component reaches the frame's edge.
    mask : ndarray (bbox height, bbox width) uint8
        The component inside ``bbox`` (255 inside), small holes filled.
    """

    bbox: tuple
    area: int
    centroid: tuple
    touches_border: bool
    mask: np.ndarray


def _fill_small_holes(comp, max_hole):
    """Fill holes smaller than ``max_hole`` pixels (keying noise) in a component.

    Larger holes are real gaps (between an arm and the body, say) and stay open.
    """
    contours, hierarchy = cv2.findContours(comp, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    filled = comp * 255
    if hierarchy is None:
        return filled
    for c, (_, _, _, parent) in zip(contours, hierarchy[0]):
        if parent >= 0 and cv2.contourArea(c) < max_hole:
            cv2.drawContours(filled, [c], -1, 255, thickness=cv2.FILLED)
    return filled


def find_subjects(alpha, count=1, min_area=30, edge=2):
    """Return up to ``count`` largest subjects of a soft alpha map.

    Parameters
    ----------
    alpha : ndarray (H, W) float32 in [0, 1]
    count : int
        Subjects to keep (largest first).
    min_area : int
        Smaller components are noise.
    edge : int
        Width in pixels of the soft band kept around each component.

    Returns
    -------
    list of Subject
    """
    h, w = alpha.shape
    hard = (alpha > 0.5).astype(np.uint8)
    hard = cv2.morphologyEx(hard, cv2.MORPH_OPEN, _K3)
    hard = cv2.morphologyEx(hard, cv2.MORPH_CLOSE, _K5)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(hard, connectivity=8)
    if n <= 1:
        return []
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = np.argsort(-areas, kind="stable")[:count]
    out = []
    pad = edge + 1
    for k in order:
        if areas[k] < min_area:
            break
        lab = k + 1
        x, y, bw, bh = (int(v) for v in stats[lab, :4])
        x0, y0 = max(x - pad, 0), max(y - pad, 0)
        x1, y1 = min(x + bw + pad, w), min(y + bh + pad, h)
        comp = (labels[y0:y1, x0:x1] == lab).astype(np.uint8)
        filled = _fill_small_holes(comp, max(min_area, 0.01 * areas[k]))
        grown = cv2.dilate(filled, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * edge + 1, 2 * edge + 1)))
        ys, xs = np.nonzero(grown)
        gx0, gy0, gx1, gy1 = x0 + xs.min(), y0 + ys.min(), x0 + xs.max() + 1, y0 + ys.max() + 1
        touches = gx0 <= 0 or gy0 <= 0 or gx1 >= w or gy1 >= h
        a = alpha[y0:y1, x0:x1] * (filled > 0)
        m = cv2.moments(a)
        c = (x0 + m["m10"] / m["m00"], y0 + m["m01"] / m["m00"]) if m["m00"] > 0 else (x0 + bw / 2, y0 + bh / 2)
        sub_mask = filled[gy0 - y0:gy1 - y0, gx0 - x0:gx1 - x0]
        out.append(Subject((int(gx0), int(gy0), int(gx1), int(gy1)), int(areas[k]), c, bool(touches), sub_mask))
    return out


def subject_alpha(alpha, subject, edge=2):
    """The subject's final soft alpha inside ``subject.bbox``.

    Solid (1) inside the eroded component, the key's own soft values in the
    band of ``edge`` pixels either side of its outline, 0 elsewhere.
    """
    x0, y0, x1, y1 = subject.bbox
    a = alpha[y0:y1, x0:x1]
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * edge + 1, 2 * edge + 1))
    inner = cv2.erode(subject.mask, k) > 0
    outer = cv2.dilate(subject.mask, k) > 0
    return np.where(inner, 1.0, np.where(outer, a, 0.0)).astype(np.float32)
