"""Path constraint (Section 5.2, eq. 8): follow line segments to the end of a path.

The term tracks the segment each step is expected to follow, penalizes the
distance to it and the angle to its direction, and charges the last step for
any part of the path not yet reached.
"""

import numpy as np

from .footage import footage_motion
from .levers import lever, topdown_without_turns
from .state import STILL, wrap_angle
from .term import Term, TermReport

__all__ = ["PathTerm", "Polyline", "polyline_distance", "path_tightest_turn"]

_TRACK_AHEAD = 16  # steps past the latest row's last segment change searched first for the next one


class Polyline:
    """A path of line segments (Section 5.2), with the geometry every user of a path shares.

    The path term, the reach search, the path's report and the spec's checks
    all measure a path through one of these, so its segment rule is written
    once.

    Parameters
    ----------
    points : array_like (K + 1, 2)
        Vertices, metres; consecutive points differ.

    Attributes
    ----------
    a : ndarray (K, 2)
        Each segment's start.
    len : ndarray (K,)
        Segment lengths.
    d : ndarray (K, 2)
        Each segment's end minus its start.
    u, perp : ndarray (K, 2)
        Unit direction of each segment, and its left normal.
    ang : ndarray (K,)
        Direction of each segment, radians.
    end : ndarray (K,)
        Projection of each segment's end on its own direction: a point ``p``
        has passed segment ``j`` when ``p . u[j] >= end[j]``.
    before, after : ndarray (K,)
        Length of the segments before and after each one.
    total : float
        The path's length.
    """

    def __init__(self, points):
        pts = np.asarray(points, np.float64)
        self.points = pts
        self.a = pts[:-1]
        self.d = d = np.diff(pts, axis=0)
        self.len = np.linalg.norm(d, axis=1)
        self.u = d / self.len[:, None]
        self.perp = np.stack([-self.u[:, 1], self.u[:, 0]], 1)
        self.ang = np.arctan2(self.u[:, 1], self.u[:, 0])
        au = np.einsum("ij,ij->i", self.a, self.u)
        self.end = self.len + au
        self.before = np.concatenate([[0.0], np.cumsum(self.len)[:-1]])
        self.after = np.concatenate([np.cumsum(self.len[::-1])[::-1][1:], [0.0]])
        self.total = float(self.len.sum())

    @property
    def segments(self):
        return len(self.len)

    def distance(self, points):
        """Distance of each point ``(..., 2)`` to the path (its segments, not their lines)."""
        p = np.asarray(points, np.float64)[..., None, :]
        d = self.d
        t = np.clip(np.sum((p - self.a) * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)
        q = self.a + t[..., None] * d
        return np.min(np.linalg.norm(p - q, axis=-1), axis=-1)

    def tightest_turn(self):
        """Smallest turning radius: at each inner vertex, the mean of its two segments' lengths over the
        turn angle (``inf`` for a straight line)."""
        if self.segments < 2:
            return float("inf")
        ang = np.abs(wrap_angle(np.diff(self.ang)))
        turning = ang > 1e-9
        if not turning.any():
            return float("inf")
        return float(np.min(0.5 * (self.len[:-1] + self.len[1:])[turning] / ang[turning]))

    def advance(self, p, seg):
        """Segments ``seg`` (N,) moved on past every segment whose end the points ``p`` (N, 2) have passed.

        The segment rule of eq. 8's tracking, one step at a time: a point moves
        on to segment ``j + 1`` once its projection on segment ``j`` passes that
        segment's end (never past the last segment).
        """
        last = self.segments - 1
        for _ in range(self.segments):
            nxt = (np.einsum("ij,ij->i", p, self.u[seg]) >= self.end[seg]) & (seg < last)
            if not nxt.any():
                break
            seg = seg + nxt
        return seg

    def offsets(self, p, seg):
        """``(off, along, over)`` of points ``p`` (N, 2) on segments ``seg`` (N,).

        ``off``: signed distance from the segment's line; ``along``: how far
        along the segment; ``over``: how far beyond either of its ends (walking
        on past a segment's end counts as leaving the path).
        """
        rel = p - self.a[seg]
        along = np.einsum("ij,ij->i", rel, self.u[seg])
        off = np.einsum("ij,ij->i", rel, self.perp[seg])
        over = np.maximum(along - self.len[seg], 0.0) + np.maximum(-along, 0.0)
        return off, along, over

    def arc(self, along, seg):
        """Arc length walked: the segments before ``seg`` and ``along`` it (clipped to the segment)."""
        return self.before[seg] + np.clip(along, 0.0, self.len[seg])

    def along(self, d, seg):
        """Displacements ``d`` (N, 2) projected on the directions of segments ``seg``."""
        return np.einsum("ij,ij->i", d, self.u[seg])

    def point_at(self, walked):
        """``(point, segment)`` at arc length ``walked`` from the start."""
        seg = int(np.clip(np.searchsorted(np.cumsum(self.len), walked, side="right"), 0, self.segments - 1))
        return self.a[seg] + self.u[seg] * (walked - self.before[seg]), seg


def polyline_distance(points, polyline):
    """Distance of each point ``(..., 2)`` to a polyline ``(K, 2)`` (segments, not lines)."""
    return Polyline(polyline).distance(points)


def path_tightest_turn(points):
    """Smallest turning radius of a polyline (see :meth:`Polyline.tightest_turn`)."""
    return Polyline(points).tightest_turn()


class PathTerm(Term):
    """Eq. 8 with segment tracking and the last-frame penalty for path not yet reached."""

    kind = "path"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)
        self.fixed = models[spec.actor].spec.fixed
        self.line = Polyline(spec.points)
        # A sprite's direction of motion is a library constant: computed once, not per candidate.
        d = np.asarray(models[spec.actor].displacement, np.float64)
        self.heading = np.arctan2(d[:, 1], d[:, 0])
        self.moving = np.hypot(d[:, 0], d[:, 1]) > STILL

    def step_costs(self, p, seg, sprites):
        """One step of many states at once: eq. 8's distance and angle at ``p`` (the reach search's step).

        Parameters
        ----------
        p : ndarray (N, 2)
            Positions before the step's sprites move the actor.
        seg : ndarray (N,) of int
            Each state's segment so far.
        sprites : ndarray (N,) of int
            The sprite each state plays.

        Returns
        -------
        seg : ndarray
            The segments, moved on by the tracking rule (:meth:`Polyline.advance`).
        cost : ndarray
            Distance and angle costs of this step, weighted as in :meth:`frame_costs`.
        arc : ndarray
            Arc length walked.
        """
        line, s = self.line, self.spec
        seg = line.advance(p, seg)
        off, along, over = line.offsets(p, seg)
        ang = np.where(self.moving[sprites], np.abs(wrap_angle(self.heading[sprites] - line.ang[seg])), 0.0)
        return seg, s.distance_strength * (off * off + over * over) + s.angle_strength * ang, line.arc(along, seg)

    def reusable(self, a):
        # Tracking runs forwards: a changed start moves every later step's segment.
        return self.fixed == "start"

    def _walk(self, batch, seg0=0):
        """Per-step angle and distance terms, the segment per step, and the remaining length.

        Segment tracking: the actor starts on segment ``seg0`` (0 unless the batch
        continues a shared head) and moves on to segment ``j + 1`` at the first
        step, not before it reached segment ``j``, whose projection on segment
        ``j`` passes that segment's end. That step ``tau_j`` is found for all rows
        at once, one segment after the other.
        """
        c, width = batch.size, batch.width
        lo = np.zeros(c, np.int64)
        hi = batch.lengths.copy()
        if self.spec.window is not None:
            w0, w1 = self.spec.window
            lo = np.clip(w0 - batch.first, 0, batch.lengths)
            hi = np.clip(w1 - batch.first, 0, batch.lengths)
        t = np.arange(width)
        if self.spec.window is None:
            act = batch.mask
        else:
            act = (t[None, :] >= lo[:, None]) & (t[None, :] < hi[:, None])
        p = batch.p
        px, py = p[..., 0], p[..., 1]
        seg = self._segments(px, py, act, lo, hi, seg0)
        f = np.where(batch.mask, batch.seqs, 0)
        da = np.abs(wrap_angle(self.heading[f] - self.line.ang[seg]))
        # A still sprite has no direction of motion, so no angle cost.
        ang = np.where(act & self.moving[f], da, 0.0)
        rx = px - self.line.a[:, 0][seg]
        ry = py - self.line.a[:, 1][seg]
        off = rx * self.line.perp[:, 0][seg] + ry * self.line.perp[:, 1][seg]
        # Distance to the segment, not its line: walking on along the line (past the
        # path's end, or backwards before its start) counts as leaving the path.
        along = rx * self.line.u[:, 0][seg] + ry * self.line.u[:, 1][seg]
        ln = self.line.len[seg]
        over = np.maximum(along - ln, 0.0) + np.maximum(-along, 0.0)
        dist = np.where(act, off * off + over * over, 0.0)
        # Remaining at the window's last step (or where the actor holds, if it ends before).
        last = np.clip(np.maximum(hi, lo + 1) - 1, 0, batch.lengths - 1)
        rows = np.arange(c)
        sl = seg[rows, last]
        pl = p[rows, last]
        pr = np.einsum("ij,ij->i", pl - self.line.a[sl], self.line.u[sl])
        remaining = self.line.len[sl] - np.clip(pr, 0.0, self.line.len[sl]) + self.line.after[sl]
        # A partial batch (beam search) is charged the path still left at its last
        # step: that is what tells a beam that standing still gets it nowhere.
        return ang, dist, seg, remaining

    def _segments(self, px, py, act, lo, hi, seg0):
        """The segment each step follows (C, W), for positions ``px``, ``py`` and steps ``act`` in the window."""
        c, width = px.shape
        nseg = len(self.line.len)
        t = np.arange(width)
        if seg0 >= nseg - 1:
            return np.full((c, width), seg0, np.int64)  # on the last segment: nothing to track
        # Rows that passed every segment so far, and only the steps from the
        # earliest of their passing steps on: later segments get cheaper.
        # Nearly every row passes the next segment within a few steps of the
        # last: those steps are searched first, the rest only for rows not found there.
        tau = lo.copy()
        rows = np.arange(c)
        inc = np.zeros((c, width + 1), np.int64)
        ux, uy, end = self.line.u[:, 0], self.line.u[:, 1], self.line.end
        # ufunc reductions called directly: the ndarray methods' Python wrappers
        # cost as much as the work on these small arrays.
        any_, lo_, hi_ = np.logical_or.reduce, np.minimum.reduce, np.maximum.reduce
        # Steps where every row is inside its window need no window test.
        all_in = (int(hi_(lo)), int(lo_(hi)))
        for j in range(seg0, nseg - 1):
            tr = tau[rows]
            c0 = int(lo_(tr))
            if c0 >= width:
                break
            top = int(hi_(tr))
            c1 = min(top + _TRACK_AHEAD, width)
            inside = all_in[0] <= c0 and c1 <= all_in[1]
            if rows.size == c:
                ok = px[:, c0:c1] * ux[j] + py[:, c0:c1] * uy[j] >= end[j]
                if not inside:
                    ok &= act[:, c0:c1]
            else:
                ok = px[rows, c0:c1] * ux[j] + py[rows, c0:c1] * uy[j] >= end[j]
                if not inside:
                    ok &= act[rows, c0:c1]
            if top > c0:  # rows in step need no test of their own start
                ok &= t[None, c0:c1] >= tr[:, None]
            hit = any_(ok, axis=1)
            first = ok.argmax(axis=1) + c0
            found = np.count_nonzero(hit)
            if c1 < width and found < hit.size:
                miss = np.nonzero(~hit)[0]
                rm = rows[miss]
                late = px[rm, c1:] * ux[j] + py[rm, c1:] * uy[j] >= end[j]
                late &= act[rm, c1:]
                hit[miss] = any_(late, axis=1)
                first[miss] = late.argmax(axis=1) + c1
                found = np.count_nonzero(hit)
            if not found:
                break
            if found < hit.size:
                rows = rows[hit]
                first = first[hit]
            tau[rows] = first
            inc[rows, first] += 1
        seg = np.cumsum(inc[:, :width], axis=1)
        seg += seg0
        return seg

    def _eval(self, a, batch, cache):
        # frame_costs and final_cost of one batch share one walk.
        if self.state is not None and self.state[0] is batch:
            return self.state[1]
        seg0 = 0
        if batch.is_part:
            seg0 = int(cache["seg"][batch.shared - 1])
        r = self._walk(batch, seg0)
        self.state = (batch, r)
        return r

    def frame_costs(self, a, batch, world, cache=None):
        ang, dist, seg, _ = self._eval(a, batch, cache)
        s = self.spec
        if cache is not None and not batch.is_part:
            cache["seg"] = seg[0]
        return batch.frames, s.angle_strength * ang + s.distance_strength * dist

    def final_cost(self, a, batch, world, cache=None):
        _, _, _, remaining = self._eval(a, batch, cache)
        if batch.is_part and self.spec.window is not None and self.spec.window[1] <= batch.cut_lo:
            return np.full(batch.size, cache["final"])  # the window ended inside the shared head
        out = self.spec.remaining_strength * remaining
        if cache is not None and not batch.is_part:
            cache["final"] = float(out[0])
        return out

    def _walk_levers(self, m, motion, rem, walked, played, allowed, tight, stalled):
        """What would let the actor walk on to the path's end, most telling first (see :mod:`.levers`).

        ``played`` frames walked ``walked`` metres; ``allowed`` frames is the
        most the window or the actor's longest length gives.
        """
        s, fps, total = self.spec, m.fps, self.line.total
        length = lever("window") if s.window is not None else lever("max_length")
        usual = motion["usual_speed"]
        asked = total / (allowed / fps)  # m/s the path asks over the frames allowed
        helps = []
        if topdown_without_turns(m.library):
            helps.append(lever("turns"))
        if tight < motion["tight_radius"]:
            helps.append(f"a wider turn in the path (radius {_up(motion['tight_radius'])} m or more, "
                         f"now {tight:.2g} m)")
        # Out of frames, or a path faster than the footage walks: more frames or a slower path.
        if not stalled or (usual > 0 and asked > usual):
            # The frames the path takes at the pace walked so far, else at the footage's usual speed.
            pace = walked / played * fps if played > 0 and walked > 0 else usual
            frames = int(np.ceil(total / pace * fps)) if pace > 0 else 0
            more = f"of about {frames} frames" if frames > allowed else "of more frames"
            if usual > 0 and asked > usual:
                slower = (f"a slower path (it asks {asked:.3g} m/s over the {allowed} frames allowed; the "
                          f"footage usually walks {usual:.3g} m/s)")
            else:
                slower = "a shorter path"
            helps.append(f"{length} {more} (now {allowed}), or {slower}")
        if stalled:
            helps.append(lever("transitions"))
        if rem <= 3 * s.tolerance:
            helps.append(f"{lever('tolerance')} of {_up(rem)} m or more (now {s.tolerance:g} m)")
        return helps

    def report(self, world):
        b = world.batches[self.actors[0]]
        ang, dist, _, remaining = self._walk(b)
        s = self.spec
        ca, cd, cr = s.angle_strength * ang.sum(), s.distance_strength * dist.sum(), s.remaining_strength * remaining[0]
        lo, hi = 0, b.lengths[0]
        if s.window is not None:
            lo = int(np.clip(s.window[0] - b.first[0], 0, hi))
            hi = int(np.clip(s.window[1] - b.first[0], 0, hi))
        p = b.p[0, lo:hi]
        d = self.line.distance(p) if len(p) else np.zeros(0)
        mean = float(d.mean()) if d.size else 0.0
        rem = float(remaining[0])
        m = world.models[self.actors[0]]
        motion = footage_motion(m)
        tight = self.line.tightest_turn()
        # Frames the window allows: to its end, or to the longest the actor may grow.
        allowed = m.spec.max_length if s.window is None else min(s.window[1] - s.window[0], m.spec.max_length)
        need = self.line.total / motion["fast_speed"] if motion["fast_speed"] > 0 else float("inf")
        reasons = []
        if rem > s.tolerance:
            walked = self.line.total - rem
            at, seg = self.line.point_at(walked)
            why = [f"path not fully walked ({rem:.3g} m of {self.line.total:.3g} m left, from {walked:.3g} m on, "
                   f"near ({at[0]:.3g}, {at[1]:.3g}), segment {seg + 1} of {len(self.line.len)})"]
            if tight < motion["tight_radius"]:
                why.append(f"tightest turn in the footage: {motion['tight_radius']:.2g} m radius "
                           f"(the path turns at {tight:.2g} m)")
            if motion["fast_speed"] > 0 and need * m.fps > allowed:  # (a library too short to measure says nothing)
                why.append(f"too slow for the length allowed: needs {need:.3g} s at the footage's fastest run "
                           f"({motion['fast_speed']:.3g} m/s), {allowed / m.fps:.3g} s allowed")
            elif b.lengths[0] < allowed and not b.partial:
                why.append(f"the sequence stopped at {int(b.lengths[0])} of {allowed} frames: the footage's runs "
                           "and transitions do not follow the path on from there")
            helps = self._walk_levers(m, motion, rem, walked, int(b.lengths[0]), allowed, tight,
                                      stalled=b.lengths[0] < allowed and not b.partial)
            reasons.append("; ".join(why) + "; " + _would_help(helps))
        if mean > s.tolerance:
            helps = [f"{lever('tolerance')} of {_up(mean)} m or more (now {s.tolerance:g} m)"]
            if topdown_without_turns(m.library):
                helps.append(lever("turns"))
            reasons.append(f"mean distance to the path {mean:.3g} m exceeds the tolerance {s.tolerance:g} m; "
                           + _would_help(helps))
        return TermReport(cost=float(ca + cd + cr),
                          terms={"angle": float(ca), "distance": float(cd), "remaining": float(cr)},
                          measures={"mean_distance": mean, "max_distance": float(d.max()) if d.size else 0.0,
                             "remaining": rem, "path_length": self.line.total, "path_tightest_turn": tight,
                             "footage_tightest_turn": motion["tight_radius"],
                             "footage_fastest_run": motion["fast_speed"], "needed_s": need},
                          unmet=bool(reasons),
                          reason="; ".join(reasons))


def _up(x):
    """``x`` rounded up to two significant figures, for a setting that would do."""
    if not x > 0 or not np.isfinite(x):
        return f"{x:.2g}"
    e = 10.0 ** (np.floor(np.log10(x)) - 1)
    return f"{np.ceil(round(x / e, 4)) * e:.2g}"  # a figure a hair over (float32 positions) stays as it reads


def _would_help(helps):
    """``helps`` as the message's last clause."""
    if not helps:
        return "what would help: a path nearer the footage's own walks"
    return "what would help: " + ("; or ".join(helps))
