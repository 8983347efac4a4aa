"""One frame's subjects: tracked across frames, keyed at full size, warped to billboard sprites.

The second pass of extraction finds the subjects of each frame at half size
(:func:`detect`), matches them to the subjects of earlier frames on predicted
position, size and colour (:func:`assign`, SciPy's assignment solver; with
several subjects :class:`Identities` keeps one individual per library through
merges, exits and entries), keys each one's billboard window
at full size (:func:`refine`) and warps it onto the ground-standing billboard
of Section 2.1 (:func:`billboard_sprite`).
"""

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from .billboard import billboard_homography, ground_point, warp_to_billboard
from .keying import apply_key
from .subjects import Subject, find_subjects, subject_alpha

__all__ = ["Track", "Identities", "assign", "overlap", "detect", "movers", "refine", "billboard_sprite"]


class Track:
    """One individual followed through the clip.

    Attributes
    ----------
    last_xy : (float, float) or None
        Centroid where it was last seen, full-size pixels (its predicted
        position while it is hidden in a merged blob); None before it is born.
    velocity : ndarray (2,)
        Pixels per frame, from its clean sightings.
    area : float or None
        Its blob's area when seen alone (running mean).
    colour : ndarray or None
        Its colour histogram when seen alone (running mean), see :func:`detect`.
    last_seen : int or None
        Last frame where a blob accounted for it (alone or merged).
    hits : int
        Frames where it was seen alone.
    last_frame, last_ground
        Its last kept frame and ground point (for the still test).
    """

    def __init__(self):
        self.last_xy = None
        self.velocity = np.zeros(2)
        self.area = None
        self.colour = None
        self.last_seen = None
        self.hits = 0
        self.last_frame = None
        self.last_ground = None

    def predict(self, index=None):
        """Where it should be in frame ``index``: its last position moved on at its velocity."""
        if self.last_xy is None:
            return None
        gap = 1 if index is None or self.last_seen is None else max(index - self.last_seen, 0)
        return np.asarray(self.last_xy, float) + self.velocity * gap

    def update(self, sub, index, colour=None):
        """Seen alone in frame ``index`` as ``sub``: position, velocity, size and colour follow it."""
        xy = np.asarray(sub.centroid, float)
        if self.last_xy is not None and self.last_seen is not None and index > self.last_seen:
            step = (xy - np.asarray(self.last_xy, float)) / (index - self.last_seen)
            self.velocity = step if self.hits < 2 else 0.6 * self.velocity + 0.4 * step
        self.last_xy = (float(xy[0]), float(xy[1]))
        self.area = float(sub.area) if self.area is None else 0.9 * self.area + 0.1 * float(sub.area)
        if colour is not None:
            self.colour = colour.copy() if self.colour is None else 0.9 * self.colour + 0.1 * colour
        self.last_seen = index
        self.hits += 1

    def coast(self, index, bbox=None):
        """Hidden in a merged blob ``bbox`` in frame ``index``: move on as predicted, kept inside the blob."""
        xy = self.predict(index)
        if bbox is not None:
            xy = np.array([min(max(xy[0], bbox[0]), bbox[2]), min(max(xy[1], bbox[1]), bbox[3])])
        self.last_xy = (float(xy[0]), float(xy[1]))
        self.last_seen = index


#: weights of the assignment cost: area (log ratio) and colour (Bhattacharyya distance),
#: against the distance from the predicted position in units of the subject's size
AREA_WEIGHT, COLOUR_WEIGHT = 0.5, 2.0
#: a blob this many times larger than its individual alone holds someone else too
MERGED_AREA = 1.4


def _colour_distance(a, b):
    if a is None or b is None:
        return 0.0
    return float(cv2.compareHist(np.asarray(a, np.float32), np.asarray(b, np.float32), cv2.HISTCMP_BHATTACHARYYA))


def assign(tracks, subs, max_jump, index=None, colours=None):
    """Match subjects to tracks on predicted position, size and colour (SciPy's Hungarian solver).

    The cost of giving subject ``s`` to track ``t`` is the distance from
    ``s``'s centroid to ``t``'s predicted position (:meth:`Track.predict`,
    constant velocity) in units of ``t``'s size (square root of its area),
    plus :data:`AREA_WEIGHT` times the absolute log ratio of their areas,
    plus :data:`COLOUR_WEIGHT` times the Bhattacharyya distance of their
    colour histograms (``colours[b]`` for ``subs[b]``; :func:`detect`). A
    subject farther than ``max_jump`` pixels (growing by a tenth a frame
    while the track is unseen) cannot be given to it. Tracks not yet born
    (``last_xy`` None) take nothing, except when no track is: then the
    largest subjects fill them from left to right.

    Returns
    -------
    list
        For each track, its subject or None.
    """
    out = [None] * len(tracks)
    if not subs:
        return out
    if all(t.last_xy is None for t in tracks):
        largest = sorted(subs, key=lambda s: -s.area)[:len(tracks)]
        for k, s in enumerate(sorted(largest, key=lambda s: (s.centroid[0], s.centroid[1]))):
            out[k] = s
        return out
    live = [a for a, t in enumerate(tracks) if t.last_xy is not None]
    far = 1e6
    cost = np.full((len(live), len(subs)), far)
    for i, a in enumerate(live):
        t = tracks[a]
        p = t.predict(index)
        gap = 1 if index is None or t.last_seen is None else max(index - t.last_seen, 1)
        reach = max_jump * (1.0 + 0.1 * (gap - 1))
        scale = max(np.sqrt(t.area), 4.0) if t.area else max_jump / 4
        for b, s in enumerate(subs):
            d = float(np.hypot(s.centroid[0] - p[0], s.centroid[1] - p[1]))
            if d >= reach:
                continue
            c = d / scale
            if t.area:
                c += AREA_WEIGHT * abs(np.log(max(s.area, 1) / t.area))
            if colours is not None:
                c += COLOUR_WEIGHT * _colour_distance(t.colour, colours[b])
            cost[i, b] = c
    rows, cols = linear_sum_assignment(cost)
    for i, b in zip(rows, cols):
        if cost[i, b] < far:
            out[live[i]] = subs[b]
    return out


class Identities:
    """Which blob of a frame is which library's subject: one individual per library.

    The rule. Each of the ``n`` libraries (slots) follows one individual for
    the whole clip, and no library ever holds two:

    * The first frame with subjects fills the slots from left to right; a
      slot still empty later takes the first other individual seen alone in
      :data:`CONFIRM` frames.
    * Every frame, the blobs go to the tracked individuals (the slots' and
      any others in view, "strangers") by :func:`assign`: predicted position,
      size and colour.
    * A blob that also holds the predicted position of another tracked
      individual, or is :data:`MERGED_AREA` times larger than its owner alone,
      is a merge: the frame is dropped as ``merged`` for every individual in
      it, who moves on as predicted (kept inside the blob) and is matched
      again on predicted position and colour once the blobs separate. While
      there are fewer blobs than slots, a blob over 1.5 times a subject's
      typical area gives birth to no individual (the empty slots count its
      frames as ``merged``).
    * An individual no blob accounts for is ``missing``; unseen for
      ``lost_seconds`` (it left the frame, or vanished) it is gone for good.
      Its slot never takes another individual: it drops its frames as
      ``identity`` while some stranger is in view (a subject that would have
      taken its place), as ``missing`` otherwise.

    Parameters
    ----------
    n : int
        Libraries (subjects).
    max_jump : float
        Largest step between frames, pixels.
    fps : float
    lost_seconds : float
        How long an unseen individual is still looked for.
    """

    #: frames a new individual must be seen alone before it fills an empty slot
    CONFIRM = 3

    def __init__(self, n, max_jump, fps, lost_seconds=1.0):
        self.slots = [Track() for _ in range(n)]
        self.gone = [False] * n
        self.strangers = []
        self.max_jump = max_jump
        self.lost = max(int(round(lost_seconds * fps)), 5)

    def step(self, index, subs, colours=None, typical=None):
        """Frame ``index``'s blobs ``subs`` (with their ``colours``) given to the slots.

        ``typical`` is the area of a subject seen alone (None: not known
        yet). While there are fewer blobs than slots, a blob over 1.5 times
        that holds several subjects: no individual is born from it.

        Returns
        -------
        list
            For each slot, its subject (seen alone), or a drop reason:
            ``"missing"``, ``"merged"`` or ``"identity"``.
        """
        n = len(self.slots)
        colours = colours if colours is not None else [None] * len(subs)
        # retire whoever was not seen for too long
        for k, t in enumerate(self.slots):
            if not self.gone[k] and t.last_seen is not None and index - t.last_seen > self.lost:
                self.gone[k] = True
        self.strangers = [t for t in self.strangers if index - t.last_seen <= self.lost]
        tracks = [t for k, t in enumerate(self.slots) if not self.gone[k] and t.last_xy is not None]
        tracks += self.strangers

        def several(s):
            return typical is not None and len(subs) < n and s.area > 1.5 * typical

        if not tracks and all(t.last_xy is None for t in self.slots):
            # the first frame with subjects (seen alone) fills them left to right
            alone = [b for b, s in enumerate(subs) if not several(s)]
            subs, colours = [subs[b] for b in alone], [colours[b] for b in alone]
            tracks = list(self.slots)
        got = assign(tracks, subs, self.max_jump, index, colours)
        owner = {id(s): j for j, s in enumerate(got) if s is not None}
        merged = set()
        blob_of = {}
        for j, t in enumerate(tracks):
            if got[j] is not None or t.last_xy is None:
                continue
            p = t.predict(index)
            for s in subs:
                x0, y0, x1, y1 = s.bbox
                m = 0.15 * max(x1 - x0, y1 - y0)
                if x0 - m <= p[0] <= x1 + m and y0 - m <= p[1] <= y1 + m and id(s) in owner:
                    merged.update((j, owner[id(s)]))
                    blob_of[j] = blob_of[owner[id(s)]] = s.bbox
                    break
        for j, s in enumerate(got):
            if s is not None and tracks[j].area and s.area > MERGED_AREA * tracks[j].area:
                merged.add(j)  # one blob with someone not tracked
                blob_of[j] = s.bbox
        seen = {id(s) for s in got if s is not None}
        for j, t in enumerate(tracks):
            if j in merged:
                t.coast(index, blob_of[j])
            elif got[j] is not None:
                t.update(got[j], index, colours[subs.index(got[j])])
        # blobs nobody owns: new individuals
        for b, s in enumerate(subs):
            if id(s) not in seen and not several(s):
                t = Track()
                t.update(s, index, colours[b])
                self.strangers.append(t)
        # a stranger seen often enough fills an empty slot
        for k, t in enumerate(self.slots):
            if t.last_xy is None:
                ready = [u for u in self.strangers if u.hits >= self.CONFIRM and u.last_seen == index]
                if ready:
                    self.slots[k] = ready[0]
                    self.strangers.remove(ready[0])
        others = any(u.hits >= self.CONFIRM and u.last_seen == index for u in self.strangers)
        crowded = any(id(s) not in seen and several(s) for s in subs)  # unborn subjects in one blob
        out = []
        for k, t in enumerate(self.slots):
            j = next((j for j, u in enumerate(tracks) if u is t), None)
            if self.gone[k]:
                out.append("identity" if others else "missing")
            elif j is None:
                out.append("merged" if crowded and t.last_xy is None else "missing")
            elif j in merged:
                out.append("merged")
            elif got[j] is not None:
                out.append(got[j])
            else:
                out.append("missing")
        return out


def _raster_window(camera, raster, ground, frame_size, margin):
    """Frame window (x0, y0, x1, y1) covering a billboard at ``ground``."""
    Hm = billboard_homography(camera, ground, raster)
    corners = np.array([[0, 0, 1], [raster.width - 1, 0, 1], [raster.width - 1, raster.height - 1, 1],
                        [0, raster.height - 1, 1]], float) @ Hm.T
    corners = corners[:, :2] / corners[:, 2:]
    fw, fh = frame_size
    return (int(max(np.floor(corners[:, 0].min()) - margin, 0)), int(max(np.floor(corners[:, 1].min()) - margin, 0)),
            int(min(np.ceil(corners[:, 0].max()) + margin + 1, fw)),
            int(min(np.ceil(corners[:, 1].max()) + margin + 1, fh)))


def _union(a, b):
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


def overlap(a, b):
    """Intersection over the smaller of two boxes ``(x0, y0, x1, y1)``."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    small = min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]))
    return w * h / max(small, 1)


def _shift(sub, dx, dy, frame_size):
    """A window subject moved to frame coordinates, with its border flag recomputed."""
    x0, y0, x1, y1 = sub.bbox
    bbox = (x0 + dx, y0 + dy, x1 + dx, y1 + dy)
    touches = bbox[0] <= 0 or bbox[1] <= 0 or bbox[2] >= frame_size[0] or bbox[3] >= frame_size[1]
    return Subject(bbox, sub.area, (sub.centroid[0] + dx, sub.centroid[1] + dy), bool(touches), sub.mask)


def detect(small_model, frame, count, min_area, colours=False):
    """Subjects found on the frame at half size, in full-size coordinates.

    With ``colours``, returns ``(subjects, histograms)``: each subject's
    normalised colour histogram (CIE L*a*b*, 4 x 6 x 6 bins, float32, summing
    to 1) over its half-size component, for :func:`assign`.
    """
    h, w = frame.shape[:2]
    small = cv2.resize(frame[..., :3] if frame.shape[2] == 4 else frame, (w // 2, h // 2),
                       interpolation=cv2.INTER_AREA)
    rgb = small
    if frame.shape[2] == 4:
        a_small = cv2.resize(frame[..., 3], (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        small = np.dstack([small, a_small])
    alpha, _, _ = apply_key(small_model, small, alpha_only=True)
    out, hists = [], []
    lab = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_BGR2LAB) if colours else None
    for s in find_subjects(alpha, count, max(min_area // 4, 5), edge=1):
        x0, y0, x1, y1 = s.bbox
        out.append(Subject((2 * x0, 2 * y0, min(2 * x1, w), min(2 * y1, h)), 4 * s.area,
                           (2 * s.centroid[0] + 0.5, 2 * s.centroid[1] + 0.5), s.touches_border, None))
        if colours:
            hist = cv2.calcHist([np.ascontiguousarray(lab[y0:y1, x0:x1])], [0, 1, 2], s.mask, [4, 6, 6],
                                [0, 256, 0, 256, 0, 256]).ravel()
            hists.append((hist / max(float(hist.sum()), 1.0)).astype(np.float32))
    return (out, hists) if colours else out


def movers(small_model, frame):
    """Full-size mask of whatever the key sees as not background (at half size), grown by a margin.

    Faint parts (legs, wings, a soft edge) count too: left in, they would be
    taken for the background's texture and pull the registration along.
    """
    h, w = frame.shape[:2]
    small = cv2.resize(np.ascontiguousarray(frame[..., :3]), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    alpha, _, _ = apply_key(small_model, small, alpha_only=True)
    m = cv2.dilate((alpha > 0.1).astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (11, 11)))
    return cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST) > 0


def refine(model, camera, raster, frame, background, coarse, min_area):
    """Key the coarse subject's billboard window at full size.

    Returns ``(subject, alpha, shadow, colour, origin)`` with the arrays of the
    window, or None when the subject cannot be found there.
    """
    size = (frame.shape[1], frame.shape[0])
    x0, y0, x1, y1 = coarse.bbox
    if camera.model == "topdown":
        uv = np.asarray(coarse.centroid)
    else:
        uv = np.array([coarse.centroid[0], y1])
    g = camera.pixel_to_ground(uv)
    win = _union(_raster_window(camera, raster, g, size, 12),
                 (max(x0 - 6, 0), max(y0 - 6, 0), min(x1 + 6, size[0]), min(y1 + 6, size[1])))
    alpha, shadow, colour = apply_key(model, frame, roi=win, background=background)
    subs = find_subjects(alpha, 3, min_area)
    if not subs:
        return None
    cx, cy = coarse.centroid[0] - win[0], coarse.centroid[1] - win[1]
    best = min(subs, key=lambda s: (s.centroid[0] - cx) ** 2 + (s.centroid[1] - cy) ** 2)
    sub = _shift(best, win[0], win[1], size)
    # A component ending at a window edge that is not the frame's edge did not fit.
    bx0, by0, bx1, by1 = sub.bbox
    clipped = ((bx0 <= win[0] and win[0] > 0) or (by0 <= win[1] and win[1] > 0) or
               (bx1 >= win[2] and win[2] < size[0]) or (by1 >= win[3] and win[3] < size[1]))
    return sub, alpha, shadow, colour, (win[0], win[1]), clipped


def billboard_sprite(camera, raster, alpha, shadow, colour, origin, sub):
    """Billboard RGBA and shadow for one subject, or None when the raster cuts it.

    ``alpha``, ``shadow`` and ``colour`` cover a window of the frame whose
    top-left pixel is ``origin``; ``sub`` is in frame coordinates.
    """
    uv, g = ground_point(camera, sub.mask, sub.bbox[:2], sub.centroid)
    wh, ww = alpha.shape
    ox, oy = origin
    sx0, sy0, sx1, sy1 = sub.bbox
    a_win = np.zeros((wh, ww), np.float32)
    sa = subject_alpha(alpha[sy0 - oy:sy1 - oy, sx0 - ox:sx1 - ox],
                       Subject((0, 0, sx1 - sx0, sy1 - sy0), sub.area, sub.centroid, False, sub.mask))
    a_win[sy0 - oy:sy1 - oy, sx0 - ox:sx1 - ox] = sa
    # Warp premultiplied colour so edges do not pick up the background's
    # colour; 8-bit throughout (OpenCV's fast paths), rounding error only
    # where alpha is tiny.
    a8 = cv2.convertScaleAbs(a_win, alpha=255.0)
    pm = cv2.multiply(colour, cv2.merge((a8, a8, a8)), scale=1.0 / 255.0)
    bb = warp_to_billboard(camera, g, raster, cv2.merge((pm, a8)), origin)
    a = bb[..., 3]
    if a.max() <= 127:
        return None
    if max(a[0].max(), a[:, 0].max(), a[:, -1].max()) > 127:
        return None  # the subject reaches past the raster: cut
    a3 = cv2.merge((a, a, a))
    rgb = cv2.divide(bb[..., :3], a3, scale=255.0)
    rgba = cv2.cvtColor(cv2.merge((rgb, a)), cv2.COLOR_BGRA2RGBA)
    sh_win = cv2.convertScaleAbs(shadow * (1.0 - a_win), alpha=255.0)
    sh8 = warp_to_billboard(camera, g, raster, sh_win, origin)
    ys, xs = np.nonzero(a > 127)
    mpp = raster.metres_per_pixel
    size = ((xs.max() - xs.min() + 1) * mpp, (ys.max() - ys.min() + 1) * mpp)
    return rgba, sh8, g, size
