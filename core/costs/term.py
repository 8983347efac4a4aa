"""The shape every cost term shares (Section 5, eq. 6): costs per output frame, and the rest."""

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Term", "TermReport"]


@dataclass
class TermReport:
    """One term's row of the cost breakdown (:meth:`CostModel.breakdown <core.costs.model.CostModel.breakdown>`).

    Attributes
    ----------
    cost : float
        The term's cost for the current sequences.
    terms : dict
        Its parts, by name (for a path: angle, distance, remaining).
    measures : dict
        Figures a person can check the constraint by (mean distance, ...).
    unmet : bool
        Whether the constraint's rule (see :mod:`core.costs.model`) marks it unmet.
    reason : str
        Why, in words that name where and what would help; empty when met.
    """

    cost: float
    terms: dict
    measures: dict = field(default_factory=dict)
    unmet: bool = False
    reason: str = ""

    def as_dict(self):
        """The row as the solution file holds it."""
        return {"cost": self.cost, "terms": self.terms, "measures": self.measures, "unmet": self.unmet,
                "reason": self.reason}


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
