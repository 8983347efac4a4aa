"""Frame constraint (Section 5.4, eq. 10): a fixed cost per step outside a pose group."""

import numpy as np

from .term import Term, TermReport

__all__ = ["FrameTerm"]


class FrameTerm(Term):
    """Eq. 10: ``lambda`` per window step whose sprite is outside the tagged group."""

    kind = "frame"

    def __init__(self, spec, models):
        self.spec = spec
        self.index = spec.index
        self.actors = (spec.actor,)
        self.member = models[spec.actor].tag_member(spec.tags)
        w = spec.window
        if w is None:
            w = models[spec.actor].spec.frame_range
        self.window = w
        self.frames = np.arange(*w)

    def _outside(self, batch):
        _, _, f, inside = batch.at_frames(self.frames)
        out = ~self.member[f]
        return out & inside if batch.partial else out

    def frame_costs(self, a, batch, world, cache=None):
        out = self._outside(batch)
        return np.broadcast_to(self.frames, out.shape), self.spec.strength * out

    def node_penalty(self, model):
        return self.spec.strength * (~self.member).astype(np.float64)

    def report(self, world):
        out = self._outside(world.batches[self.actors[0]])[0]
        frac = 1.0 - float(out.mean())
        unmet = frac < self.spec.min_fraction
        cost = float(self.spec.strength * out.sum())
        return TermReport(cost=cost,
                          terms={"frame": cost},
                          measures={"fraction_tagged": frac},
                          unmet=bool(unmet),
                          reason=f"only {frac:.0%} of the window's steps use sprites tagged {list(self.spec.tags)} "
                          f"(wanted {self.spec.min_fraction:.0%})" if unmet else "")
