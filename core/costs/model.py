"""Control costs (Section 5) and the total cost of an animation (eq. 3).

Every cost is evaluated for many candidate sequences of one actor at once
(a padded :class:`Batch`), the other actors held fixed in a :class:`World`,
and vectorized over steps. :class:`CostModel` ties the actors, their
libraries and the spec's constraints together: ``actor_costs(a, batch)`` is the
part of the total cost that depends on actor ``a``, which is all the optimizer
needs to compare candidates, and ``breakdown()`` reports every constraint
separately with the rule that marks it unmet:

- location: the mean distance to the target over the window exceeds ``tolerance``;
- path: the path is not walked to within ``tolerance`` of its end by the end of
  the window, or the mean distance to the path exceeds ``tolerance``;
- collision: some step has a pair of actors closer than ``d_min``;
- frame: fewer than ``min_fraction`` of the window's steps use tagged sprites;
- length: the sequence is shorter than ``min_length``;
- speed, smoothness: preferences, never unmet.

Steps of a window that fall outside an actor's sequence see the actor hold
its first or last state; collisions only count steps where both actors play.
"""

import numpy as np

from ..errors import VideoSpritesError
from .motion import held_index, padded_mask, positions, step_frames
from ..spec.parse import CollisionSpec, FrameSpec, LengthSpec, LocationSpec, PathSpec, SpeedSpec

__all__ = ["Batch", "World", "ActorModel", "CostModel", "polyline_distance", "wrap_angle", "JUMP_SPACING_S",
           "jump_spacing", "jump_stats", "typical_jump_cost", "FOOTAGE_WINDOW_S", "footage_motion",
           "path_tightest_turn"]

_STILL = 1e-4  # metres per frame below which a sprite has no direction of motion (3 mm/s at 30 fps)
_TRACK_AHEAD = 16  # steps past the latest row's last segment change searched first for the next one


def wrap_angle(a):
    """Angles wrapped to ``[-pi, pi)``."""
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


def polyline_distance(points, polyline):
    """Distance of each point ``(..., 2)`` to a polyline ``(K, 2)`` (segments, not lines)."""
    p = np.asarray(points, np.float64)[..., None, :]
    a = polyline[:-1]
    d = polyline[1:] - a
    t = np.clip(np.sum((p - a) * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)
    q = a + t[..., None] * d
    return np.min(np.linalg.norm(p - q, axis=-1), axis=-1)


_FAR = np.iinfo(np.int64).max // 4
# Up to this many other members, a collision looks each one up at the step's frame;
# beyond, a spatial hash keeps the work to the neighbours actually near.
_DIRECT_MEMBERS = 4
# Collision hash keys: frame, then cell column and row (cells of side 2 d_min; 2**20
# cells either way of the origin is 400 km at d_min 0.2 m).
_KEY_OFF = 1 << 20
_KEY_ROW = 1 << 21
_KEY_FRAME = 1 << 42


class Batch:
    """Candidate sequences of one actor: padded sprites, positions, output frames.

    A batch may hold only the *changed part* of the candidates: with a fixed
    start, rows that continue a shared head of the current sequence (``anchor``
    is the position of the rows' first step, ``prev_sprite`` the sprite before
    it); with a fixed end, rows that lead into a shared tail (``anchor`` is the
    position of each row's last step, ``next_sprite`` the sprite after it).
    Costs at output frames outside ``[cut_lo, cut_hi)`` are then the current
    sequence's, cached by :class:`CostModel`.

    Parameters
    ----------
    model : ActorModel
    seqs : ndarray (C, L) int
    lengths : ndarray (C,) int
    anchor : array_like (2,) or (C, 2), optional
        Fixed position of the rows' first (fixed start) or last (fixed end) step.
    anchor_frame : int, optional
        Output frame of that step.
    shared : int
        Steps of the full sequence outside this batch (the shared head or tail).
    prev_sprite, next_sprite : int, optional
        Neighbours of the rows in the full sequence.
    """

    def __init__(self, model, seqs, lengths, anchor=None, anchor_frame=None, shared=0, prev_sprite=None,
                 next_sprite=None):
        spec = model.spec
        self.model = model
        self.seqs = np.asarray(seqs, np.int64)
        self.lengths = np.asarray(lengths, np.int64)
        self.size, self.width = self.seqs.shape
        self.mask = padded_mask(self.lengths, self.width)
        self.fixed = spec.fixed
        anchor = spec.position if anchor is None else anchor
        anchor_frame = spec.anchor_frame if anchor_frame is None else anchor_frame
        self.p, self.v = positions(self.seqs, self.lengths, model.displacement, anchor, self.fixed)
        self.frames = step_frames(self.lengths, self.width, anchor_frame, self.fixed)
        self.first = self.frames[:, 0]
        self.shared = int(shared)
        self.n_total = self.lengths + self.shared
        self.prev_sprite = prev_sprite
        self.next_sprite = next_sprite
        self.cut_lo, self.cut_hi = -_FAR, _FAR
        if shared and self.fixed == "start":
            self.cut_lo = int(anchor_frame)
        elif shared:
            self.cut_hi = int(anchor_frame) + 1
        # A partial batch (beam search) is scored on the steps it has played so far only
        # (and on the path left so far).
        self.partial = False

    @property
    def is_part(self):
        return self.shared > 0

    @classmethod
    def single(cls, model, seq):
        seq = np.asarray(seq, np.int64)
        return cls(model, seq[None, :], np.array([len(seq)]))

    def at_frames(self, frames):
        """Held positions, velocities, sprites at output ``frames`` (K,) or (C, K)."""
        frames = np.broadcast_to(np.asarray(frames, np.int64), (self.size, np.shape(frames)[-1]))
        idx, inside = held_index(frames, self.first, self.lengths)
        p = np.take_along_axis(self.p, idx[:, :, None], axis=1)
        v = np.take_along_axis(self.v, idx[:, :, None], axis=1)
        f = np.take_along_axis(self.seqs, idx, axis=1)
        return p, v, f, inside


class ActorModel:
    """An actor with its library's arrays and transition graph."""

    def __init__(self, spec, library, graph):
        self.spec = spec
        self.library = library
        self.graph = graph
        self.displacement = np.asarray(library.displacement, np.float64)
        self.count = len(self.displacement)
        self.fps = library.fps
        self.speed = np.linalg.norm(self.displacement, axis=1) * self.fps
        for key in ("start_sprite", "end_sprite"):
            s = getattr(spec, key)
            if s is not None and s >= self.count:
                raise VideoSpritesError(f"actor {spec.name!r}: {key} {s} is outside its library's "
                                        f"{self.count} sprites")

    def tag_member(self, tags):
        member = np.zeros(self.count, bool)
        for t in tags:
            member[np.asarray(self.library.tags.get(t, []), np.int64)] = True
        return member


class World:
    """The current sequences of all actors, also laid out on the output timeline.

    Positions and velocities are held before the first and after the last step;
    ``present`` says where an actor actually plays.
    """

    def __init__(self, models):
        self.models = models
        lo = min(m.spec.frame_range[0] for m in models)
        hi = max(m.spec.frame_range[1] for m in models)
        self.origin, self.span = lo, hi - lo
        a = len(models)
        self.p = np.zeros((a, self.span, 2))
        self.v = np.zeros((a, self.span, 2))
        self.sprite = np.zeros((a, self.span), np.int64)
        self.present = np.zeros((a, self.span), bool)
        self.seqs = [None] * a
        self.batches = [None] * a
        # Bounding box and frames of each actor's steps: cheap culling for collisions.
        self.box_lo = np.full((a, 2), np.inf)
        self.box_hi = np.full((a, 2), -np.inf)
        self.span_lo = np.full(a, _FAR)
        self.span_hi = np.full(a, -_FAR)

    def set(self, a, seq):
        seq = np.asarray(seq, np.int64)
        b = Batch.single(self.models[a], seq)
        self.seqs[a] = seq
        self.batches[a] = b
        frames = np.arange(self.origin, self.origin + self.span)
        p, v, f, inside = b.at_frames(frames)
        self.p[a], self.v[a], self.sprite[a], self.present[a] = p[0], v[0], f[0], inside[0]
        self.box_lo[a], self.box_hi[a] = b.p[0].min(axis=0), b.p[0].max(axis=0)
        self.span_lo[a], self.span_hi[a] = b.frames[0, 0], b.frames[0, -1]

    def index(self, frames):
        return np.asarray(frames, np.int64) - self.origin


# --------------------------------------------------------------------------- cost terms


class _Term:
    """A cost term; ``actors`` are the actors it depends on.

    ``frame_costs(a, batch, world)`` gives each row's cost contributions with
    the output frame they belong to, ``final_cost`` what does not belong to a
    frame. Splitting by frame lets :class:`CostModel` score only the changed
    part of candidates.
    """

    kind = ""
    index = None
    state = None

    def frame_costs(self, a, batch, world, cache=None):
        raise NotImplementedError

    def final_cost(self, a, batch, world, cache=None):
        return np.zeros(batch.size)

    def reusable(self, a):
        """Whether costs at unchanged frames may be taken from the current sequence."""
        return True

    def node_penalty(self, model):
        return None

    def cost(self, a, batch, world):
        _, c = self.frame_costs(a, batch, world)
        return c.sum(axis=1) + self.final_cost(a, batch, world)

    def value(self, world):
        """This term's cost for the current sequences."""
        a = self.actors[0]
        return float(self.cost(a, world.batches[a], world)[0])


class SmoothnessTerm(_Term):
    """Eq. 2 times the actor's ``smoothness`` weight, plus the cost of visible jumps.

    Edge ``t -> t+1`` belongs to the frame of step ``t + 1`` for a fixed start
    and of step ``t`` for a fixed end, so that it falls on the changed side.

    Each transition is cheap on its own, but jumps in quick succession flicker
    and a moving sprite shown twice is a frozen picture that slides. So two
    non-natural transitions ``g`` frames apart (``g <= K``, ``K`` =
    :data:`JUMP_SPACING_S` seconds of frames) cost ``cascade * (K + 1 - g) / K``
    more (charged to the later one for a fixed start, to the earlier for a
    fixed end: the changed side), and a repeat ``i -> i`` of a moving sprite
    costs ``cascade``, where ``cascade`` is the library's median non-natural
    transition cost: a jump in a cascade costs about twice a lone one.
    """

    kind = "smoothness"

    def __init__(self, a, model):
        self.actors = (a,)
        self.model = model
        self.strength = model.spec.smoothness
        self.horizon = jump_spacing(model.fps)
        self.cascade = typical_jump_cost(model.graph, model.library.successor)
        self.succ = np.append(np.asarray(model.library.successor, np.int64), -2)
        self.moving = np.append(np.linalg.norm(model.displacement, axis=1) >= _STILL, False)

    def _context(self, batch, world):
        """Up to ``K + 1`` steps of the current sequence next to a part batch: (head, tail)."""
        if not batch.is_part or world is None or world.seqs[self.actors[0]] is None:
            return None, None
        cur = world.seqs[self.actors[0]]
        k = self.horizon + 1
        if batch.fixed == "start":
            return cur[max(batch.shared - k, 0):batch.shared], None
        n = len(cur)
        return None, cur[n - batch.shared:n - batch.shared + k]

    def jump_costs(self, batch, world=None):
        """Per step of ``batch``, the cost of its jumps being close to others and of moving repeats.

        Returns an array (C, W): edge costs placed as :meth:`frame_costs` places them.
        """
        c, w = batch.size, batch.width
        out = np.zeros((c, w))
        if self.cascade <= 0:
            return out
        head, tail = self._context(batch, world)
        # The rows with the current sequence's steps next to them: the head before (fixed
        # start) or the tail after each row's end (fixed end).
        seqs = np.where(batch.mask, batch.seqs, -1)
        pre = 0
        if head is not None and len(head):
            pre = len(head)
            seqs = np.concatenate([np.broadcast_to(head, (c, pre)), seqs], axis=1)
        if tail is not None and len(tail):
            seqs, _ = _append_rows(seqs, batch.lengths, tail)
        if seqs.shape[1] < 2:
            return out
        e_from, e_to = seqs[:, :-1], seqs[:, 1:]
        valid = (e_from >= 0) & (e_to >= 0)
        jump = valid & (self.succ[e_from] != e_to)
        idx = np.arange(jump.shape[1])
        k = self.horizon
        if batch.fixed == "start":
            # Gap to the previous jump, charged to the later jump.
            prev = np.maximum.accumulate(np.where(jump, idx, -_FAR), axis=1)
            prev = np.concatenate([np.full((c, 1), -_FAR), prev[:, :-1]], axis=1)
            gap = idx[None, :] - prev
        else:
            # Gap to the next jump, charged to the earlier jump.
            nxt = np.minimum.accumulate(np.where(jump, idx, _FAR)[:, ::-1], axis=1)[:, ::-1]
            nxt = np.concatenate([nxt[:, 1:], np.full((c, 1), _FAR)], axis=1)
            gap = nxt - idx[None, :]
        near = np.clip((k + 1 - gap) / k, 0.0, None)
        edge = np.where(jump, near, 0.0)
        edge += valid & (e_from == e_to) & self.moving[e_from]
        edge *= self.cascade
        # Edge e (steps e -> e + 1 of the extended rows) belongs to step e + 1 (fixed start)
        # or e (fixed end); the context's own steps are not this batch's.
        if batch.fixed == "start":
            out[:, max(1 - pre, 0):] = edge[:, max(pre - 1, 0):pre - 1 + w]
        else:
            n = min(w, edge.shape[1])
            out[:, :n] = np.where(batch.mask[:, :n], edge[:, :n], 0.0)
        return out

    def frame_costs(self, a, batch, world, cache=None):
        s = batch.seqs
        c, w = batch.size, batch.width
        g = self.model.graph
        out = np.zeros((c, w))
        if w >= 2:
            valid = batch.mask[:, 1:]
            e = g.pair_costs(np.where(valid, s[:, :-1], 0), np.where(valid, s[:, 1:], 0))
            e = np.where(valid, e, 0.0)
            if batch.fixed == "start":
                out[:, 1:] = e
            else:
                out[:, :-1] = e
        if batch.prev_sprite is not None:
            out[:, 0] += g.pair_costs(np.full(c, batch.prev_sprite), s[:, 0])
        if batch.next_sprite is not None:
            last = np.maximum(batch.lengths - 1, 0)
            rows = np.arange(c)
            out[rows, last] += g.pair_costs(s[rows, last], np.full(c, batch.next_sprite))
        out += self.jump_costs(batch, world)
        return batch.frames, self.strength * out

    def report(self, world):
        seq = world.seqs[self.actors[0]]
        c = self.model.graph.pair_costs(seq[:-1], seq[1:])
        smooth = float(self.strength * c.sum())
        cascade = float(self.strength * self.jump_costs(Batch.single(self.model, seq)).sum())
        missing = int(np.sum(~np.isfinite(c)))
        stats = jump_stats(self.model, seq)
        measures = {"transitions": stats["jumps"], "missing_transitions": missing}
        measures.update({k: v for k, v in stats.items() if k != "jumps"})
        return {"cost": smooth + cascade, "terms": {"smoothness": smooth, "cascade": cascade},
                "measures": measures,
                "unmet": missing > 0, "reason": f"{missing} transitions do not exist" if missing else ""}


#: jumps closer than this (seconds) are charged as a cascade (see :class:`SmoothnessTerm`). The
#: charge fades to nothing at this gap, so it is twice the sixth of a second that jumps may come
#: at on average: with a horizon of a sixth, walks that hug a path settled just inside it (a
#: jump every 4.9-5.1 frames on the mouse's circle, issue 13).
JUMP_SPACING_S = 1.0 / 3.0


def jump_spacing(fps):
    """``K``: frames within which a second jump counts as part of a cascade (at least 2)."""
    return max(2, int(round(JUMP_SPACING_S * fps)))


def typical_jump_cost(graph, successor):
    """Median cost of a library's non-natural transitions (0 if it has none)."""
    cached = getattr(graph, "_typical_jump", None)
    if cached is not None:
        return cached
    csr = graph.csr
    rows = np.repeat(np.arange(csr.shape[0]), np.diff(csr.indptr))
    jumps = csr.data[np.asarray(successor, np.int64)[rows] != csr.indices]
    value = float(np.median(jumps)) if jumps.size else 0.0
    graph._typical_jump = value
    return value


def jump_stats(model, seq):
    """How often and how visibly a sequence jumps.

    Parameters
    ----------
    model : ActorModel
    seq : ndarray of int
        The actor's sprites.

    Returns
    -------
    dict
        ``jumps`` (non-natural transitions), ``jumps_per_second``,
        ``close_jumps`` (jumps within ``K`` frames of the previous one, see
        :class:`SmoothnessTerm`), ``shortest_gap`` (fewest frames between two
        jumps, null with fewer than two), ``repeats`` (``i -> i``),
        ``moving_repeats`` (repeats of a moving sprite: a frozen picture that
        slides), ``mean_cost`` (of all transitions used; natural successors
        cost 0), ``mean_jump_cost`` (of the jumps), ``typical_jump_cost``
        (median of the library's non-natural transitions), ``natural_fraction``.
    """
    seq = np.asarray(seq, np.int64)
    succ = np.asarray(model.library.successor, np.int64)
    a, b = seq[:-1], seq[1:]
    jump = succ[a] != b
    at = np.nonzero(jump)[0]
    gaps = np.diff(at)
    c = model.graph.pair_costs(a, b) if len(a) else np.zeros(0)
    c = np.where(np.isfinite(c), c, np.nan)
    moving = np.linalg.norm(model.displacement[a], axis=1) >= _STILL if len(a) else np.zeros(0, bool)
    seconds = len(seq) / model.fps
    return {"jumps": int(jump.sum()), "jumps_per_second": float(jump.sum() / seconds) if seconds else 0.0,
            "close_jumps": int(np.sum(gaps <= jump_spacing(model.fps))),
            "shortest_gap": int(gaps.min()) if gaps.size else None,
            "repeats": int(np.sum(a == b)), "moving_repeats": int(np.sum((a == b) & moving)),
            "mean_cost": float(np.nanmean(c)) if c.size and np.isfinite(c).any() else 0.0,
            "mean_jump_cost": float(np.nanmean(c[jump])) if jump.any() and np.isfinite(c[jump]).any() else 0.0,
            "typical_jump_cost": typical_jump_cost(model.graph, succ),
            "natural_fraction": float(1.0 - jump.mean()) if len(a) else 1.0}


#: seconds of natural run over which the footage's speed and turns are measured
FOOTAGE_WINDOW_S = 0.5


def footage_motion(model):
    """What the footage's natural runs can do: their fastest speed and tightest turn.

    Over every window of :data:`FOOTAGE_WINDOW_S` seconds of a natural run
    (mirrors included): ``fast_speed``, the 95th percentile of the mean
    speed (m/s), and ``tight_radius``, the 5th percentile of the turning
    radius (arc length over the change of direction, m) of the windows that
    move at least half the median speed. Cached on the model.

    Parameters
    ----------
    model : ActorModel

    Returns
    -------
    dict
    """
    cached = getattr(model, "_footage_motion", None)
    if cached is not None:
        return cached
    succ = np.asarray(model.library.successor, np.int64)
    d = model.displacement
    w = max(2, int(round(FOOTAGE_WINDOW_S * model.fps)))
    cur = np.arange(len(d))
    ok = np.ones(len(d), bool)
    chain = [cur]
    for _ in range(w - 1):
        nxt = succ[cur]
        ok &= nxt >= 0
        cur = np.where(nxt >= 0, nxt, cur)
        chain.append(cur)
    idx = np.stack(chain, 1)[ok]
    out = {"fast_speed": 0.0, "tight_radius": float("inf")}
    if len(idx):
        steps = d[idx]                                     # (K, w, 2)
        arc = np.linalg.norm(steps, axis=-1).sum(axis=1)
        speed = arc / w * model.fps
        half = w // 2
        h1 = steps[:, :half].sum(axis=1)
        h2 = steps[:, half:].sum(axis=1)
        turn = np.abs(wrap_angle(np.arctan2(h2[:, 1], h2[:, 0]) - np.arctan2(h1[:, 1], h1[:, 0])))
        moving = speed >= 0.5 * np.median(speed)
        radius = arc / np.maximum(2 * turn, 1e-9)          # two halves: the turn between their mean directions
        out["fast_speed"] = float(np.quantile(speed, 0.95))
        if moving.any():
            out["tight_radius"] = float(np.quantile(radius[moving], 0.05))
    model._footage_motion = out
    return out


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


def _append_rows(seqs, lengths, tail):
    """Rows (C, W) padded with -1, each continued by ``tail`` right after its own length."""
    c, w = seqs.shape
    t = len(tail)
    out = np.full((c, w + t), -1, np.int64)
    out[:, :w] = np.where(np.arange(w)[None, :] < lengths[:, None], seqs[:, :w], -1)
    rows = np.repeat(np.arange(c), t)
    cols = (lengths[:, None] + np.arange(t)[None, :]).ravel()
    out[rows, cols] = np.tile(tail, c)
    return out, lengths + t


def _rows_at(batch, frames):
    """Held state of the single-row ``batch`` at per-row ``frames`` (C, K)."""
    idx, inside = held_index(frames, np.repeat(batch.first, len(frames)), np.repeat(batch.lengths, len(frames)))
    return batch.p[0][idx], batch.v[0][idx], batch.seqs[0][idx], inside


class LocationTerm(_Term):
    """Eq. 7 per frame of the window (or of the actor's steps)."""

    kind = "location"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.follower = spec.actor
        self.leader = spec.relative_to
        self.actors = (spec.actor,) if spec.relative_to is None else (spec.actor, spec.relative_to)

    def reusable(self, a):
        # The heading is smoothed over neighbouring steps, which a cut would split.
        return self.spec.offset_frame != "heading"

    def _frames(self, fb):
        if self.spec.window is not None:
            f = np.arange(*self.spec.window)[None, :].repeat(fb.size, 0)
            return f, np.ones(f.shape, bool)
        return fb.frames, fb.mask

    def _target(self, frames, lp, lv):
        s = self.spec
        if s.target is not None:
            return np.broadcast_to(np.asarray(s.target), frames.shape + (2,))
        if s.track is not None:
            tr = s.track
            return np.stack([np.interp(frames, tr[:, 0], tr[:, 1]), np.interp(frames, tr[:, 0], tr[:, 2])], -1)
        off = np.asarray(s.offset)
        if s.offset_frame == "world":
            return lp + off
        # Heading from the leader's velocity, smoothed over a few steps so gait jitter does not swing it.
        k = 4
        cs = np.cumsum(np.pad(lv, ((0, 0), (k + 1, k), (0, 0)), mode="edge"), axis=1)
        sm = cs[:, 2 * k + 1:] - cs[:, :-2 * k - 1]
        norm = np.linalg.norm(sm, axis=-1, keepdims=True)
        fwd = np.where(norm > 1e-12, sm / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))
        left = np.stack([-fwd[..., 1], fwd[..., 0]], -1)
        return lp + off[0] * fwd + off[1] * left

    def _distances(self, a, batch, world):
        if a == self.follower:
            frames, w = self._frames(batch)
            p, _, _, inside = batch.at_frames(frames)
            if self.leader is None:
                target = self._target(frames, None, None)
            else:
                lp, lv, _, _ = _rows_at(world.batches[self.leader], frames)
                target = self._target(frames, lp, lv)
        else:  # the leader's candidates move the follower's target
            fb = world.batches[self.follower]
            f1, w1 = self._frames(fb)
            p1, _, _, in1 = fb.at_frames(f1)
            lp, lv, _, _ = batch.at_frames(f1[0])
            target = self._target(np.broadcast_to(f1[0], lp.shape[:2]), lp, lv)
            frames = np.broadcast_to(f1, target.shape[:2])
            p = np.broadcast_to(p1, target.shape)
            w = np.broadcast_to(w1, target.shape[:2])
            inside = np.broadcast_to(in1, target.shape[:2])
        if batch.partial:
            w = w & inside
        d2 = np.sum((p - target) ** 2, axis=-1)
        return frames, d2, w

    def frame_costs(self, a, batch, world, cache=None):
        frames, d2, w = self._distances(a, batch, world)
        return frames, self.spec.strength * np.where(w, d2, 0.0)

    def _after_end(self, a, batch, world):
        """Squared distances at the leader's frames after the follower's last one, and which count.

        A follower that ends before its leader stands where it stopped while the
        leader walks on: those frames are part of following too (without them
        the cheapest formation is the shortest). Fixed-start actors, no window.
        Returns ``(d2, valid)``, (C, K) each, or None when there are none.
        """
        if self.leader is None or self.spec.window is not None:
            return None
        models = world.models
        if models[self.follower].spec.fixed != "start" or models[self.leader].spec.fixed != "start":
            return None
        fb = batch if a == self.follower else world.batches[self.follower]
        lb = batch if a == self.leader else world.batches[self.leader]
        f_end = fb.frames[np.arange(fb.size), fb.lengths - 1]
        l_end = lb.frames[np.arange(lb.size), lb.lengths - 1]
        span = int(l_end.max() - f_end.min())
        if span <= 0:
            return None
        frames = f_end[:, None] + np.arange(1, span + 1)[None, :]  # (Cf, K)
        if a == self.follower:
            lp, lv, _, _ = _rows_at(lb, frames)
        else:
            lp, lv, _, _ = lb.at_frames(frames[0])
            if lb.is_part:
                # before the candidates' cut the leader plays its current sequence
                cp, cv, _, _ = world.batches[self.leader].at_frames(frames[0])
                early = (frames[0] < lb.cut_lo)[None, :, None]
                lp, lv = np.where(early, cp, lp), np.where(early, cv, lv)
            frames = np.broadcast_to(frames, lp.shape[:2])
        target = self._target(frames, lp, lv)
        last = fb.p[np.arange(fb.size), fb.lengths - 1]  # (Cf, 2), held
        d2 = np.sum((last[:, None, :] - target) ** 2, axis=-1)
        return d2, frames <= l_end[:, None]

    def final_cost(self, a, batch, world, cache=None):
        got = None if batch.partial else self._after_end(a, batch, world)
        if got is None:
            return np.zeros(batch.size)
        d2, valid = got
        return self.spec.strength * np.where(valid, d2, 0.0).sum(axis=1)

    def report(self, world):
        _, d2, w = self._distances(self.follower, world.batches[self.follower], world)
        d = np.sqrt(d2[0][w[0]])
        after = self._after_end(self.follower, world.batches[self.follower], world)
        if after is not None:
            d = np.concatenate([d, np.sqrt(after[0][0][after[1][0]])])
        cost = float(self.spec.strength * np.sum(d ** 2))
        mean = float(d.mean()) if d.size else 0.0
        unmet = mean > self.spec.tolerance
        return {"cost": cost, "terms": {"location": cost},
                "measures": {"mean_distance": mean, "max_distance": float(d.max()) if d.size else 0.0},
                "unmet": bool(unmet),
                "reason": f"mean distance to the target {mean:.3g} m exceeds the tolerance "
                          f"{self.spec.tolerance:g} m" if unmet else ""}


class PathTerm(_Term):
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
        self.moving = np.hypot(d[:, 0], d[:, 1]) > _STILL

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


class CollisionTerm(_Term):
    """Eq. 9 over every pair of a group, on steps where both actors play."""

    kind = "collision"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = spec.actors
        self.members = np.asarray(spec.actors, np.int64)

    def frame_costs(self, a, batch, world, cache=None):
        """Penalty per candidate step from every other member within ``d_min`` at that frame.

        With a few other members, each is looked up at the step's frame. With
        more, a spatial hash on (frame, cell of side ``2 d_min``): the present
        steps of the other members whose bounding boxes come within reach, sorted
        by key; each candidate step looks in the 2 x 2 cells its ``d_min`` disc
        can touch. Work then grows with the candidate steps and the neighbours
        actually found, not with the number of members.
        """
        out = np.zeros((batch.size, batch.width))
        others = self.members[self.members != a]
        gi = world.index(batch.frames)
        inside = batch.mask & (gi >= 0) & (gi < world.span)
        if not inside.any() or others.size == 0:
            return batch.frames, out
        dmin = self.spec.d_min
        if others.size <= _DIRECT_MEMBERS:
            pen = self._direct(world, others, np.clip(gi, 0, world.span - 1), batch.p, dmin)
            return batch.frames, self.spec.strength * np.where(inside, pen, 0.0)
        q = batch.p[inside]
        lo, hi = q.min(axis=0) - dmin, q.max(axis=0) + dmin
        f0, f1 = batch.frames[inside].min(), batch.frames[inside].max()
        near = (np.all(world.box_lo[others] <= hi, axis=1) & np.all(world.box_hi[others] >= lo, axis=1)
                & (world.span_lo[others] <= f1) & (world.span_hi[others] >= f0))
        keys, pts = self._hash(world, others[near])
        if keys.size == 0:
            return batch.frames, out
        u = q / (2.0 * dmin)
        cell = np.floor(u).astype(np.int64)
        cell -= (u - cell < 0.5)          # the lower of the two cells per axis the disc reaches
        base = gi[inside] * _KEY_FRAME + (cell[:, 0] + _KEY_OFF) * _KEY_ROW + (cell[:, 1] + _KEY_OFF)
        # Keys are integers, so the end of cell k's range is the start of k + 1's:
        # one sorted search finds the ranges of all four cells of every step.
        k = base[:, None] + np.array([0, 1, _KEY_ROW, _KEY_ROW + 1])[None, :]
        pos = np.searchsorted(keys, np.stack([k, k + 1], -1).ravel()).reshape(-1, 4, 2)
        start, n = pos[..., 0].ravel(), (pos[..., 1] - pos[..., 0]).ravel()
        hit = np.flatnonzero(n)
        pen = np.zeros(len(q))
        if hit.size:
            n = n[hit]
            rows = np.repeat(hit // 4, n)
            idx = np.repeat(start[hit] - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
            d = np.linalg.norm(q[rows] - pts[idx], axis=1)
            pen = np.bincount(rows, np.maximum(dmin - d, 0.0), minlength=len(q))
        out[inside] = pen
        return batch.frames, self.spec.strength * out

    @staticmethod
    def _direct(world, others, g, q, dmin):
        """Penalties of steps at timeline indices ``g``, positions ``q``, from each of a few ``others``.

        An actor stands at one place per frame, so with few others looking each
        one up at the step's frame is cheaper than hashing their tracks.
        """
        pen = np.zeros(g.shape)
        for o in others:
            d = np.hypot(q[..., 0] - world.p[o, g, 0], q[..., 1] - world.p[o, g, 1])
            pen += np.where(world.present[o, g], np.maximum(dmin - d, 0.0), 0.0)
        return pen

    def _hash(self, world, others):
        """Sorted hash keys and positions of the present steps of ``others``."""
        ko, g = np.nonzero(world.present[others])
        pts = world.p[others[ko], g]
        cell = np.floor(pts / (2.0 * self.spec.d_min)).astype(np.int64)
        keys = g * _KEY_FRAME + (cell[:, 0] + _KEY_OFF) * _KEY_ROW + (cell[:, 1] + _KEY_OFF)
        order = np.argsort(keys, kind="stable")
        return keys[order], pts[order]

    def value(self, world):
        return self.report(world)["cost"]

    def pair_distances(self, world):
        """Distances (G, K, K) of the members on the timeline, ``inf`` where one is absent."""
        p = world.p[self.members].transpose(1, 0, 2)          # (G, K, 2)
        pres = world.present[self.members].T                  # (G, K)
        d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
        both = pres[:, :, None] & pres[:, None, :]
        return np.where(both, d, np.inf)

    def report(self, world):
        d = self.pair_distances(world)
        k = len(self.members)
        iu = np.triu_indices(k, 1)
        dd = d[:, iu[0], iu[1]]                               # (G, pairs)
        pen = np.maximum(self.spec.d_min - dd, 0.0)
        pen[~np.isfinite(dd)] = 0.0
        cost = float(self.spec.strength * pen.sum())
        close = dd < self.spec.d_min
        pairs = np.nonzero(close.any(axis=0))[0]
        names = [world.models[i].spec.name for i in self.members]
        violated = [[names[iu[0][p]], names[iu[1][p]]] for p in pairs]
        mind = float(dd[np.isfinite(dd)].min()) if np.isfinite(dd).any() else float("inf")
        return {"cost": cost, "terms": {"collision": cost},
                "measures": {"violated_pairs": len(violated), "violating_steps": int(close.sum()),
                             "min_distance": mind, "pairs": violated[:50]},
                "unmet": bool(violated),
                "reason": f"{len(violated)} pairs come closer than d_min = {self.spec.d_min:g} m "
                          f"(closest {mind:.3g} m)" if violated else ""}


class FrameTerm(_Term):
    """Eq. 10: ``lambda`` per window step whose sprite is outside the tagged group."""

    kind = "frame"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)
        self.member = models[spec.actor].tag_member(spec.tags)
        w = spec.window
        if w is None:
            w = models[spec.actor].spec.frame_range
        self.window = w
        self.frames = np.arange(*w)

    def _outside(self, batch):
        _, _, f, inside = batch.at_frames(self.frames)
        out = ~self.member[f]
        return out & inside if batch.partial else out

    def frame_costs(self, a, batch, world, cache=None):
        out = self._outside(batch)
        return np.broadcast_to(self.frames, out.shape), self.spec.strength * out

    def node_penalty(self, model):
        return self.spec.strength * (~self.member).astype(np.float64)

    def report(self, world):
        out = self._outside(world.batches[self.actors[0]])[0]
        frac = 1.0 - float(out.mean())
        unmet = frac < self.spec.min_fraction
        cost = float(self.spec.strength * out.sum())
        return {"cost": cost, "terms": {"frame": cost}, "measures": {"fraction_tagged": frac},
                "unmet": bool(unmet),
                "reason": f"only {frac:.0%} of the window's steps use sprites tagged {list(self.spec.tags)} "
                          f"(wanted {self.spec.min_fraction:.0%})" if unmet else ""}


class LengthTerm(_Term):
    """``strength * max(L - n, 0)``."""

    kind = "length"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)

    def frame_costs(self, a, batch, world, cache=None):
        return batch.frames[:, :0], np.zeros((batch.size, 0))

    def final_cost(self, a, batch, world, cache=None):
        if batch.partial:
            return np.zeros(batch.size)
        return self.spec.strength * np.maximum(self.spec.min_length - batch.n_total, 0).astype(np.float64)

    def report(self, world):
        n = len(world.seqs[self.actors[0]])
        cost = float(self.spec.strength * max(self.spec.min_length - n, 0))
        unmet = n < self.spec.min_length
        return {"cost": cost, "terms": {"length": cost}, "measures": {"length": n},
                "unmet": bool(unmet),
                "reason": f"{n} frames, shorter than {self.spec.min_length}" if unmet else ""}


class SpeedTerm(_Term):
    """``strength * max(1 - |v| / v_ref, 0)`` per step."""

    kind = "speed"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)
        m = models[spec.actor]
        vref = spec.reference_speed
        if vref is None:
            vref = float(np.quantile(m.speed, 0.9)) if m.count else 1.0
        self.vref = max(vref, 1e-9)
        self.per_sprite = spec.strength * np.maximum(1.0 - m.speed / self.vref, 0.0)

    def frame_costs(self, a, batch, world, cache=None):
        f = np.where(batch.mask, batch.seqs, 0)
        return batch.frames, np.where(batch.mask, self.per_sprite[f], 0.0)

    def node_penalty(self, model):
        return self.per_sprite

    def report(self, world):
        seq = world.seqs[self.actors[0]]
        cost = float(self.per_sprite[seq].sum())
        m = world.models[self.actors[0]]
        return {"cost": cost, "terms": {"speed": cost},
                "measures": {"mean_speed": float(m.speed[seq].mean()), "reference_speed": self.vref},
                "unmet": False, "reason": ""}


_TERMS = {LocationSpec: LocationTerm, PathSpec: PathTerm, CollisionSpec: CollisionTerm, FrameSpec: FrameTerm,
          LengthSpec: LengthTerm, SpeedSpec: SpeedTerm}


class CostModel:
    """The total cost (eq. 3) of an animation spec over its libraries.

    Parameters
    ----------
    spec : core.spec.AnimationSpec
    libraries : list of core.library.Library
        Indexed by the actors' ``library``.
    graphs : list of TransitionGraph
        Transition costs of each library.
    """

    def __init__(self, spec, libraries, graphs):
        self.spec = spec
        self.models = []
        fps = {}
        for a in spec.actors:
            lib = libraries[a.library]
            self.models.append(ActorModel(a, lib, graphs[a.library]))
            fps.setdefault(lib.fps, a.name)
        if len(fps) > 1:
            raise VideoSpritesError("actors use libraries of different frame rates: "
                                    + ", ".join(f"{n!r} at {f:g} fps" for f, n in fps.items()))
        self.terms = [SmoothnessTerm(i, m) for i, m in enumerate(self.models)]
        self.terms += [_TERMS[type(c)](c, self.models) for c in spec.constraints]
        self.terms_of = [[t for t in self.terms if i in t.actors] for i in range(len(self.models))]
        self.world = World(self.models)
        # Actors without a sequence yet (beam search solves them one by one) are absent:
        # terms that need them are skipped, collisions simply do not see them.
        self.active = np.zeros(len(self.models), bool)
        # (term, actor) -> current sequence's per-frame costs, for scoring changed parts only.
        self._cache = {}

    @property
    def n_actors(self):
        return len(self.models)

    def set_sequence(self, a, seq):
        self.world.set(a, seq)
        self.active[a] = True
        for t in self.terms_of[a]:
            for b in t.actors:
                self._cache.pop((id(t), b), None)

    def reusable(self, a):
        """Whether candidates of ``a`` may be scored on their changed part only."""
        return all(t.reusable(a) for t in self.terms_of[a])

    def _uses(self, t, a):
        return t.kind == "collision" or all(self.active[i] or i == a for i in t.actors)

    def _cached(self, t, a):
        key = (id(t), a)
        c = self._cache.get(key)
        if c is None:
            c = {}
            b = self.world.batches[a]
            frames, costs = t.frame_costs(a, b, self.world, cache=c)
            t.final_cost(a, b, self.world, cache=c)
            f = np.asarray(frames[0]).ravel()
            order = np.argsort(f, kind="stable")
            c["frames"] = f[order]
            c["cum"] = np.concatenate([[0.0], np.cumsum(np.asarray(costs[0]).ravel()[order])])
            self._cache[key] = c
        return c

    def actor_costs(self, a, batch):
        """Part of the total cost that depends on actor ``a``, for each row of ``batch``.

        A batch of changed parts (see :class:`Batch`) adds the current
        sequence's costs at the unchanged frames.
        """
        total = np.zeros(batch.size)
        w = self.world
        for t in self.terms_of[a]:
            if not self._uses(t, a):
                continue
            if batch.is_part:
                c = self._cached(t, a)
                frames, costs = t.frame_costs(a, batch, w, cache=c)
                inside = (frames >= batch.cut_lo) & (frames < batch.cut_hi)
                total += np.where(inside, costs, 0.0).sum(axis=1) + t.final_cost(a, batch, w, cache=c)
                fr, cum = c["frames"], c["cum"]
                total += cum[np.searchsorted(fr, batch.cut_lo)] + cum[-1] - cum[np.searchsorted(fr, batch.cut_hi)]
            else:
                _, costs = t.frame_costs(a, batch, w)
                total += costs.sum(axis=1) + t.final_cost(a, batch, w)
        return total

    def actor_cost(self, a):
        return float(self.actor_costs(a, self.world.batches[a])[0])

    def total(self):
        """Total cost of the current sequences."""
        return float(sum(t.value(self.world) for t in self.terms))

    def frame_terms(self, a):
        return [t for t in self.terms_of[a] if t.kind == "frame"]

    def breakdown(self):
        """Every term's cost, sub-costs, measures and whether it is unmet.

        Each row names its ``constraint`` (index in the spec, None for an
        actor's smoothness) and that constraint's ``id`` (None when the spec
        gave none, and for smoothness rows).
        """
        out = []
        names = [m.spec.name for m in self.models]
        ids = {c.index: getattr(c, "id", None) for c in self.spec.constraints}
        for t in self.terms:
            r = t.report(self.world)
            entry = {"constraint": t.index, "id": None if t.index is None else ids.get(t.index),
                     "type": t.kind, "actors": [names[i] for i in t.actors]}
            entry.update(r)
            out.append(entry)
        return out
