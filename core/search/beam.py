"""Beam search (Section 4.1): the baseline and an initializer for the optimizer.

Keeps the ``width`` cheapest partial sequences, extends each by every
transition out of its last sprite (or, for an actor with a fixed end, into
its first sprite, growing backwards from the end), and keeps the ``width``
cheapest again. Partial sequences are scored on the steps played so far only
(windows not yet reached cost nothing, and the path's last-frame penalty is
the path still left at the last step played): the limited look-ahead that
Section 4.1 describes. The best complete sequence (length within the actor's bounds)
seen at any step, scored with the full cost, is the result.

Several actors are searched one after another, each against the ones already
found; actors not yet searched are absent.
"""

import time

import numpy as np

from ..costs.levers import lever
from ..costs.state import Batch
from ..errors import VideoSpritesError
from ..io.library import predecessors
from ..progress import check_cancel, report

__all__ = ["beam_search", "beam_search_all", "patience_for", "extend_beams", "too_short_message"]


def patience_for(fps, seconds=2.0):
    """Steps past the best complete sequence after which a starting beam search stops:
    ``seconds`` of frames, at least 30."""
    return max(30, int(round(seconds * fps)))


def extend_beams(csr, beams, at_end):
    """Every row of ``beams`` (B, L) continued by each transition out of its last sprite
    (``at_end``) or into its first: (sum of the out-degrees, L + 1)."""
    ends = beams[:, -1] if at_end else beams[:, 0]
    starts, stops = csr.indptr[ends], csr.indptr[ends + 1]
    counts = stops - starts
    rep = np.repeat(np.arange(len(beams)), counts)
    offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    nxt = csr.indices[np.repeat(starts, counts) + offs].astype(np.int64)
    if at_end:
        return np.concatenate([beams[rep], nxt[:, None]], axis=1)
    return np.concatenate([nxt[:, None], beams[rep]], axis=1)


def beam_search(model, a, width=32, rng=None, deadline=None, cancel=None, patience=None, stats=None):
    """Beam search for actor ``a``, the other active actors held fixed.

    Parameters
    ----------
    model : core.costs.model.CostModel
    a : int
        Actor index.
    width : int
        Beam width.
    rng : numpy.random.Generator, optional
        Breaks ties among equally good starting sprites.
    deadline : float, optional
        ``time.monotonic()`` value at which to stop; the best complete sequence so
        far is returned (``None`` if there is none yet).
    cancel : callable, optional
    patience : int, optional
        Stop once this many steps past ``min_length`` have not improved the best
        complete sequence (for initialization: a search up to a long
        ``max_length`` costs time quadratic in it, and once a path is walked the
        longer sequences only get worse).
    stats : dict, optional
        Filled with ``"longest"``: the most frames a kept sequence reached
        (what a message says when none reaches ``min_length``).

    Returns
    -------
    seq : ndarray or None
    cost : float
        Its cost (the part that depends on actor ``a``).
    """
    if width < 1:
        raise VideoSpritesError(f"beam width must be at least 1, got {width}")
    rng = np.random.default_rng(0) if rng is None else rng
    m = model.models[a]
    spec = m.spec
    forward = spec.fixed == "start"
    csr = m.graph.csr if forward else m.graph.csr.T.tocsr()
    pinned = spec.start_sprite if forward else spec.end_sprite
    if pinned is not None:
        beams = np.array([[pinned]], np.int64)
    else:
        # Rank starting sprites by a short natural continuation: a single sprite says
        # little (a still one always looks best), a few steps of its run say where it goes.
        k = int(min(15, spec.min_length))
        nxt = np.asarray(m.library.successor if forward else predecessors(m.library.successor), np.int64)
        chain = [np.arange(m.count, dtype=np.int64)]
        for _ in range(k - 1):
            step = nxt[chain[-1]]
            chain.append(np.where(step >= 0, step, chain[-1]))
        rows = np.stack(chain if forward else chain[::-1], axis=1)
        b = Batch(m, rows, np.full(m.count, k, np.int64))
        b.partial = True
        cost = model.actor_costs(a, b)
        order = np.lexsort((rng.random(m.count), cost))
        beams = np.arange(m.count, dtype=np.int64)[order[:width], None]
    best, best_cost, best_n = None, np.inf, 0
    lo, hi = spec.min_length, spec.max_length
    longest = 1
    for n in range(2, hi + 1):
        check_cancel(cancel)
        if deadline is not None and time.monotonic() >= deadline:
            break
        if patience is not None and best is not None and n - max(best_n, lo) > patience:
            break
        cand = extend_beams(csr, beams, forward)
        if len(cand) == 0:
            break
        longest = n
        lengths = np.full(len(cand), n, np.int64)
        b = Batch(m, cand, lengths)
        b.partial = True
        cost = model.actor_costs(a, b)
        order = np.argsort(cost, kind="stable")
        if n >= lo:
            top = cand[order[:width]]
            fb = Batch(m, top, np.full(len(top), n, np.int64))
            full = model.actor_costs(a, fb)
            i = int(np.argmin(full))
            if full[i] < best_cost:
                best, best_cost, best_n = top[i].copy(), float(full[i]), n
        # Keep beams that can go on, one per end sprite, so they do not all run into one dead end.
        ends = cand[order, -1 if forward else 0]
        alive = np.diff(csr.indptr)[ends] > 0
        _, first = np.unique(ends, return_index=True)
        uniq = np.zeros(len(order), bool)
        uniq[first] = True
        keep = order[alive & uniq][:width]
        if keep.size == 0:
            break
        beams = cand[keep]
    if stats is not None:
        stats["longest"] = longest
    return best, best_cost


def too_short_message(model, a, longest):
    """Why no sequence of actor ``a`` reaches its ``min_length``, and what to shorten or relax.

    Parameters
    ----------
    model : core.costs.model.CostModel
    a : int
    longest : int
        The most frames the search's sequences reached before every one ran
        into a sprite with no transition on.
    """
    spec = model.models[a].spec
    if longest >= spec.min_length:  # walks that long exist, but each costs without bound
        return (f"actor {spec.name!r}: beam search found no sequence of {spec.min_length} frames or more "
                f"at a finite cost; shorten {lever('min_length')} (now {spec.min_length}) or relax the actor's "
                "constraints")
    # The length a sequence must reach: the actor's min_length, or its length when none is given.
    sets = lever("length") if spec.min_length == spec.length else lever("min_length")
    shorten = [f"shorten {sets} to {longest} frames or fewer (now {spec.min_length})"]
    pinned = spec.start_sprite if spec.fixed == "start" else spec.end_sprite
    if pinned is not None:
        key = "start_sprite" if spec.fixed == "start" else "end_sprite"
        shorten.append(f"free {lever(key)} (sprite {pinned}, where every walk begins)")
    shorten.append(f"give the library more ways on: {lever('transitions')}")
    return (f"actor {spec.name!r}: beam search found no sequence of {spec.min_length} frames or more: the "
            f"longest walk it found through its library's transitions has {longest} frames; " + "; or ".join(shorten))


def beam_search_all(model, width=32, seed=0, time_limit=None, progress=None, cancel=None, patience=None,
                    order=None):
    """Beam search for every actor in turn; with ``time_limit``, widen while time remains.

    Actors are searched in ``order`` (default: as listed), each against the ones
    before it: leaders before their followers (see
    :func:`core.search.replacement.formation_stages`).

    With a time limit the search is repeated with widths ``width``, ``2 width``,
    ``4 width`` ... and the best total is kept, so that it can be compared with
    the replacement optimizer at equal time. ``patience`` is passed to
    :func:`beam_search`.

    Returns
    -------
    sequences : list of ndarray
    total : float
    widths : list of int
        The widths that completed.
    """
    t0 = time.monotonic()
    deadline = None if time_limit is None else t0 + time_limit
    best, best_total, widths = None, np.inf, []
    w = int(width)
    while True:
        rng = np.random.default_rng(seed)
        model.active[:] = False
        seqs = [None] * model.n_actors
        ok = True
        for done, a in enumerate(range(model.n_actors) if order is None else order):
            dl = deadline if best is not None else None  # the first round always finishes
            found = {}
            seq, _ = beam_search(model, a, w, rng, dl, cancel, patience, stats=found)
            if seq is None:
                if best is None:
                    raise VideoSpritesError(too_short_message(model, a, found.get("longest", 1)),
                                            actor=model.models[a].spec.name)
                ok = False
                break
            model.set_sequence(a, seq)
            seqs[a] = seq
            report(progress, (time.monotonic() - t0) / time_limit if time_limit else (done + 1) / model.n_actors,
                   f"beam search width {w}, actor {done + 1}/{model.n_actors}")
        if ok:
            total = model.total()
            widths.append(w)
            if total < best_total:
                best, best_total = seqs, total
        if deadline is None or not ok or time.monotonic() >= deadline:
            break
        w *= 2
    for a, s in enumerate(best):
        model.set_sequence(a, s)
    return best, float(best_total), widths
