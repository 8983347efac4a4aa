"""Anti-collision constraint (Section 5.3, eq. 9): a conical cost below ``d_min``."""

import numpy as np

from .term import Term, TermReport

__all__ = ["CollisionTerm"]

# Up to this many other members, a collision looks each one up at the step's frame;
# beyond, a spatial hash keeps the work to the neighbours actually near.
_DIRECT_MEMBERS = 4
# Collision hash keys: frame, then cell column and row (cells of side 2 d_min; 2**20
# cells either way of the origin is 400 km at d_min 0.2 m).
_KEY_OFF = 1 << 20
_KEY_ROW = 1 << 21
_KEY_FRAME = 1 << 42


class CollisionTerm(Term):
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
        return self.report(world).cost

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
        return TermReport(cost=cost,
                          terms={"collision": cost},
                          measures={"violated_pairs": len(violated), "violating_steps": int(close.sum()),
                             "min_distance": mind, "pairs": violated[:50]},
                          unmet=bool(violated),
                          reason=f"{len(violated)} pairs come closer than d_min = {self.spec.d_min:g} m "
                          f"(closest {mind:.3g} m)" if violated else "")
