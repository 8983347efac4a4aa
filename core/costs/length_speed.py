"""Length and speed: preferences beyond the paper's four constraints (a minimum length, a speed)."""

import numpy as np

from .term import Term, TermReport

__all__ = ["LengthTerm", "SpeedTerm"]


class LengthTerm(Term):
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
        return TermReport(cost=cost,
                          terms={"length": cost},
                          measures={"length": n},
                          unmet=bool(unmet),
                          reason=f"{n} frames, shorter than {self.spec.min_length}" if unmet else "")


class SpeedTerm(Term):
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
        return TermReport(cost=cost,
                          terms={"speed": cost},
                          measures={"mean_speed": float(m.speed[seq].mean()), "reference_speed": self.vref},
                          unmet=False,
                          reason="")
