"""The moves of repeated subsequence replacement (Section 4.2), and the rows they make.

Given two steps ``k <= l`` of an actor's sequence, a move replaces

- a middle piece ``s_k..s_l`` by ``S*(s_k -> t) S*(t -> s_l)`` for every
  ``t`` in ``F(s_k) & B(s_l)``,
- the start ``s_1..s_l`` by ``S*(t -> s_l)`` for every ``t`` in ``B(s_l)``,
- the end ``s_k..s_n`` by ``S*(s_k -> t)`` for every ``t`` in ``F(s_k)``.

:func:`candidates` builds every such row at once (padded, cut to the actor's
``max_length`` and extended to its ``min_length`` at the free end with the
cheapest continuation); :func:`part_batch` turns them into a batch of changed
parts that the cost model scores on the changed frames only;
:func:`grow_search` grows the free end under the real cost. The paths come
from :class:`ApproxPaths` (``C^`` of eq. 5, with the extra terms it takes).
"""

import time

import numpy as np

from ..costs.levers import lever
from ..costs.state import Batch
from ..errors import VideoSpritesError
from ..progress import check_cancel
from .beam import extend_beams
from .shortest_paths import PathSets

__all__ = ["ApproxPaths", "random_sequence", "assemble_rows", "fit_lengths", "candidates", "part_batch",
           "grow_search", "pick_move", "piece_length", "siblings", "stack_pieces"]


class ApproxPaths:
    """``F``/``B``/``S*`` under the approximating cost of each actor and move.

    Parameters
    ----------
    model : core.costs.model.CostModel
    plain : dict of int to PathSets
        Path sets under the plain smoothness cost, per library index (from
        :func:`core.search.shortest_paths.load_or_compute_paths`).
    n_nearest : int
        ``N`` for the lazily built variants.
    seed : int
    """

    def __init__(self, model, plain, n_nearest, seed=0):
        self.model = model
        self.plain = plain
        self.n_nearest = int(n_nearest)
        self.seed = seed
        self._variants = {}
        self._frame_terms = [model.frame_terms(a) for a in range(model.n_actors)]
        self._speed = [[t for t in model.terms_of[a] if t.kind == "speed" and t.actors[0] == a]
                       for a in range(model.n_actors)]
        self._next = {}

    def for_frames(self, a, frames):
        """The path sets for a move of actor ``a`` that replaces the steps at output ``frames``."""
        terms = list(self._speed[a])
        for t in self._frame_terms[a]:
            w0, w1 = t.window
            if np.mean((frames >= w0) & (frames < w1)) > 0.5:
                terms.append(t)
        lib = self.model.models[a].spec.library
        if not terms:
            return self.plain[lib]
        key = (lib, tuple(id(t) for t in terms))
        ps = self._variants.get(key)
        if ps is None:
            pen = sum(t.node_penalty(self.model.models[a]) for t in terms)
            graph = self.model.models[a].graph.with_node_penalty(pen)
            ps = PathSets(graph, self.n_nearest, seed=self.seed)
            self._variants[key] = ps
        return ps

    def continuation(self, a):
        """Per sprite, the cheapest next and previous sprite (natural ones first), ``-1`` if none."""
        lib = self.model.models[a].spec.library
        if lib not in self._next:
            m = self.model.models[a]
            self._next[lib] = (_cheapest(m.graph.csr, np.asarray(m.library.successor)),
                               _cheapest(m.graph.csr.T.tocsr(), _inverse(np.asarray(m.library.successor))))
        return self._next[lib]


def _inverse(succ):
    pred = np.full(len(succ), -1, np.int64)
    has = succ >= 0
    pred[succ[has]] = np.nonzero(has)[0]
    return pred


def _cheapest(csr, natural):
    """Natural neighbour if any, else the cheapest edge of each row, else -1."""
    m = csr.shape[0]
    out = np.asarray(natural, np.int64).copy()
    rows = np.repeat(np.arange(m), np.diff(csr.indptr))
    if len(rows):
        order = np.lexsort((csr.data, rows))
        first = np.ones(len(order), bool)
        first[1:] = rows[order][1:] != rows[order][:-1]
        best = np.full(m, -1, np.int64)
        best[rows[order][first]] = csr.indices[order][first]
        out = np.where(out >= 0, out, best)
    return out


def assemble_rows(pieces):
    """Concatenate padded pieces row by row.

    Parameters
    ----------
    pieces : list of (ndarray (C, D) or (D,), ndarray (C,) or int)
        Sprite arrays and their lengths; a 1-D array is shared by all rows, whole.

    Returns
    -------
    seqs : ndarray (C, L) int64, padded with -1
    lengths : ndarray (C,) int64
    """
    c = max(np.shape(ln)[0] if np.ndim(ln) else 1 for _, ln in pieces)
    lens = [np.broadcast_to(np.asarray(ln, np.int64), (c,)) for _, ln in pieces]
    total = np.sum(lens, axis=0)
    out = np.full((c, max(int(total.max()), 1)), -1, np.int64)
    offset = np.zeros(c, np.int64)
    ridx = np.arange(c)[:, None]
    for (arr, _), ln in zip(pieces, lens):
        arr = np.asarray(arr, np.int64)
        if arr.ndim == 1:
            # A piece shared by all rows has one length: no per-row mask needed.
            if len(arr):
                out[ridx, offset[:, None] + np.arange(len(arr))[None, :]] = arr[None, :]
        elif arr.shape[1]:
            rows, cols = np.nonzero(np.arange(arr.shape[1])[None, :] < ln[:, None])
            out[rows, offset[rows] + cols] = arr[rows, cols]
        offset += ln
    return out, total


def fit_lengths(seqs, lengths, lo, hi, fixed, nxt, prv):
    """Cut or extend rows to lengths in ``[lo, hi]`` at the free end.

    Extension follows ``nxt`` (fixed start) or ``prv`` (fixed end); rows that hit
    a dead end come back with length 0.
    """
    seqs = np.asarray(seqs, np.int64)
    lengths = np.asarray(lengths, np.int64)
    c = len(lengths)
    target = np.clip(lengths, lo, hi)
    out = np.full((c, int(max(target.max(), 1))), -1, np.int64)
    if fixed == "start":
        keep = np.minimum(lengths, target)
        cols = np.arange(out.shape[1])
        src = np.take_along_axis(seqs, np.minimum(cols[None, :], seqs.shape[1] - 1).repeat(c, 0), axis=1)
        out = np.where(cols[None, :] < keep[:, None], src, -1)
        more = int((target - keep).max())
        if more <= 0:
            return out, target
        # Each row's extension follows nxt from its last sprite; -1 (a dead end) stays -1.
        step = np.append(np.asarray(nxt, np.int64), -1)
        cur = out[np.arange(c), np.maximum(keep - 1, 0)]
        ext = np.empty((c, more), np.int64)
        for j in range(more):
            cur = step[cur]
            ext[:, j] = cur
        at = cols[None, :] - keep[:, None]
        grow = (at >= 0) & (cols[None, :] < target[:, None])
        vals = np.take_along_axis(ext, np.clip(at, 0, more - 1), axis=1)
        out = np.where(grow, vals, out)
        ok = ~(grow & (vals < 0)).any(axis=1)
        return out, np.where(ok, target, 0)
    # Fixed end: work on reversed rows so that the free end is the row's end.
    rev = _reverse_rows(seqs, lengths)
    r, n = fit_lengths(rev, lengths, lo, hi, "start", prv, nxt)
    return _reverse_rows(r, n), n


def _reverse_rows(seqs, lengths):
    cols = np.arange(seqs.shape[1])[None, :]
    idx = np.clip(lengths[:, None] - 1 - cols, 0, None)
    return np.where(cols < lengths[:, None], np.take_along_axis(seqs, idx, axis=1), -1)


def random_sequence(model_actor, length, rng, nxt=None, stay=0.9):
    """A random walk through the transition graph: natural successors with
    probability ``stay``, otherwise a random transition."""
    spec = model_actor.spec
    csr = model_actor.graph.csr
    succ = np.asarray(model_actor.library.successor)
    if spec.end_sprite is not None:
        csr = csr.T.tocsr()
        succ = _inverse(succ)
    m = model_actor.count
    start = spec.start_sprite if spec.start_sprite is not None else spec.end_sprite
    longest = 0
    for _attempt in range(50):
        cur = int(start) if start is not None else int(rng.integers(m))
        seq = [cur]
        while len(seq) < length:
            s = int(succ[cur])
            lo, hi = csr.indptr[cur], csr.indptr[cur + 1]
            if s >= 0 and (rng.random() < stay or hi == lo):
                cur = s
            elif hi > lo:
                cur = int(csr.indices[rng.integers(lo, hi)])
            else:
                break
            seq.append(cur)
        if len(seq) == length:
            seq = np.asarray(seq, np.int64)
            return seq[::-1].copy() if spec.end_sprite is not None else seq
        longest = max(longest, len(seq))
    raise VideoSpritesError(f"actor {spec.name!r}: no sequence of {length} frames exists in its library "
                            f"(too few transitions: 50 random walks ended within {longest} frames); shorten "
                            f"{lever('length')} to {longest} frames or fewer, or give the library more ways on: "
                            f"{lever('transitions')}", actor=spec.name)


_HASH = np.random.default_rng(12345).integers(1, 2 ** 62, size=1 << 16, dtype=np.int64)


def piece_length(rng, n):
    """A replaced piece's length in steps: log-uniform, mostly short pieces, sometimes long ones."""
    return int(np.exp(rng.uniform(0.0, np.log(max(n, 2)))))


def pick_move(rng, n, allow_start, allow_end, free="end"):
    """Pick a move kind and the steps ``k <= l``."""
    kinds = ["middle"] + (["start"] if allow_start else []) + (["end"] if allow_end else [])
    # Replacing the free end is cheap to score and often pays; the pinned end moves the whole actor.
    weight = {"middle": 0.6, "start": 0.3 if free == "start" else 0.1, "end": 0.3 if free == "end" else 0.1}
    probs = np.array([weight[k] for k in kinds])
    kind = kinds[rng.choice(len(kinds), p=probs / probs.sum())]
    gap = piece_length(rng, n)
    if kind == "middle":
        k = int(rng.integers(0, max(n - 1, 1)))
        l = min(k + max(gap, 1), n - 1)
        return kind, k, l
    if kind == "start":
        return kind, 0, int(min(gap, n - 1))
    return kind, int(max(n - 1 - gap, 0)), n - 1


def candidates(model, paths, a, seq, kind, k, l, drop_head=False, grow=0):
    """Candidate sequences of actor ``a`` for one move, or ``None``.

    Returns ``(rows, lengths, head)``: padded rows, their lengths and the
    number of leading steps of ``seq`` left out of them. ``head`` is 0 unless
    ``drop_head`` is set and the move keeps the start of a fixed-start actor
    (a middle or end move, ``k > 0``): the rows then hold steps ``k`` on, which
    is all that :func:`part_batch` scores. With ``grow`` every row is at
    least ``len(seq) + grow`` steps long (within ``max_length``), extended at
    the free end by the cheapest continuation (natural runs first).
    """
    m = model.models[a]
    n = len(seq)
    frames = np.arange(k, l + 1)
    if m.spec.fixed == "start":
        frames = frames + m.spec.anchor_frame
    else:
        frames = frames + m.spec.anchor_frame - n + 1
    ps = paths.for_frames(a, frames)
    head = k if drop_head and m.spec.fixed == "start" and kind != "start" and k > 0 else 0
    lead = [(seq[:k], k)] if k > head else []
    if kind == "middle":
        ft, _ = ps.forward(seq[k])
        bt, _ = ps.backward(seq[l])
        fv, bv = np.nonzero(ft >= 0)[0], np.nonzero(bt >= 0)[0]
        _, fi, bi = np.intersect1d(ft[fv], bt[bv], assume_unique=True, return_indices=True)
        if fi.size == 0:
            return None
        fp, fl = ps.forward_paths(seq[k], fv[fi])
        bp, bl = ps.backward_paths(seq[l], bv[bi])
        pieces = lead + [(fp, fl), (bp[:, 1:], bl - 1), (seq[l + 1:], n - l - 1)]
    elif kind == "start":
        bt, _ = ps.backward(seq[l])
        bv = np.nonzero(bt >= 0)[0]
        bp, bl = ps.backward_paths(seq[l], bv)
        pieces = [(bp, bl), (seq[l + 1:], n - l - 1)]
    else:
        ft, _ = ps.forward(seq[k])
        fv = np.nonzero(ft >= 0)[0]
        fp, fl = ps.forward_paths(seq[k], fv)
        pieces = lead + [(fp, fl)]
    seqs, lengths = assemble_rows(pieces)
    return _finish(model, paths, a, seqs, lengths, head, min(n + grow, m.spec.max_length) if grow else None)


def grow_search(model, a, seq, k, steps, width=8, deadline=None, cancel=None):
    """A short beam search on from step ``k`` of a fixed-start actor, under the real cost.

    Replaces ``s_k+1..s_n`` by ``steps`` sprites found by extending ``width``
    partial sequences by every transition out of their last sprite and
    keeping the cheapest (one per last sprite), each scored on the real cost
    of the steps played so far plus what is left of its paths: a search along
    the remaining path, which the context-free ``S*`` paths cannot do when the
    footage only follows the path with frequent turns.

    Returns ``(rows, lengths, head)`` as :func:`candidates` with ``drop_head``
    (rows hold steps ``k`` on; ``head == k``), or ``None``, also when it
    reaches ``deadline`` (a ``time.monotonic()`` value) first: the solve's
    time limit holds. ``cancel`` is checked at every step.
    """
    m = model.models[a]
    if m.spec.fixed != "start" or k < 1:
        return None
    steps = int(min(steps, m.spec.max_length - k - 1))
    if steps < 1:
        return None
    cur = model.world.batches[a]
    csr = m.graph.csr
    beams = np.array([[seq[k]]], np.int64)
    alive = np.diff(csr.indptr)
    for _ in range(steps):
        check_cancel(cancel)
        if deadline is not None and time.monotonic() >= deadline:
            return None
        cand = extend_beams(csr, beams, True)
        if len(cand) == 0:
            return None
        b = Batch(m, cand, np.full(len(cand), cand.shape[1], np.int64), anchor=cur.p[0, k],
                  anchor_frame=cur.frames[0, k], shared=k, prev_sprite=int(seq[k - 1]))
        b.partial = True
        order = np.argsort(model.actor_costs(a, b), kind="stable")
        ends = cand[order, -1]
        _, first = np.unique(ends, return_index=True)
        uniq = np.zeros(len(order), bool)
        uniq[first] = True
        keep = order[uniq & (alive[ends] > 0)][:width]
        if keep.size == 0:
            return None
        beams = cand[keep]
    lengths = np.full(len(beams), beams.shape[1], np.int64)
    if k + beams.shape[1] < m.spec.min_length:
        return None
    return beams, lengths, k


def _finish(model, paths, a, seqs, lengths, head, at_least=None):
    """Fit candidate rows to the actor's lengths and drop repeated rows: ``(rows, lengths, head)`` or ``None``.

    ``at_least`` raises the shortest length (a growing move).
    """
    m = model.models[a]
    lo, hi = m.spec.min_length - head, m.spec.max_length - head
    if at_least is not None:
        lo = max(lo, min(int(at_least), m.spec.max_length) - head)
    if lengths.min() < lo or lengths.max() > hi:
        nxt, prv = paths.continuation(a)
        seqs, lengths = fit_lengths(seqs, lengths, lo, hi, m.spec.fixed, nxt, prv)
        ok = lengths > 0
        if not ok.any():
            return None
        seqs, lengths = seqs[ok], lengths[ok]
    seqs, lengths = _unique_rows(seqs, lengths)
    return seqs, lengths, head


def _unique_rows(seqs, lengths):
    # Many t give the same sequence (every t on S*(s_k -> s_l) does): score each once.
    if seqs.shape[1] <= len(_HASH):
        key = np.where(seqs >= 0, seqs + 1, 0) @ _HASH[:seqs.shape[1]] + lengths * 1000003
        _, first = np.unique(key, return_index=True)
        first.sort()
        seqs, lengths = seqs[first], lengths[first]
    return seqs, lengths


def part_batch(model, a, seq, kind, k, l, full, lengths, head=0):
    """The changed parts of candidate rows as a :class:`Batch`, or ``None`` when nothing is shared.

    With a fixed start, middle and end moves keep the head ``s_1..s_{k-1}``;
    with a fixed end, middle and start moves keep the tail ``s_l..s_n``.
    ``full`` and ``lengths`` are :func:`candidates`' rows, without the first
    ``head`` steps when it left them out.
    """
    m = model.models[a]
    cur = model.world.batches[a]
    n = len(seq)
    if m.spec.fixed == "start":
        if kind == "start" or k == 0:
            return None
        part, plen = (full, lengths) if head else (full[:, k:], lengths - k)
        return Batch(m, part, plen, anchor=cur.p[0, k], anchor_frame=cur.frames[0, k], shared=k,
                     prev_sprite=int(seq[k - 1]))
    if kind == "end" or l == 0:
        return None
    s = n - l
    head = lengths - s
    if head.min() < 1:
        return None
    width = int(head.max())
    rows = full[:, :width]
    last = rows[np.arange(len(rows)), head - 1]
    anchor = cur.p[0, l] - m.displacement[last]
    return Batch(m, np.where(np.arange(width)[None, :] < head[:, None], rows, -1), head, anchor=anchor,
                 anchor_frame=cur.frames[0, l] - 1, shared=s, next_sprite=int(seq[l]))


def siblings(model, paths, a, seq, k, ends):
    """Middle-move candidates from step ``k`` of a fixed-start actor to each of ``ends``, without the head.

    The same rows as :func:`candidates` (``drop_head=True``) gives for each end,
    stacked in the order of ``ends`` (a row that two ends both give comes once),
    built together: ``F(s_k)`` and its paths once, one assembly for all.
    Returns ``(rows, lengths, k)`` or ``None``.
    """
    m = model.models[a]
    n = len(seq)
    sets = [paths.for_frames(a, np.arange(k, l + 1) + m.spec.anchor_frame) for l in ends]
    if any(ps is not sets[0] for ps in sets):
        # Some pieces lie mostly under a frame constraint's window and some not: their
        # candidates come from different path sets, so they are built one end at a time.
        return stack_pieces([candidates(model, paths, a, seq, "middle", k, l, drop_head=True) for l in ends], k)
    ps = sets[0]
    ft, _ = ps.forward(seq[k])
    fv = np.nonzero(ft >= 0)[0]
    firsts, backs, blens, tails = [], [], [], []
    for l in ends:
        bt, _ = ps.backward(seq[l])
        bv = np.nonzero(bt >= 0)[0]
        _, fi, bi = np.intersect1d(ft[fv], bt[bv], assume_unique=True, return_indices=True)
        if fi.size == 0:
            continue
        bp, bl = ps.backward_paths(seq[l], bv[bi])
        firsts.append(fv[fi])
        backs.append(bp[:, 1:])
        blens.append(bl - 1)
        tails.append(np.full(fi.size, l + 1))
    if not firsts:
        return None
    fp, fl = ps.forward_paths(seq[k], np.concatenate(firsts))
    back = _pad_rows(backs)
    # The tail after each row's end, a per-row slice of the current sequence.
    start = np.concatenate(tails)
    tl = n - start
    cols = np.arange(max(int(tl.max()), 0))[None, :]
    tail = np.where(cols < tl[:, None], seq[np.minimum(start[:, None] + cols, n - 1)], -1)
    rows, lengths = assemble_rows([(fp, fl), (back, np.concatenate(blens)), (tail, tl)])
    return _finish(model, paths, a, rows, lengths, k)


def stack_pieces(found, head):
    """Candidate row sets stacked into one (each row once), with their common ``head``; ``None`` if all are."""
    found = [c for c in found if c is not None]
    if not found:
        return None
    rows, lengths = _unique_rows(_pad_rows([c[0] for c in found]), np.concatenate([c[1] for c in found]))
    return rows, lengths, head


def _pad_rows(arrays):
    """2-D arrays of rows one under the other, padded with -1 to the widest."""
    out = np.full((sum(len(x) for x in arrays), max(x.shape[1] for x in arrays)), -1, np.int64)
    at = 0
    for x in arrays:
        out[at:at + len(x), :x.shape[1]] = x
        at += len(x)
    return out
