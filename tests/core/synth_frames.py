"""Synthetic frames written as an image sequence, and ground errors against their truth.

Shared by the tests that extract synthetic top-down clips (still, panning,
following cameras): ``write_frames(folder, render_topdown(...))`` writes
``f0000.png ...`` and returns the truth rows; ``ground_errors_mm`` compares a
library's ground points with them.
"""

import cv2
import numpy as np

__all__ = ["write_frames", "ground_errors_mm"]


def write_frames(folder, frames):
    """Write ``(bgr, truth row)`` pairs as ``folder/fNNNN.png`` (``folder`` is made); returns the rows."""
    folder.mkdir(parents=True)
    truth = []
    for bgr, row in frames:
        cv2.imwrite(str(folder / f"f{row['index']:04d}.png"), bgr)
        truth.append(row)
    return truth


def ground_errors_mm(lib, truth):
    """Per sprite: its ground point's distance from the truth of its source frame, millimetres."""
    g = np.asarray(lib.ground, float)
    t = np.array([truth[f]["ground"] for f in lib.source_frame])
    return np.linalg.norm(g - t, axis=1) * 1000
