"""Forward and backward sets ``F(i)``, ``B(i)`` and the paths ``S*(i -> t)`` (Section 4.2).

For every sprite ``i``, ``F(i)`` holds the ``N`` sprites ``t`` reached from
``i`` at the lowest cost under an approximating, context-free cost ``C^``
(the smoothness cost, optionally plus a per-sprite penalty), and ``B(i)``
the ``N`` sprites from which ``i`` is reached at the lowest cost. Each row
also keeps its shortest-path tree: for slot ``s`` of row ``i`` the slot of
its parent, so ``S*(i -> t)`` is read off by walking parents. Memory is
``O(N_sprites * N)``.

Rows are computed with :func:`scipy.sparse.csgraph.dijkstra` in batches of
sources with a distance limit. For the plain smoothness cost all rows are
computed once and cached in the library::

    LIBRARY/transitions/paths_N<n>/
      paths.json           N, distance limit, key of the transitions it came from
      fwd_targets.npy      (M, N) int32    F(i), nearest first, -1 = empty slot
      fwd_dist.npy         (M, N) float32  cost of S*(i -> t)
      fwd_parent.npy       (M, N) int32    slot of the parent (the sprite before t), -1 at the root
      bwd_targets.npy, bwd_dist.npy, bwd_parent.npy   the same for B(i); the parent
                           of t is the sprite after t on S*(t -> i)

The cache is keyed by ``N`` and a hash of the transition files; it is written
with :func:`core.io.atomic.atomic_directory` and never holds pickles. Finding
transitions again replaces the whole ``transitions/`` folder, cache included.
For modified costs (frame constraint, speed preference) rows are computed
lazily, a batch at a time, and kept in memory.
"""

import hashlib
import json
import os
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from ..errors import VideoSpritesError
from ..io.atomic import atomic_directory
from ..io.json_files import read_json
from ..progress import check_cancel, report

__all__ = ["PathSets", "TransitionGraph", "compute_rows", "estimate_limit", "load_or_compute_paths",
           "transitions_key"]

_CACHE_VERSION = 1
_NAMES = ("targets", "dist", "parent")
# Rows whose paths are kept built, per direction (a row is N x path length int32: about
# 24 KB at N = 200, so at most about 12 MB a direction).
_TABLES = 512


class TransitionGraph:
    """Sparse transition costs with fast lookup of arbitrary ``(i, j)`` pairs.

    Parameters
    ----------
    costs : scipy.sparse matrix (M, M)
        ``C[i, j]``, explicit zeros kept for natural successors.
    """

    def __init__(self, costs):
        c = sp.csr_matrix(costs, dtype=np.float64, copy=True)
        c.sort_indices()
        self.csr = c
        self.n = c.shape[0]
        rows = np.repeat(np.arange(self.n, dtype=np.int64), np.diff(c.indptr))
        self._keys = rows * self.n + c.indices.astype(np.int64)
        self._vals = c.data
        # Most pairs of a sequence are i -> i + 1 (a run of the footage played on):
        # their costs are kept in a table, the binary search is for the others.
        ahead = np.arange(max(self.n - 1, 0), dtype=np.int64)
        self._next = np.append(self._search(ahead, ahead + 1), np.inf)

    def _search(self, i, j):
        key = i * self.n + j
        pos = np.searchsorted(self._keys, key)
        pos = np.minimum(pos, len(self._keys) - 1)
        found = (self._keys[pos] == key) if len(self._keys) else np.zeros(key.shape, bool)
        return np.where(found, self._vals[pos] if len(self._vals) else 0.0, np.inf)

    def pair_costs(self, i, j):
        """Costs ``C[i, j]`` for arrays of pairs; ``inf`` where there is no transition."""
        i, j = np.broadcast_arrays(np.asarray(i, np.int64), np.asarray(j, np.int64))
        step = j == i + 1
        out = np.where(step, self._next[np.where(step, i, -1)], 0.0)
        other = ~step
        if other.any():
            out[other] = self._search(i[other], j[other])
        return out

    def with_node_penalty(self, penalty):
        """A graph whose edge ``i -> j`` costs ``C[i, j] + penalty[j]``."""
        c = self.csr.copy()
        c.data = c.data + np.asarray(penalty, np.float64)[c.indices]
        return TransitionGraph(c)


def estimate_limit(graph, n_nearest, rng, samples=48):
    """A Dijkstra distance limit that lets most sources reach ``n_nearest`` sprites.

    Runs unlimited searches from a few random sources and takes a quantile of
    their ``n_nearest``-th distance's upper quartile; :func:`compute_rows` widens the limit for
    sources that fall short.
    """
    m = graph.shape[0]
    if m == 0:
        return 1.0
    src = np.sort(rng.choice(m, size=min(samples, m), replace=False))
    d = dijkstra(graph, directed=True, indices=src)
    k = min(n_nearest, m) - 1
    kth = np.partition(d, k, axis=1)[:, k]
    kth = kth[np.isfinite(kth)]
    if kth.size == 0:
        finite = d[np.isfinite(d)]
        return float(finite.max() + 1.0) if finite.size else 1.0
    return float(np.quantile(kth, 0.75) + 1e-6)


def compute_rows(graph, sources, n_nearest, limit, widen=0):
    """The ``n_nearest`` nearest sprites of each source and their parent slots.

    Sources that reach fewer than ``n_nearest`` sprites within ``limit`` are
    searched again with the limit doubled, up to ``widen`` times.

    Parameters
    ----------
    graph : scipy.sparse.csr_matrix
        Edge weights (use the transpose for backward sets).
    sources : ndarray of int
        Source sprites of this batch.
    n_nearest : int
        Slots per row.
    limit : float
        Dijkstra distance limit.
    widen : int
        Retries with a doubled limit for sources that fall short.

    Returns
    -------
    targets : ndarray (B, n_nearest) int32
        Reached sprites, nearest first, ``-1`` for empty slots. Slot 0 is the source.
    dist : ndarray (B, n_nearest) float32
        Path costs (``inf`` in empty slots).
    parent : ndarray (B, n_nearest) int32
        Slot of each target's tree parent in the same row, ``-1`` at the root and
        in empty slots. Every kept target's chain of parents stays in the row.
    """
    sources = np.asarray(sources, np.int64)
    out = _rows(graph, sources, n_nearest, limit)
    for _ in range(widen):
        short = np.nonzero((out[0] >= 0).sum(axis=1) < min(n_nearest, graph.shape[0]))[0]
        if short.size == 0:
            break
        limit = 2.0 * limit
        again = _rows(graph, sources[short], n_nearest, limit)
        for a, b in zip(out, again):
            a[short] = b
    return out


def _rows(graph, sources, n_nearest, limit):
    b = len(sources)
    m = graph.shape[0]
    n = int(n_nearest)
    dist, pred = dijkstra(graph, directed=True, indices=sources, return_predecessors=True, limit=limit)
    # The source first at distance 0, then by distance (ties by sprite index for determinism).
    dist[np.arange(b), sources] = -1.0
    rows, cols = np.nonzero(np.isfinite(dist))
    order = np.lexsort((cols, dist[rows, cols], rows))
    rows, cols = rows[order], cols[order]
    counts = np.bincount(rows, minlength=b)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rank = np.arange(len(rows)) - starts[rows]
    keep = rank < n
    rows, cols, rank = rows[keep], cols[keep], rank[keep]
    targets = np.full((b, n), -1, np.int32)
    dout = np.full((b, n), np.inf, np.float32)
    targets[rows, rank] = cols
    dout[rows, rank] = np.maximum(dist[rows, cols], 0.0)
    # Sprite -> slot within the row, to turn predecessor sprites into parent slots:
    # a sorted (row, sprite) key instead of a dense (B, M) table.
    key = rows.astype(np.int64) * m + cols
    korder = np.argsort(key)
    skey = key[korder]
    pr = pred[rows, cols].astype(np.int64)
    parent = np.full((b, n), -1, np.int32)
    has = pr >= 0
    q = rows[has].astype(np.int64) * m + pr[has]
    pos = np.minimum(np.searchsorted(skey, q), len(skey) - 1)
    found = skey[pos] == q
    hr, hk = rows[has][found], rank[has][found]
    parent[hr, hk] = rank[korder[pos[found]]]
    # A target whose parent fell outside the N kept (ties at the cut) is dropped,
    # with everything below it: pointer doubling along parent slots.
    valid = targets >= 0
    ok = valid & ((parent >= 0) | (np.arange(n) == 0))
    jump = np.where(parent >= 0, parent, np.arange(n)[None, :].repeat(b, 0))
    ridx = np.arange(b)[:, None]
    for _ in range(int(np.ceil(np.log2(max(n, 2)))) + 1):
        ok = ok & ok[ridx, jump]
        jump = jump[ridx, jump]
    drop = valid & ~ok
    targets[drop] = -1
    dout[drop] = np.inf
    parent[drop] = -1
    return targets, dout, parent


class _Side:
    """One direction (forward or backward) of the sets, computed eagerly or lazily."""

    def __init__(self, graph, n_nearest, limit, arrays=None, batch=64):
        self.graph = graph
        self.n = int(n_nearest)
        self.limit = float(limit)
        self.batch = int(batch)
        m = graph.shape[0]
        if arrays is not None:
            self.targets, self.dist, self.parent = arrays
            self.done = None
        else:
            self.targets = np.full((m, self.n), -1, np.int32)
            self.dist = np.full((m, self.n), np.inf, np.float32)
            self.parent = np.full((m, self.n), -1, np.int32)
            self.done = np.zeros(m, bool)
        self._tables = OrderedDict()

    def ensure(self, sprites):
        if self.done is None:
            return
        sprites = np.unique(np.asarray(sprites, np.int64))
        need = sprites[~self.done[sprites]]
        for s in range(0, len(need), self.batch):
            src = need[s:s + self.batch]
            t, d, p = compute_rows(self.graph, src, self.n, self.limit)
            self.targets[src], self.dist[src], self.parent[src] = t, d, p
            self.done[src] = True

    def row(self, i):
        self.ensure([i])
        return np.asarray(self.targets[i]), np.asarray(self.dist[i])

    def chains(self, i, slots):
        """Sprites from each slot up to the root (slot first, root last), padded with -1."""
        table, lengths = self._table(i)
        slots = np.asarray(slots, np.int64)
        ln = lengths[slots]
        return table[slots, :int(ln.max()) if ln.size else 1], ln

    def _table(self, i):
        # The optimizer asks for the same few hundred rows (its sequences' sprites)
        # over and over: all of a row's chains are built once and kept, most recent last.
        hit = self._tables.get(i)
        if hit is not None:
            self._tables.move_to_end(i)
            return hit
        self.ensure([i])
        par = np.asarray(self.parent[i])
        tg = np.asarray(self.targets[i])
        slots = np.nonzero(tg >= 0)[0]
        cur = slots.copy()
        out = [tg[cur]]
        alive = cur > 0
        while alive.any():
            cur = np.where(alive, par[cur], 0)
            out.append(np.where(alive, tg[cur], -1))
            alive = alive & (cur > 0)
        table = np.full((len(tg), len(out)), -1, tg.dtype)
        table[slots] = np.stack(out, axis=1)
        lengths = (table >= 0).sum(axis=1)
        self._tables[i] = (table, lengths)
        if len(self._tables) > _TABLES:
            self._tables.popitem(last=False)
        return table, lengths


class PathSets:
    """``F(i)``, ``B(i)`` and ``S*`` paths for one approximating cost.

    Parameters
    ----------
    graph : TransitionGraph
        Edge weights of the approximating cost ``C^``.
    n_nearest : int
        ``N``, the size of each set.
    limit : float, optional
        Dijkstra distance limit; estimated from the graph when omitted.
    arrays : dict, optional
        Precomputed ``fwd_*``/``bwd_*`` arrays (from the cache); otherwise rows
        are computed lazily when first asked for.
    seed : int
        Seed for the limit estimate.
    """

    def __init__(self, graph, n_nearest, limit=None, arrays=None, seed=0):
        if n_nearest < 2:
            raise ValueError(f"n_nearest must be at least 2, got {n_nearest}")
        self.graph = graph
        self.n_nearest = int(n_nearest)
        fwd = graph.csr
        bwd = sp.csr_matrix(fwd.T)
        if limit is None:
            limit = estimate_limit(fwd, self.n_nearest, np.random.default_rng(seed))
        self.limit = float(limit)
        fa = ba = None
        if arrays is not None:
            fa = tuple(arrays["fwd_" + k] for k in _NAMES)
            ba = tuple(arrays["bwd_" + k] for k in _NAMES)
        self._fwd = _Side(fwd, self.n_nearest, self.limit, fa)
        self._bwd = _Side(bwd, self.n_nearest, self.limit, ba)

    def prepare(self, sprites):
        """Compute (lazily) the rows of ``sprites`` in batches."""
        self._fwd.ensure(sprites)
        self._bwd.ensure(sprites)

    def forward(self, i):
        """``F(i)``: targets (with ``-1`` holes) and path costs, nearest first."""
        return self._fwd.row(int(i))

    def backward(self, i):
        """``B(i)``: sources (with ``-1`` holes) and path costs, nearest first."""
        return self._bwd.row(int(i))

    def forward_paths(self, i, slots):
        """``S*(i -> F(i)[slot])`` for each slot: padded ``(C, D)`` sprites and lengths.

        Each path starts with ``i`` and ends with the target.
        """
        chain, lengths = self._fwd.chains(int(i), slots)
        # Chains run target -> root; reverse each within its own length.
        d = chain.shape[1]
        col = lengths[:, None] - 1 - np.arange(d)[None, :]
        out = np.where(col >= 0, np.take_along_axis(chain, np.maximum(col, 0), axis=1), -1)
        return out, lengths

    def backward_paths(self, i, slots):
        """``S*(B(i)[slot] -> i)`` for each slot: padded ``(C, D)`` sprites and lengths.

        Each path starts with the source and ends with ``i``.
        """
        return self._bwd.chains(int(i), slots)

    def arrays(self):
        """The computed arrays by cache name (for :func:`load_or_compute_paths`)."""
        out = {}
        for side, name in ((self._fwd, "fwd"), (self._bwd, "bwd")):
            out[name + "_targets"] = side.targets
            out[name + "_dist"] = side.dist
            out[name + "_parent"] = side.parent
        return out


def transitions_key(library):
    """Hash of a library's transition files: the cache key besides ``N``."""
    h = hashlib.sha256()
    for name in ("transitions.json", "cost_data.npy", "cost_indices.npy", "cost_indptr.npy"):
        p = os.path.join(library.transitions_dir, name)
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def _cache_dir(library, n_nearest):
    return os.path.join(library.transitions_dir, f"paths_N{int(n_nearest)}")


def _read_cache(folder, key, n_nearest, m):
    try:
        meta = read_json(os.path.join(folder, "paths.json"), "shortest-path cache")
        if (meta.get("version") != _CACHE_VERSION or meta.get("key") != key
                or meta.get("n_nearest") != n_nearest or meta.get("count") != m):
            return None
        arrays = {}
        for side in ("fwd", "bwd"):
            for k in _NAMES:
                a = np.load(os.path.join(folder, f"{side}_{k}.npy"), mmap_mode="r", allow_pickle=False)
                if a.shape != (m, n_nearest):
                    return None
                arrays[f"{side}_{k}"] = a
        return float(meta["limit"]), arrays
    except (OSError, ValueError, KeyError, TypeError, VideoSpritesError):
        return None


def load_or_compute_paths(library, graph, n_nearest=200, progress=None, cancel=None, batch=64, seed=0,
                          use_cache=True, variant=""):
    """``F``/``B`` sets of a library under its smoothness cost, cached on disk.

    Parameters
    ----------
    library : core.io.library.Library
    graph : TransitionGraph
        The library's transition costs.
    n_nearest : int
        ``N``.
    progress, cancel : callable, optional
        See :mod:`core.progress`.
    batch : int
        Sources per Dijkstra call.
    seed : int
        Seed of the limit estimate.
    use_cache : bool
        Read and write ``LIBRARY/transitions/paths_N<n>/``.
    variant : str
        What ``graph`` adds to the plain transition costs (such as a step cost);
        part of the cache key.

    Returns
    -------
    PathSets
    """
    if n_nearest < 2:
        raise VideoSpritesError(f"the set size N must be at least 2, got {n_nearest}")
    m = graph.n
    key = transitions_key(library) + "/" + str(variant) if use_cache else None
    folder = _cache_dir(library, n_nearest)
    if use_cache:
        hit = _read_cache(folder, key, int(n_nearest), m)
        if hit is not None:
            limit, arrays = hit
            return PathSets(graph, n_nearest, limit=limit, arrays=arrays)
    ps = PathSets(graph, n_nearest, seed=seed)
    total = 2 * m
    done = 0
    for side in (ps._fwd, ps._bwd):
        for s in range(0, m, batch):
            check_cancel(cancel)
            side.ensure(np.arange(s, min(s + batch, m)))
            done += min(batch, m - s)
            report(progress, done / max(total, 1), "shortest paths")
    if use_cache:
        try:
            with atomic_directory(folder, overwrite=True) as tmp:
                for name, arr in ps.arrays().items():
                    np.save(os.path.join(tmp, name + ".npy"), np.ascontiguousarray(arr), allow_pickle=False)
                with open(os.path.join(tmp, "paths.json"), "w", encoding="utf-8") as fh:
                    json.dump({"version": _CACHE_VERSION, "key": key, "n_nearest": int(n_nearest),
                               "count": int(m), "limit": ps.limit}, fh, indent=2)
        except (OSError, VideoSpritesError):
            pass  # a read-only library still solves, it just recomputes next time
    return ps
