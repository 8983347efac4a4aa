"""The shape every cost term shares (Section 5, eq. 6): costs per output frame, and the rest."""

import numpy as np

__all__ = ["Term"]


class Term:
    """A cost term; ``actors`` are the actors it depends on.

    ``frame_costs(a, batch, world)`` gives each row's cost contributions with
    the output frame they belong to, ``final_cost`` what does not belong to a
    frame. Splitting by frame lets :class:`CostModel` score only the changed
    part of candidates.
    """

    kind = ""
    index = None
    state = None

    def frame_costs(self, a, batch, world, cache=None):
        raise NotImplementedError

    def final_cost(self, a, batch, world, cache=None):
        return np.zeros(batch.size)

    def reusable(self, a):
        """Whether costs at unchanged frames may be taken from the current sequence."""
        return True

    def node_penalty(self, model):
        return None

    def cost(self, a, batch, world):
        _, c = self.frame_costs(a, batch, world)
        return c.sum(axis=1) + self.final_cost(a, batch, world)

    def value(self, world):
        """This term's cost for the current sequences."""
        a = self.actors[0]
        return float(self.cost(a, world.batches[a], world)[0])
