"""Path constraint (Section 5.2, eq. 8): follow line segments to the end of a path.

The term tracks the segment each step is expected to follow, penalizes the
distance to it and the angle to its direction, and charges the last step for
any part of the path not yet reached.
"""

import numpy as np

from .footage import footage_motion
from .state import STILL, wrap_angle
from .term import Term

__all__ = ["PathTerm", "polyline_distance", "path_tightest_turn"]

_TRACK_AHEAD = 16  # steps past the latest row's last segment change searched first for the next one


def polyline_distance(points, polyline):
    """Distance of each point ``(..., 2)`` to a polyline ``(K, 2)`` (segments, not lines)."""
    p = np.asarray(points, np.float64)[..., None, :]
    a = polyline[:-1]
    d = polyline[1:] - a
    t = np.clip(np.sum((p - a) * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)
    q = a + t[..., None] * d
    return np.min(np.linalg.norm(p - q, axis=-1), axis=-1)


def path_tightest_turn(points):
    """Smallest turning radius of a polyline: at each inner vertex, the mean of its two
    segments' lengths over the turn angle (``inf`` for a straight line)."""
    pts = np.asarray(points, np.float64)
    d = np.diff(pts, axis=0)
    if len(d) < 2:
        return float("inf")
    ln = np.linalg.norm(d, axis=1)
    ang = np.abs(wrap_angle(np.diff(np.arctan2(d[:, 1], d[:, 0]))))
    turning = ang > 1e-9
    if not turning.any():
        return float("inf")
    return float(np.min(0.5 * (ln[:-1] + ln[1:])[turning] / ang[turning]))


class PathTerm(Term):
    """Eq. 8 with segment tracking and the last-frame penalty for path not yet reached."""

    kind = "path"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)
        self.fixed = models[spec.actor].spec.fixed
        pts = spec.points
        self.a = pts[:-1]
        d = np.diff(pts, axis=0)
        self.len = np.linalg.norm(d, axis=1)
        self.u = d / self.len[:, None]
        self.perp = np.stack([-self.u[:, 1], self.u[:, 0]], 1)
        self.ang = np.arctan2(self.u[:, 1], self.u[:, 0])
        self.au = np.einsum("ij,ij->i", self.a, self.u)
        self.after = np.concatenate([np.cumsum(self.len[::-1])[::-1][1:], [0.0]])  # length of later segments
        self.total = float(self.len.sum())
        self.end = self.len + self.au  # projection of each segment's end on its direction
        # A sprite's direction of motion is a library constant: computed once, not per candidate.
        d = np.asarray(models[spec.actor].displacement, np.float64)
        self.heading = np.arctan2(d[:, 1], d[:, 0])
        self.moving = np.hypot(d[:, 0], d[:, 1]) > STILL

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
        nseg = len(self.len)
        t = np.arange(width)
        if self.spec.window is None:
            act = batch.mask
        else:
            act = (t[None, :] >= lo[:, None]) & (t[None, :] < hi[:, None])
        p = batch.p
        px, py = p[..., 0], p[..., 1]
        if seg0 >= nseg - 1:
            seg = np.full((c, width), seg0, np.int64)  # on the last segment: nothing to track
        else:
            # Rows that passed every segment so far, and only the steps from the
            # earliest of their passing steps on: later segments get cheaper.
            # Nearly every row passes the next segment within a few steps of the
            # last: those steps are searched first, the rest only for rows not found there.
            tau = lo.copy()
            rows = np.arange(c)
            inc = np.zeros((c, width + 1), np.int64)
            ux, uy, end = self.u[:, 0], self.u[:, 1], self.end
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
        f = np.where(batch.mask, batch.seqs, 0)
        da = np.abs(wrap_angle(self.heading[f] - self.ang[seg]))
        # A still sprite has no direction of motion, so no angle cost.
        ang = np.where(act & self.moving[f], da, 0.0)
        rx = px - self.a[:, 0][seg]
        ry = py - self.a[:, 1][seg]
        off = rx * self.perp[:, 0][seg] + ry * self.perp[:, 1][seg]
        # Distance to the segment, not its line: walking on along the line (past the
        # path's end, or backwards before its start) counts as leaving the path.
        along = rx * self.u[:, 0][seg] + ry * self.u[:, 1][seg]
        ln = self.len[seg]
        over = np.maximum(along - ln, 0.0) + np.maximum(-along, 0.0)
        dist = np.where(act, off * off + over * over, 0.0)
        # Remaining at the window's last step (or where the actor holds, if it ends before).
        last = np.clip(np.maximum(hi, lo + 1) - 1, 0, batch.lengths - 1)
        rows = np.arange(c)
        sl = seg[rows, last]
        pl = p[rows, last]
        pr = np.einsum("ij,ij->i", pl - self.a[sl], self.u[sl])
        remaining = self.len[sl] - np.clip(pr, 0.0, self.len[sl]) + self.after[sl]
        # A partial batch (beam search) is charged the path still left at its last
        # step: that is what tells a beam that standing still gets it nowhere.
        return ang, dist, seg, remaining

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
        d = polyline_distance(p, s.points) if len(p) else np.zeros(0)
        mean = float(d.mean()) if d.size else 0.0
        rem = float(remaining[0])
        m = world.models[self.actors[0]]
        motion = footage_motion(m)
        tight = path_tightest_turn(s.points)
        # Frames the window allows: to its end, or to the longest the actor may grow.
        allowed = m.spec.max_length if s.window is None else min(s.window[1] - s.window[0], m.spec.max_length)
        need = self.total / motion["fast_speed"] if motion["fast_speed"] > 0 else float("inf")
        reasons = []
        if rem > s.tolerance:
            walked = self.total - rem
            seg = int(np.clip(np.searchsorted(np.cumsum(self.len), walked, side="right"), 0, len(self.len) - 1))
            at = self.a[seg] + self.u[seg] * (walked - (self.total - self.after[seg] - self.len[seg]))
            why = [f"path not fully walked ({rem:.3g} m of {self.total:.3g} m left, from {walked:.3g} m on, "
                   f"near ({at[0]:.3g}, {at[1]:.3g}), segment {seg + 1} of {len(self.len)})"]
            if tight < motion["tight_radius"]:
                why.append(f"tightest turn in the footage: {motion['tight_radius']:.2g} m radius "
                           f"(the path turns at {tight:.2g} m)")
            if need * m.fps > allowed:
                why.append(f"too slow for the length allowed: needs {need:.3g} s at the footage's fastest run "
                           f"({motion['fast_speed']:.3g} m/s), {allowed / m.fps:.3g} s allowed")
            elif b.lengths[0] < allowed and not b.partial:
                why.append(f"the sequence stopped at {int(b.lengths[0])} of {allowed} frames: the footage's runs "
                           "and transitions do not follow the path on from there")
            reasons.append("; ".join(why))
        if mean > s.tolerance:
            reasons.append(f"mean distance to the path {mean:.3g} m exceeds the tolerance {s.tolerance:g} m")
        return {"cost": float(ca + cd + cr),
                "terms": {"angle": float(ca), "distance": float(cd), "remaining": float(cr)},
                "measures": {"mean_distance": mean, "max_distance": float(d.max()) if d.size else 0.0,
                             "remaining": rem, "path_length": self.total, "path_tightest_turn": tight,
                             "footage_tightest_turn": motion["tight_radius"],
                             "footage_fastest_run": motion["fast_speed"], "needed_s": need},
                "unmet": bool(reasons), "reason": "; ".join(reasons)}
