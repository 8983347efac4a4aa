"""An independent measure of how the floor moved in footage from a moving camera.

The registration under test (phase correlation and ECC on the whole
background) is checked against sparse Lucas-Kanade tracking of corner points
on the floor, a different method: corners are tracked frame by frame (the
crop of ``fly_pair.mp4`` moves at most 8.5 px a frame, and its mesh floor
repeats every 65 px, so one long jump could match the wrong period), points
near the subjects are left out, and the median of the surviving points'
displacements is the floor's motion.
"""

import cv2
import numpy as np

__all__ = ["grey_frames", "floor_motion", "picture_positions"]


def grey_frames(path, stop):
    """The clip's first ``stop`` frames, greyscale uint8, in order (OpenCV decodes)."""
    cap = cv2.VideoCapture(str(path))
    out = []
    try:
        while len(out) < stop:
            ok, frame = cap.read()
            if not ok:
                break
            out.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    finally:
        cap.release()
    return out


def floor_motion(frames, t, steps, avoid, radius=45.0):
    """Median displacement (image pixels, x right, y down) of floor corners from frame ``t`` to ``t + steps``.

    ``avoid``: for each frame ``t .. t + steps``, a list of picture points
    (the subjects) whose surroundings are not floor. Returns None when fewer
    than 20 corners survive the whole way.
    """
    h, w = frames[t].shape
    mask = np.full((h, w), 255, np.uint8)
    for p in avoid[0]:
        cv2.circle(mask, (int(round(p[0])), int(round(p[1]))), int(radius), 0, -1)
    pts = cv2.goodFeaturesToTrack(frames[t], 300, 0.01, 6, mask=mask)
    if pts is None:
        return None
    start = pts.reshape(-1, 2).copy()
    cur = pts
    alive = np.ones(len(start), bool)
    for k in range(steps):
        nxt, st, _ = cv2.calcOpticalFlowPyrLK(frames[t + k], frames[t + k + 1], cur, None, winSize=(21, 21),
                                              maxLevel=2)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(frames[t + k + 1], frames[t + k], nxt, None, winSize=(21, 21),
                                                maxLevel=2)
        # forward-backward check: a corner that does not come back to where it was is not tracked
        alive &= (st.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm((back - cur).reshape(-1, 2), axis=1) < 0.5)
        q = nxt.reshape(-1, 2)
        alive &= (q[:, 0] > 2) & (q[:, 0] < w - 3) & (q[:, 1] > 2) & (q[:, 1] < h - 3)
        for p in avoid[k + 1]:
            alive &= np.hypot(q[:, 0] - p[0], q[:, 1] - p[1]) > radius
        cur = nxt
    if alive.sum() < 20:
        return None
    return np.median(cur.reshape(-1, 2)[alive] - start[alive], axis=0)


def picture_positions(lib, offsets):
    """Frame -> a sprite's ground point in that frame's picture (pixels), for a registered top-down library."""
    from core.extraction.camera import Camera

    cam = Camera.from_json(lib.camera)
    return {int(f): cam.shifted(offsets[int(f)]).project(np.array([[g[0], g[1], 0.0]]))[0]
            for g, f in zip(np.asarray(lib.ground, float), lib.source_frame)}
