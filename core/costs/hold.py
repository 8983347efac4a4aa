"""Hold: stay near one place over a window (issue 25), a windowed control cost in the manner of Section 5.1.

Per step ``t`` of the window ``[w0, w1)``::

    strength * max(|p_t - p_w0| - radius, 0)^2 + speed_strength * |v_t|^2

with ``p_w0`` the actor's position at the window's first frame (wherever the
earlier constraints brought it), positions in metres and speeds in metres per
second. The first part keeps the actor within ``radius``; the second prefers
sprites that move little, so a hold plays standing footage rather than walking
in small circles. Steps of the window outside the actor's sequence see it hold
its first or last state (as every windowed term does); only played steps pay
for speed. Unmet when some step of the window is farther than ``radius`` from
``p_w0``.
"""

import numpy as np

from .term import Term, TermReport

__all__ = ["HoldTerm"]

#: slack on the radius for the unmet rule, metres: rounding, not motion
_EPS = 1e-9


class HoldTerm(Term):
    """The hold cost per step of the window; see the module docstring."""

    kind = "hold"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)
        self.fixed = models[spec.actor].spec.fixed
        self.fps = models[spec.actor].fps

    def reusable(self, a):
        # Every step of the window is measured from the window's first position. With a
        # fixed start a changed part only moves that position when it starts before the
        # window, and then it holds the whole window; with a fixed end a change before
        # the window moves that position and so the cost of unchanged steps after it.
        return self.fixed == "start"

    def _reference(self, batch, world, p):
        """Position at the window's first frame, per row (C, 2)."""
        w0 = self.spec.window[0]
        if batch.is_part and batch.fixed == "start" and w0 < batch.cut_lo and world is not None \
                and world.batches[self.actors[0]] is not None:
            # The window starts in the shared head: the current sequence's position there.
            ref = world.batches[self.actors[0]].at_frames(np.array([w0]))[0][0, 0]
            return np.broadcast_to(ref, (batch.size, 2))
        return p[:, 0]

    def _measure(self, batch, world):
        """Output frames (C, K), distance from the window's first position, speed, and which steps count."""
        w0, w1 = self.spec.window
        frames = np.arange(w0, w1)[None, :].repeat(batch.size, 0)
        p, v, _, inside = batch.at_frames(frames)
        ref = self._reference(batch, world, p)
        dist = np.linalg.norm(p - ref[:, None, :], axis=-1)
        speed = np.where(inside, np.linalg.norm(v, axis=-1) * self.fps, 0.0)
        # A partial batch (beam search) is scored on the steps played so far only.
        w = inside if batch.partial else np.ones(frames.shape, bool)
        return frames, dist, speed, w

    def frame_costs(self, a, batch, world, cache=None):
        s = self.spec
        frames, dist, speed, w = self._measure(batch, world)
        excess = np.maximum(dist - s.radius, 0.0)
        return frames, np.where(w, s.strength * excess ** 2 + s.speed_strength * speed ** 2, 0.0)

    def report(self, world):
        s = self.spec
        a = self.actors[0]
        frames, dist, speed, _ = self._measure(world.batches[a], world)
        frames, dist, speed = frames[0], dist[0], speed[0]
        excess = np.maximum(dist - s.radius, 0.0)
        parts = {"distance": float(s.strength * np.sum(excess ** 2)),
                 "speed": float(s.speed_strength * np.sum(speed ** 2))}
        ref = world.batches[a].at_frames(np.array([s.window[0]]))[0][0, 0]
        out = dist > s.radius + _EPS
        measures = {"max_distance": float(dist.max()), "mean_speed": float(speed.mean()),
                    "frames_outside": int(out.sum()), "position": [float(ref[0]), float(ref[1])]}
        if s.note:
            measures["note"] = s.note
        reason = ""
        if out.any():
            first, worst = int(frames[np.argmax(out)]), int(frames[np.argmax(dist)])
            reason = (f"leaves the hold's {s.radius:g} m radius round ({ref[0]:.3g}, {ref[1]:.3g}) m at frame "
                      f"{first}, {int(out.sum())} of the window's {len(frames)} frames [{s.window[0]}, "
                      f"{s.window[1]}) outside, farthest {dist.max():.3g} m at frame {worst}; a larger radius, "
                      f"a higher strength, or footage that stands still would help")
        return TermReport(cost=parts["distance"] + parts["speed"], terms=parts, measures=measures,
                          unmet=bool(out.any()), reason=reason)
