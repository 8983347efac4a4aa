"""Optimization by repeated subsequence replacement (Section 4.2).

Hill climbing over whole sequences: pick a pair of steps ``k <= l`` of one
actor's sequence and replace

- a middle piece ``s_k..s_l`` by ``S*(s_k -> t) S*(t -> s_l)`` for every
  ``t`` in ``F(s_k) & B(s_l)``,
- the start ``s_1..s_l`` by ``S*(t -> s_l)`` for every ``t`` in ``B(s_l)``,
- the end ``s_k..s_n`` by ``S*(s_k -> t)`` for every ``t`` in ``F(s_k)``;

all candidates are scored together with the vectorized total cost and the best
is kept only if it lowers the cost. Candidates longer than the actor's
``max_length`` are cut and shorter than ``min_length`` extended at the free end
(the end for a fixed start, the start for a fixed end) with the cheapest
continuation, so fixed-length actors get the same variety of moves.

The approximating cost ``C^`` that defines ``F``, ``B`` and ``S*`` is the
smoothness cost, plus the speed preference for actors that have one, plus an
actor's frame constraint when most of the replaced steps lie in its window
(Section 6.1). After a run of failed tries, a middle move brings siblings:
pieces of other lengths from the same ``k`` (fixed start) or to the same ``l``
(fixed end), scored in the same batch (they share the head or the tail, so the
batch costs little more than one move's), each counted as a try. An actor
shorter than its ``max_length`` also tries, after such failures, growing
moves: its free end replaced by a longer piece, continued by natural runs or
found by a short beam search under the real cost (:func:`grow_search`), so
that a slow animal's sequence grows until its path is walked. Several actors
are optimized in turns of ``turn`` tries each, the others held fixed. The search ends when every actor has failed
``patience`` tries in a row, after ``max_iterations`` tries, or at
``time_limit``; only the time limit makes results depend on machine speed.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from ..costs.state import Batch
from ..costs.variety import TWIN_WINDOW_S, twin_window
from ..errors import Cancelled
from ..progress import check_cancel, report
from .beam import beam_search, patience_for
from .moves import candidates, grow_search, part_batch, pick_move, piece_length, siblings, stack_pieces

__all__ = ["OptimizeResult", "Replacement", "optimize", "formation_stages", "copy_followers",
           "COPY_OFFSET_S"]


@dataclass
class OptimizeResult:
    """What :func:`optimize` returns.

    Attributes
    ----------
    sequences : list of ndarray
        Final sprite sequence per actor.
    total : float
        Total cost.
    history : list of (float, int, float)
        ``(seconds, iteration, total cost)`` at the start and after every accepted change.
    iterations, accepted : int
        Tries made and changes kept.
    stopped : str
        ``"patience"``, ``"iterations"``, ``"time"``, or ``"cancelled"`` for
        the partial result a cancel carries (see :func:`optimize`).
    elapsed : float
        Seconds.
    formation : list of str
        What the followers' copies of their leaders did, where the copy from
        :data:`COPY_OFFSET_S` in missed the formation's tolerance (see
        :meth:`Replacement._try_leader_copies`).
    """

    sequences: list
    total: float
    history: list = field(default_factory=list)
    iterations: int = 0
    accepted: int = 0
    stopped: str = ""
    elapsed: float = 0.0
    formation: list = field(default_factory=list)


#: A formation follower that copies its leader's sprites (see copy_followers) starts the copy about
#: this many seconds into the leader's sequence (one frame past the twin window of
#: core.costs.variety) unless its follow constraint says in_step: it keeps its place without
#: walking in step.
COPY_OFFSET_S = TWIN_WINDOW_S

# Every this many failed tries in a row add a sibling to a middle move (at most _SIBLINGS moves in all).
_SIBLING_AFTER = 10
_SIBLINGS = 16
# Near a local minimum, an actor shorter than its max_length tries a growing move this often: the
# free end replaced and the sequence made longer (a slow animal needs more frames for its path).
_GROW_AFTER = 10
_GROW_SHARE = 0.2
# And this often (fixed start only) by a search under the real cost (grow_search), replacing and
# adding at most _SEARCH_SECONDS of frames each, with beams of _SEARCH_WIDTH: a search costs a
# batch per step, tens of plain tries.
_SEARCH_SHARE = 0.02
_SEARCH_SECONDS = 2.0
_SEARCH_WIDTH = 16


def formation_stages(model):
    """Actors grouped by how many formation links lead from them to a free actor.

    Stage 0 holds the actors that follow nobody, stage 1 those that follow a
    stage-0 actor (a location constraint ``relative_to`` it), and so on. An
    empty list means one stage (no formations, or followers in a cycle).
    """
    n = model.n_actors
    links = [(t.follower, t.leader) for t in model.terms if t.kind == "location" and t.leader is not None]
    if not links:
        return []
    level = np.zeros(n, np.int64)
    for _ in range(n):
        changed = False
        for f, lead in links:
            if level[f] < level[lead] + 1:
                level[f] = level[lead] + 1
                changed = True
        if not changed:
            return [np.nonzero(level == k)[0] for k in range(int(level.max()) + 1)]
    return []  # a cycle of followers: no order to solve them in


def optimize(model, paths, initial, patience=3000, max_iterations=None, time_limit=None, turn=100, seed=0,
             progress=None, cancel=None, on_improvement=None, stages=None, stage_width=64):
    """Minimize the total cost by repeated subsequence replacement.

    Parameters
    ----------
    model : core.costs.model.CostModel
    paths : ApproxPaths
    initial : list of ndarray
        Starting sequence per actor.
    patience : int
        Failed tries in a row after which an actor counts as converged.
    max_iterations : int, optional
        Budget of tries, all actors together.
    time_limit : float, optional
        Seconds.
    turn : int
        Tries per actor before the next actor's turn.
    seed : int
        Seed of the move choices.
    progress, cancel : callable, optional
        See :mod:`core.progress`; cancelling raises :class:`~core.errors.Cancelled`,
        whose ``partial`` attribute is then the :class:`OptimizeResult` reached
        so far (``stopped == "cancelled"``; the model holds its sequences).
    on_improvement : callable, optional
        ``on_improvement(actor, sequence, total)`` after every accepted change
        (for live previews).
    stages : list of array_like, optional
        Actor groups optimized one after the other before all actors together
        (see :func:`formation_stages`). While a group is optimized the later
        groups are held out of its score: a leader judged against a follower
        that has not caught up yet would rather stand than walk away from it.
        The total may rise in those stages; it only falls in the last, joint one.
    stage_width : int
        When a later stage starts, each of its actors is also beam-searched
        with this width against the settled ones (a follower's target is known
        once its leader is, and beam search follows a known track well); the
        cheaper of that and its current sequence is kept. 0 turns it off.

    Returns
    -------
    OptimizeResult
    """
    rng = np.random.default_rng(seed)
    n_act = model.n_actors
    seqs = [np.asarray(s, np.int64).copy() for s in initial]
    for a, s in enumerate(seqs):
        model.set_sequence(a, s)
    groups = [np.asarray(g, np.int64) for g in (stages or [])]
    groups = groups + [np.arange(n_act)] if len(groups) > 1 else [np.arange(n_act)]
    climb = Replacement(model, paths, seqs, rng, patience, max_iterations, turn, progress, cancel, on_improvement)
    climb.stages = len(groups)
    t0 = climb.t0
    stopped = "patience"
    try:
        for si, group in enumerate(groups):
            joint = si == len(groups) - 1
            later = np.ones(n_act, bool)
            for g in groups[:si + 1]:
                later[g] = False
            model.active[:] = ~later
            climb.stage = si
            limit = time_limit
            if time_limit is not None and not joint:
                # An earlier stage gets its share of the time left, not all of it: the
                # followers' stages (and the joint one) would never start.
                now = time.monotonic() - t0
                limit = now + max(time_limit - now, 0.0) / (len(groups) - si)
            if 0 < si < len(groups) - 1 and stage_width:
                _restart_stage(model, seqs, group, stage_width, seed, cancel,
                               None if limit is None else t0 + limit)
            stopped = climb.climb(group, joint, limit)
            if stopped == "time" and not joint and time.monotonic() - t0 < time_limit:
                continue  # the stage's share is spent, not the run's
            if stopped != "patience":
                break
    except Cancelled as err:
        # Cancels come only between changes, so seqs and the model agree: a caller
        # that keeps the best so far (core.search.solve's keep_best_on_cancel) can use them.
        err.partial = climb.result("cancelled")
        raise
    result = climb.result(stopped)
    report(progress, 1.0, f"done: {result.iterations} tries, cost {result.total:.4g}")
    return result


class Replacement:
    """Hill climbing by repeated subsequence replacement (Section 4.2), one try at a time.

    Holds what a run needs between tries: every actor's sequence and current
    cost, its failed tries in a row, the tries made and changes kept, and the
    cost history. :meth:`climb` runs one stage (a group of actors in turns of
    ``turn`` tries until each has failed ``patience`` tries in a row);
    :meth:`step` is one try of one actor.

    Parameters
    ----------
    model : core.costs.model.CostModel
        Holding ``seqs``.
    paths : ApproxPaths
    seqs : list of ndarray
        Current sequence per actor, changed in place.
    rng : numpy.random.Generator
    patience, max_iterations, turn, progress, cancel, on_improvement
        As for :func:`optimize`.
    """

    def __init__(self, model, paths, seqs, rng, patience=3000, max_iterations=None, turn=100, progress=None,
                 cancel=None, on_improvement=None):
        self.model, self.paths, self.seqs, self.rng = model, paths, seqs, rng
        self.patience, self.max_iterations, self.turn = patience, max_iterations, turn
        self.progress, self.cancel, self.on_improvement = progress, cancel, on_improvement
        self.t0 = time.monotonic()
        n_act = model.n_actors
        self.coupled = [np.array([b for b in range(n_act) if b != a and _coupled(model, a, b)], np.int64)
                        for a in range(n_act)]
        self.copies = copy_followers(model)
        # follower -> line on its offset copy missing the formation's tolerance (OptimizeResult.formation)
        self.formation = {}
        self.history = [(0.0, 0, model.total())]
        self.iterations = self.accepted = 0
        self.stage, self.stages = 0, 1
        self._last_report = self._frac = 0.0
        # the stage being climbed (see climb)
        self.group, self.joint, self.time_limit = np.arange(n_act), True, None
        self.current = np.zeros(n_act)
        self.fails = np.zeros(n_act, np.int64)
        self.stale = np.zeros(n_act, bool)
        self.total = None

    def result(self, stopped):
        """The :class:`OptimizeResult` of the run so far, every actor counted again."""
        model = self.model
        model.active[:] = True
        total = model.total()
        elapsed = time.monotonic() - self.t0
        self.history.append((elapsed, self.iterations, total))
        return OptimizeResult(list(self.seqs), total, self.history, self.iterations, self.accepted, stopped, elapsed,
                              [self.formation[k] for k in sorted(self.formation)])

    def climb(self, group, joint, time_limit=None):
        """Hill-climb the actors of ``group`` in turns until each fails ``patience`` tries in a row.

        Returns why it stopped: ``"patience"``, ``"time"`` or ``"iterations"``.
        """
        model, patience = self.model, self.patience
        self.group, self.joint, self.time_limit = group, joint, time_limit
        n_act = model.n_actors
        self.current = np.zeros(n_act)
        for a in group:
            self.current[a] = model.actor_cost(a)
        # Outside the joint stage an actor's score leaves out the held-out actors, so
        # its change does not tell the total's: that is recomputed instead.
        self.total = model.total() if joint else None
        self.fails = np.full(n_act, patience, np.int64)
        self.fails[group] = 0
        self.stale = np.zeros(n_act, bool)
        a = int(group[0])
        while True:
            active = np.nonzero(self.fails < patience)[0]
            if active.size == 0:
                return "patience"
            a = int(active[np.searchsorted(active, a) % active.size])
            if self.stale[a]:
                self.current[a] = model.actor_cost(a)
                self.stale[a] = False
            self._try_leader_copies(a)
            reuse = model.reusable(a)
            for _ in range(self.turn):
                stopped = self.step(a, reuse)
                if stopped == "converged":
                    break
                if stopped:
                    return stopped
            a += 1

    def _better(self, a, cost):
        return cost < self.current[a] - 1e-9 * max(1.0, abs(self.current[a]))

    def _accept(self, a, new, recount=False):
        """Keep ``new`` as actor ``a``'s sequence; ``recount`` counts the total again instead of by a's change."""
        model = self.model
        self.seqs[a] = new
        model.set_sequence(a, new)
        # Coupled actors' costs change too; the total moves by a's change.
        fresh = model.actor_cost(a)
        if self.joint:
            self.total = model.total() if recount else self.total + fresh - self.current[a]
            shown = self.total
        else:
            shown = model.total()
        self.current[a] = fresh
        self.stale[self.coupled[a]] = True
        self.accepted += 1
        self.history.append((time.monotonic() - self.t0, self.iterations, float(shown)))
        if self.on_improvement is not None:
            self.on_improvement(a, new, float(shown))

    def _try_leader_copies(self, a):
        """A follower that may copy its leaders tries their current sequences first.

        Each leader's copy comes in two: from :data:`COPY_OFFSET_S` into the
        leader's sequence (out of step), and frame for frame (in step; the only
        one with the follow constraint's ``in_step``). The offset one is tried
        first; the one in step only where the offset one misses the formation's
        tolerance (mean distance to the place, as the constraint's report counts
        it), with a line in :attr:`formation` where the one in step meets it;
        that one then replaces the offset one where it costs less than the
        follower's sequence before either. Each is otherwise kept where it
        lowers the cost.
        """
        model, copies = self.model, self.copies
        if not (copies and a in copies and all(model.active[t.leader] for t in copies[a])):
            return
        m = model.models[a]
        world = model.world
        for t, offset, step in _leader_copies(model, self.seqs, copies[a]):
            tol = t.spec.tolerance
            before = self.current[a]
            if offset is not None:
                mean_off = _formation_mean(t, self._batch(m, offset), world)
                self._try_copy(a, m, offset)
                if mean_off <= tol or step is None:
                    self.formation.pop(a, None)
                    continue
            if step is None:
                continue
            bar = None
            if offset is not None:
                mean_step = _formation_mean(t, self._batch(m, step), world)
                if mean_step <= tol:
                    # The copy that meets the formation replaces the one that does not, even where
                    # the twins it plays cost more than that one; not where it would raise the cost
                    # above what the follower had before either (the total never rises).
                    bar = before if np.array_equal(self.seqs[a], offset) else None
                    self.formation[a] = (
                        f"{m.spec.name}: a copy of {model.models[t.leader].spec.name}'s sprites from "
                        f"{COPY_OFFSET_S:g} s in misses the formation's tolerance {tol:g} m (mean {mean_off:.3g} m); "
                        f"tried it in step, which meets it (mean {mean_step:.3g} m)")
            self._try_copy(a, m, step, bar)

    @staticmethod
    def _batch(m, seq):
        return Batch(m, seq[None, :], np.array([len(seq)]))

    def _try_copy(self, a, m, cand, bar=None):
        """Keep ``cand`` as ``a``'s sequence where it lowers the cost (below ``bar`` where given)."""
        if len(cand) == len(self.seqs[a]) and np.array_equal(cand, self.seqs[a]):
            return
        self.iterations += 1
        cost = float(self.model.actor_costs(a, self._batch(m, cand))[0])
        if (cost < bar - 1e-9 * max(1.0, abs(bar))) if bar is not None else self._better(a, cost):
            self._accept(a, cand, recount=True)
            self.fails[a] = 0

    def _pick(self, a, m, n, reuse):
        """``(kind, k, l, grow, search, starts, ends)``: the move of this try, with its siblings."""
        rng, fails = self.rng, self.fails
        allow_start, allow_end = m.spec.start_sprite is None, m.spec.end_sprite is None
        free = "end" if m.spec.fixed == "start" else "start"
        kind, k, l = pick_move(rng, n, allow_start, allow_end, free)
        grow = 0
        search = False
        if n < m.spec.max_length and fails[a] >= _GROW_AFTER and (allow_end if free == "end" else allow_start):
            # Replace a piece of the free end and grow: by the cheapest continuation (natural
            # runs), or, for a fixed start, by a search under the real cost (grow_search).
            r = rng.random()
            search = free == "end" and reuse and r < _SEARCH_SHARE
            if search or r < _GROW_SHARE:
                gap = min(piece_length(rng, n), n - 1)
                grow = max(1, min(piece_length(rng, n), m.spec.max_length - n))
                if search:
                    most = max(1, int(round(_SEARCH_SECONDS * m.fps)))
                    gap, grow = min(gap, most), min(grow, most)
                kind, k, l = (free, n - 1 - gap, n - 1) if free == "end" else (free, 0, gap)
                search = search and k > 0
        starts, ends = [k], [l]
        shared = k > 0 if m.spec.fixed == "start" else l > 0
        if kind == "middle" and reuse and shared and not grow:
            # Near a local minimum nearly every try fails, and scoring a batch costs
            # little more than its first row: after a run of failures, middle pieces
            # of more lengths are scored together, from the same k (one shared head,
            # fixed start) or to the same l (one shared tail, fixed end).
            more = min(int(fails[a]) // _SIBLING_AFTER, _SIBLINGS - 1)
            if self.max_iterations is not None:
                more = min(more, self.max_iterations - self.iterations - 1)
            if m.spec.fixed == "start":
                ends = list(dict.fromkeys(ends + [min(k + max(piece_length(rng, n), 1), n - 1) for _ in range(more)]))
            else:
                starts = list(dict.fromkeys(starts + [max(l - max(piece_length(rng, n), 1), 0) for _ in range(more)]))
        return kind, k, l, grow, search, starts, ends

    def step(self, a, reuse=None):
        """One try of actor ``a``: a move, its candidates scored together, the best kept if cheaper.

        Returns None, ``"converged"`` (``a`` has now failed ``patience`` tries in a row), ``"time"``
        or ``"iterations"`` (the run's limits).
        """
        model, paths = self.model, self.paths
        m = model.models[a]
        reuse = model.reusable(a) if reuse is None else reuse
        check_cancel(self.cancel)
        elapsed = time.monotonic() - self.t0
        if self.time_limit is not None and elapsed >= self.time_limit:
            return "time"
        if self.max_iterations is not None and self.iterations >= self.max_iterations:
            return "iterations"
        seq = self.seqs[a]
        n = len(seq)
        kind, k, l, grow, search, starts, ends = self._pick(a, m, n, reuse)
        tries = len(starts) + len(ends) - 1
        self.iterations += tries
        if search:
            cand = grow_search(model, a, seq, k, n - 1 - k + grow, _SEARCH_WIDTH,
                               None if self.time_limit is None else self.t0 + self.time_limit, self.cancel)
        elif len(ends) > 1:
            cand = siblings(model, paths, a, seq, k, ends)
        elif len(starts) > 1:
            cand = stack_pieces([candidates(model, paths, a, seq, "middle", s, l) for s in starts], 0)
        else:
            cand = candidates(model, paths, a, seq, kind, k, l, drop_head=reuse, grow=grow)
        improved = False
        if cand is not None:
            full, lengths, head = cand
            batch = part_batch(model, a, seq, kind, k, l, full, lengths, head) if reuse else None
            if batch is None:
                batch = Batch(m, full, lengths)
            costs = model.actor_costs(a, batch)
            best = int(np.argmin(costs))
            if self._better(a, costs[best]):
                self._accept(a, np.concatenate([seq[:head], full[best, :lengths[best]]]))
                improved = True
        self.fails[a] = 0 if improved else self.fails[a] + tries
        if self.fails[a] >= self.patience:
            return "converged"
        self._report(elapsed)
        return None

    def _report(self, elapsed):
        if self.progress is None or elapsed - self._last_report <= 0.25:
            return
        self._last_report = elapsed
        # Stages share the bar; the clock and the budget are the whole run's.
        done = self.stage + float(np.mean(np.minimum(self.fails[self.group], self.patience))) / self.patience
        # An improvement resets the failed tries, but the bar never goes back.
        frac = max(done / self.stages, elapsed / self.time_limit if self.time_limit else 0.0,
                   self.iterations / self.max_iterations if self.max_iterations else 0.0, self._frac)
        self._frac = frac
        shown = self.total if self.joint else self.history[-1][2]
        report(self.progress, frac, f"iteration {self.iterations}, cost {shown:.4g}")


def copy_followers(model):
    """Follow terms whose follower can copy its leader's sprites: ``{follower: [term, ...]}``.

    A follower held at a fixed world offset from a leader of the same library
    (fixed at the same end) keeps the formation frame for frame by playing the
    leader's own sequence, wherever the leader goes.
    """
    out = {}
    for t in model.terms:
        if t.kind != "location" or getattr(t, "leader", None) is None or t.spec.offset_frame != "world":
            continue
        m, lead = model.models[t.follower], model.models[t.leader]
        if lead.spec.library == m.spec.library and lead.spec.fixed == m.spec.fixed and \
                m.spec.start_sprite is None and m.spec.end_sprite is None:
            out.setdefault(t.follower, []).append(t)
    return out


def _leader_copies(model, seqs, terms):
    """The leaders' current sequences cut to the follower's lengths, as candidates for it.

    Returns
    -------
    list of (term, offset, step)
        Per follow term: the copy from :data:`COPY_OFFSET_S` into the
        leader's sequence (None with ``in_step``, or where too short) and the
        copy frame for frame (None where too short). A fixed-start follower's
        offset copy goes on with the footage after the leader's last sprite
        (natural successors, as far as they go) to the leader's length; a
        fixed-end follower's ends that far before the leader's end instead.
    """
    out = []
    for t in terms:
        m = model.models[t.follower]
        lead = np.asarray(seqs[t.leader], np.int64)
        lo, hi = m.spec.min_length, m.spec.max_length
        shift = 0 if t.spec.in_step else twin_window(m.fps) + 1
        if m.spec.fixed == "start":
            step, offset = lead[:hi], _carry_on(m, lead[shift:shift + hi], min(hi, len(lead)))
        else:
            step, offset = lead[-hi:], lead[max(len(lead) - shift - hi, 0):len(lead) - shift]
        out.append((t, offset.copy() if shift and len(offset) >= lo else None,
                    step.copy() if len(step) >= lo else None))
    return out


def _carry_on(m, seq, n):
    """``seq`` continued by the natural successors of its last sprite up to ``n`` steps (as far as they go)."""
    succ = m.library.successor
    out = list(seq)
    while out and len(out) < n and succ[out[-1]] >= 0:
        out.append(int(succ[out[-1]]))
    return np.asarray(out, np.int64)


def _formation_mean(term, batch, world):
    """Mean distance of the follower's single-row ``batch`` to its place, as the follow term's report counts it."""
    # The term's own distances (window, or the follower's steps, and the frames after its end).
    _, d2, w = term._distances(term.follower, batch, world)
    d = np.sqrt(d2[0][w[0]])
    after = term._after_end(term.follower, batch, world)
    if after is not None:
        d = np.concatenate([d, np.sqrt(after[0][0][after[1][0]])])
    return float(d.mean()) if d.size else 0.0


def _restart_stage(model, seqs, group, width, seed, cancel, deadline):
    """Beam-search each actor of ``group`` against the current others; keep it where cheaper."""
    rng = np.random.default_rng(seed)
    for a in group:
        a = int(a)
        seq, cost = beam_search(model, a, width, rng, deadline, cancel, patience=patience_for(model.models[a].fps))
        if seq is not None and cost < model.actor_cost(a):
            seqs[a] = seq
            model.set_sequence(a, seq)


def _coupled(model, a, b):
    return any(b in t.actors for t in model.terms_of[a])
