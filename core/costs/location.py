"""Location constraint (Section 5.1, eq. 7): be at a target over a window."""

import numpy as np

from .state import rows_at
from .term import Term, TermReport

__all__ = ["LocationTerm"]


class LocationTerm(Term):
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
                lp, lv, _, _ = rows_at(world.batches[self.leader], frames)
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
            lp, lv, _, _ = rows_at(lb, frames)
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
        return TermReport(cost=cost,
                          terms={"location": cost},
                          measures={"mean_distance": mean, "max_distance": float(d.max()) if d.size else 0.0},
                          unmet=bool(unmet),
                          reason=f"mean distance to the target {mean:.3g} m exceeds the tolerance "
                          f"{self.spec.tolerance:g} m" if unmet else "")
