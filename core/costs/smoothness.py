"""Smoothness (Section 4, eq. 2): the transition costs of a sequence, and how it jumps."""

import numpy as np

from .state import FAR, STILL, Batch, append_rows
from .term import Term, TermReport

__all__ = ["SmoothnessTerm", "JUMP_SPACING_S", "jump_spacing", "typical_jump_cost", "jump_stats"]


class SmoothnessTerm(Term):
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
        self.moving = np.append(np.linalg.norm(model.displacement, axis=1) >= STILL, False)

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

    def step_charges(self, src, nxt, since):
        """The jump charges of one step ``src -> nxt`` for many states at once (the reach search's step).

        The rule of :meth:`jump_costs`, taken one transition at a time: ``since``
        counts each state's transitions since its last jump (at most ``K + 1``,
        where ``K`` is :attr:`horizon`), so a jump's gap to the last one is
        ``since + 1``.

        Returns
        -------
        charge : ndarray
            ``cascade`` times the closeness of a jump to the last one, plus
            ``cascade`` for a moving sprite repeated.
        since : ndarray
            The counts after the step.
        """
        k = self.horizon
        jump = self.succ[src] != nxt
        near = np.clip((k - since) / k, 0.0, None)
        extra = np.where(jump, near, 0.0) + ((nxt == src) & self.moving[src])
        return self.cascade * extra, np.where(jump, 0, np.minimum(since + 1, k + 1))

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
            seqs, _ = append_rows(seqs, batch.lengths, tail)
        if seqs.shape[1] < 2:
            return out
        e_from, e_to = seqs[:, :-1], seqs[:, 1:]
        valid = (e_from >= 0) & (e_to >= 0)
        jump = valid & (self.succ[e_from] != e_to)
        idx = np.arange(jump.shape[1])
        k = self.horizon
        if batch.fixed == "start":
            # Gap to the previous jump, charged to the later jump.
            prev = np.maximum.accumulate(np.where(jump, idx, -FAR), axis=1)
            prev = np.concatenate([np.full((c, 1), -FAR), prev[:, :-1]], axis=1)
            gap = idx[None, :] - prev
        else:
            # Gap to the next jump, charged to the earlier jump.
            nxt = np.minimum.accumulate(np.where(jump, idx, FAR)[:, ::-1], axis=1)[:, ::-1]
            nxt = np.concatenate([nxt[:, 1:], np.full((c, 1), FAR)], axis=1)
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
        return TermReport(cost=smooth + cascade,
                          terms={"smoothness": smooth, "cascade": cascade},
                          measures=measures,
                          unmet=missing > 0,
                          reason=f"{missing} transitions do not exist" if missing else "")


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
    moving = np.linalg.norm(model.displacement[a], axis=1) >= STILL if len(a) else np.zeros(0, bool)
    seconds = len(seq) / model.fps
    return {"jumps": int(jump.sum()), "jumps_per_second": float(jump.sum() / seconds) if seconds else 0.0,
            "close_jumps": int(np.sum(gaps <= jump_spacing(model.fps))),
            "shortest_gap": int(gaps.min()) if gaps.size else None,
            "repeats": int(np.sum(a == b)), "moving_repeats": int(np.sum((a == b) & moving)),
            "mean_cost": float(np.nanmean(c)) if c.size and np.isfinite(c).any() else 0.0,
            "mean_jump_cost": float(np.nanmean(c[jump])) if jump.any() and np.isfinite(c[jump]).any() else 0.0,
            "typical_jump_cost": typical_jump_cost(model.graph, succ),
            "natural_fraction": float(1.0 - jump.mean()) if len(a) else 1.0}
