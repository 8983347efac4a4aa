"""Starts that reach the end of a path: a beam over sprite and place, binned along the path (issue 13).

A plain beam search keeps its best few sequences by cost. On a path that the
footage follows only by joining short runs, the best few all crowd into one
stretch and stall together there: the sequences that would get past it cost
more at that step and are dropped. This search keeps, at every step, the best
``width`` sequences in every stretch of the path (bins one tolerance long),
ranked on their cost so far less a frame at the tolerance for every tolerance
of the way they are on (so that a sprite standing still at the start does not
crowd out the walkers there), so slow and fast, close and loose walks all stay
in play; and it merges sequences that stand in the same small cell with the
same sprite (they would go on alike), keeping the cheaper.

Its step cost is the path term's own (squared distance to the segment being
walked, and the angle between sprite and segment) plus the smoothness term's
(the transition costs, and its charges for a jump close to the last one and
for a moving sprite repeated), all added step by step, so a step costs work
in the number of states rather than in the length of the sequences. The
search stops when every sequence still walking costs more than the cheapest
few that reached the path's end; those are then judged on the model's full
cost.
"""

import numpy as np

from ..costs.state import Batch
from ..progress import check_cancel, report

__all__ = ["reach_search", "path_term"]

#: sequences that reach the end, judged on the full cost at the end
_FINALISTS = 64
#: merge cells and path bins, in path tolerances
_CELL, _BIN = 0.2, 1.0


def path_term(model, a):
    """The path term of actor ``a`` that a reach search can walk, or None.

    It must be the actor's only path, over the whole sequence, with the
    sequence's start fixed.
    """
    terms = [t for t in model.terms if t.kind == "path" and t.actors == (a,)]
    if len(terms) != 1 or terms[0].spec.window is not None or model.models[a].spec.fixed != "start":
        return None
    return terms[0]


def reach_search(model, a, width=400, cancel=None, progress=None, return_cost=False):
    """A sequence for actor ``a`` that walks its path to the end, or None.

    Parameters
    ----------
    model : core.costs.model.CostModel
    a : int
        Actor index (with a path, see :func:`path_term`).
    width : int
        Sequences kept per path bin and step.
    cancel : callable, optional
    progress : callable, optional
        ``progress(fraction, message)``, every step: the fraction of
        ``max_length`` searched.
    return_cost : bool
        Also return the search's own cost of the sequence.

    Returns
    -------
    seq : ndarray or None
        The cheapest, on the model's full cost, of the sequences that reached
        the end; None when none did.
    cost : float
        Only with ``return_cost``: the search's own cost of ``seq``, added step
        by step (smoothness with its jump charges, the path's distance and
        angle; not the path's remaining length, nor other terms).
    """
    term = path_term(model, a)
    if term is None:
        return (None, np.inf) if return_cost else None
    m = model.models[a]
    spec, ps = m.spec, term.spec
    # Every actor has one; its jump charges are added step by step below.
    smooth = next(t for t in model.terms if t.kind == "smoothness" and t.actors == (a,))
    tol = float(ps.tolerance)  # the spec makes it positive (default 0.1 m)
    csr = m.graph.csr
    disp = m.displacement
    line = term.line
    if spec.start_sprite is not None:
        S = np.array([spec.start_sprite], np.int64)
    else:
        S = np.arange(m.count, dtype=np.int64)
    P = np.tile(np.asarray(spec.position, np.float64), (len(S), 1))
    seg = np.zeros(len(S), np.int64)
    cost = np.zeros(len(S))
    since = np.full(len(S), smooth.horizon + 1, np.int64)  # transitions since the last jump, capped
    steps = []                       # per step: (parent index, sprite) of the kept states
    reached = []                     # (step, state index, cost so far)
    # Step costs are never negative: a sequence that costs more than the cheapest
    # _FINALISTS that reached the end can never be one of them, and is dropped.
    bound = np.inf
    for n in range(spec.max_length):
        check_cancel(cancel)
        report(progress, n / spec.max_length,
               f"walking {spec.name!r}'s path: frame {n} of at most {spec.max_length}, "
               f"{len(reached)} walks at its end")
        # The frame this state plays: its distance and angle at P, on its segment (the path term's rule).
        seg, step, arc = term.step_costs(P, seg, S)
        cost = cost + step
        if n + 1 >= spec.min_length:
            done = np.flatnonzero(arc >= line.total - tol)
            done = done[np.argsort(cost[done], kind="stable")[:_FINALISTS]]
            if done.size:
                reached.extend((n, int(k), float(cost[k])) for k in done)
                reached.sort(key=lambda r: (r[2], r[0], r[1]))
                del reached[_FINALISTS:]
                if len(reached) == _FINALISTS:
                    bound = reached[-1][2]
        if n + 1 == spec.max_length:
            break
        # Every successor of every state: the next sprite, moved by this one's displacement.
        cnt = np.diff(csr.indptr)[S]
        par = np.repeat(np.arange(len(S)), cnt)
        e = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt) + np.repeat(csr.indptr[S], cnt)
        ns = csr.indices[e].astype(np.int64)
        # The smoothness term's own charge for jumps close to the last one and for moving repeats.
        charge, nsince = smooth.step_charges(S[par], ns, since[par])
        nc = cost[par] + spec.smoothness * (csr.data[e] + charge)
        live = nc < bound
        if not live.any():
            break
        par, e, ns, nc, nsince = par[live], e[live], ns[live], nc[live], nsince[live]
        np_ = (P + disp[S])[par]
        nseg_ = seg[par]
        # Binned where the step takes it: the arc on, along the segment walked.
        narc = (arc + line.along(disp[S], seg))[par]
        cand = _keep(ns, np_, nc, narc, tol, ps.distance_strength, width)
        steps.append((par[cand], S))
        S, P, seg, cost, since = ns[cand], np_[cand], nseg_[cand], nc[cand], nsince[cand]
        if len(S) == 0:
            break
    if not reached:
        return (None, np.inf) if return_cost else None
    seqs, lengths = _backtrack(steps, S, reached)
    full = model.actor_costs(a, Batch(m, seqs, lengths))
    i = int(np.argmin(full))
    seq = seqs[i, :lengths[i]].copy()
    return (seq, reached[i][2]) if return_cost else seq


def _keep(sprites, p, cost, arc, tol, distance_strength, width):
    """Indices of the states kept for the next step: one per (sprite, cell), the best ``width`` per path bin."""
    # Merge: one state per (sprite, cell), the cheaper.
    q = np.floor(p / (_CELL * tol)).astype(np.int64)
    key = np.stack([sprites, q[:, 0], q[:, 1]], 1)
    order = np.lexsort((cost, key[:, 2], key[:, 1], key[:, 0]))
    ks = key[order]
    first = np.ones(len(order), bool)
    first[1:] = np.any(ks[1:] != ks[:-1], axis=1)
    cand = order[first]
    # Keep the best `width` per bin along the path.
    b = np.floor(arc[cand] / (_BIN * tol)).astype(np.int64)
    # Within a bin the one further on ranks as if a frame at the tolerance bought each
    # tolerance of the way: a sprite standing at the start does not crowd out the walkers.
    o2 = np.lexsort((cost[cand] - distance_strength * tol * arc[cand], b))
    bs = b[o2]
    starts = np.r_[0, np.flatnonzero(bs[1:] != bs[:-1]) + 1]
    rank = np.arange(len(bs)) - np.repeat(starts, np.diff(np.r_[starts, len(bs)]))
    return cand[o2[rank < width]]


def _backtrack(steps, last, finals):
    """The sequences (padded rows, lengths) of the states ``finals`` = ``(step, state, cost)``.

    ``steps[u]`` holds, for step ``u``, the parent of each state kept for step
    ``u + 1`` and the sprites of step ``u``'s states; ``last`` the sprites of
    the final step's states.
    """
    seqs = np.full((len(finals), max(r[0] for r in finals) + 1), -1, np.int64)
    lengths = np.array([r[0] + 1 for r in finals], np.int64)
    for row, (t, k, _) in enumerate(finals):
        seqs[row, t] = last[k] if t == len(steps) else steps[t][1][k]
        for u in range(t, 0, -1):
            k = steps[u - 1][0][k]
            seqs[row, u - 1] = steps[u - 1][1][k]
    return seqs, lengths
