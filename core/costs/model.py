"""Control costs (Section 5) and the total cost of an animation (eq. 3).

Every cost is evaluated for many candidate sequences of one actor at once
(a padded :class:`Batch`), the other actors held fixed in a :class:`World`,
and vectorized over steps. :class:`CostModel` ties the actors, their
libraries and the spec's constraints together: ``actor_costs(a, batch)`` is the
part of the total cost that depends on actor ``a``, which is all the optimizer
needs to compare candidates, and ``breakdown()`` reports every constraint
separately with the rule that marks it unmet:

- location: the mean distance to the target over the window exceeds ``tolerance``;
- path: the path is not walked to within ``tolerance`` of its end by the end of
  the window, or the mean distance to the path exceeds ``tolerance``;
- collision: some step has a pair of actors closer than ``d_min``;
- frame: fewer than ``min_fraction`` of the window's steps use tagged sprites;
- length: the sequence is shorter than ``min_length``;
- hold: some step of the window is farther than ``radius`` from the window's first position;
- speed, smoothness, variety (actors of one library out of step, :mod:`core.costs.variety`):
  preferences, never unmet.

Steps of a window that fall outside an actor's sequence see the actor hold
its first or last state; collisions only count steps where both actors play.
"""


import numpy as np

from ..errors import VideoSpritesError
from ..spec.types import CollisionSpec, FrameSpec, HoldSpec, LengthSpec, LocationSpec, PathSpec, SpeedSpec
from .collision import CollisionTerm
from .frame import FrameTerm
from .hold import HoldTerm
from .length_speed import LengthTerm, SpeedTerm
from .location import LocationTerm
from .path import PathTerm
from .smoothness import SmoothnessTerm
from .state import ActorModel, World
from .variety import VARIETY_DEFAULT, variety_terms

__all__ = ["CostModel"]


_TERMS = {LocationSpec: LocationTerm, PathSpec: PathTerm, CollisionSpec: CollisionTerm, FrameSpec: FrameTerm,
          LengthSpec: LengthTerm, SpeedSpec: SpeedTerm, HoldSpec: HoldTerm}


class CostModel:
    """The total cost (eq. 3) of an animation spec over its libraries.

    Parameters
    ----------
    spec : core.spec.types.AnimationSpec
    libraries : list of core.io.library.Library
        Indexed by the actors' ``library``.
    graphs : list of TransitionGraph
        Transition costs of each library.
    """

    def __init__(self, spec, libraries, graphs):
        self.spec = spec
        self.models = []
        fps = {}
        for a in spec.actors:
            lib = libraries[a.library]
            self.models.append(ActorModel(a, lib, graphs[a.library]))
            fps.setdefault(lib.fps, a.name)
        if len(fps) > 1:
            raise VideoSpritesError("actors use libraries of different frame rates: "
                                    + ", ".join(f"{n!r} at {f:g} fps" for f, n in fps.items()))
        self.terms = [SmoothnessTerm(i, m) for i, m in enumerate(self.models)]
        self.terms += [_TERMS[type(c)](c, self.models) for c in spec.constraints]
        # Actors without a sequence yet (beam search solves them one by one) are absent:
        # terms that need them are skipped, collisions and variety simply do not see them.
        self.active = np.zeros(len(self.models), bool)
        # Actors of one library out of step (no twins): on unless the spec's optimizer says 0.
        self.terms += variety_terms(self.models, spec.optimizer.get("variety", VARIETY_DEFAULT),
                                    spec.constraints)
        self.terms_of = [[t for t in self.terms if i in t.actors] for i in range(len(self.models))]
        self.world = World(self.models)
        # (term, actor) -> current sequence's per-frame costs, for scoring changed parts only.
        self._cache = {}

    @property
    def n_actors(self):
        return len(self.models)

    def set_sequence(self, a, seq):
        self.world.set(a, seq)
        self.active[a] = True
        for t in self.terms_of[a]:
            for b in t.actors:
                self._cache.pop((id(t), b), None)

    def reusable(self, a):
        """Whether candidates of ``a`` may be scored on their changed part only."""
        return all(t.reusable(a) for t in self.terms_of[a])

    def _uses(self, t, a):
        return t.kind in ("collision", "variety") or all(self.active[i] or i == a for i in t.actors)

    def _cached(self, t, a):
        key = (id(t), a)
        c = self._cache.get(key)
        if c is None:
            c = {}
            b = self.world.batches[a]
            frames, costs = t.frame_costs(a, b, self.world, cache=c)
            t.final_cost(a, b, self.world, cache=c)
            f = np.asarray(frames[0]).ravel()
            order = np.argsort(f, kind="stable")
            c["frames"] = f[order]
            c["cum"] = np.concatenate([[0.0], np.cumsum(np.asarray(costs[0]).ravel()[order])])
            self._cache[key] = c
        return c

    def actor_costs(self, a, batch):
        """Part of the total cost that depends on actor ``a``, for each row of ``batch``.

        A batch of changed parts (see :class:`Batch`) adds the current
        sequence's costs at the unchanged frames.
        """
        total = np.zeros(batch.size)
        w = self.world
        for t in self.terms_of[a]:
            if not self._uses(t, a):
                continue
            if batch.is_part:
                c = self._cached(t, a)
                frames, costs = t.frame_costs(a, batch, w, cache=c)
                inside = (frames >= batch.cut_lo) & (frames < batch.cut_hi)
                total += np.where(inside, costs, 0.0).sum(axis=1) + t.final_cost(a, batch, w, cache=c)
                fr, cum = c["frames"], c["cum"]
                total += cum[np.searchsorted(fr, batch.cut_lo)] + cum[-1] - cum[np.searchsorted(fr, batch.cut_hi)]
            else:
                _, costs = t.frame_costs(a, batch, w)
                total += costs.sum(axis=1) + t.final_cost(a, batch, w)
        return total

    def actor_cost(self, a):
        return float(self.actor_costs(a, self.world.batches[a])[0])

    def total(self):
        """Total cost of the current sequences."""
        return float(sum(t.value(self.world) for t in self.terms))

    def frame_terms(self, a):
        return [t for t in self.terms_of[a] if t.kind == "frame"]

    def breakdown(self):
        """Every term's cost, sub-costs, measures and whether it is unmet.

        Each row names its ``constraint`` (index in the spec, None for an
        actor's smoothness) and that constraint's ``id`` (None when the spec
        gave none, and for smoothness rows).
        """
        out = []
        names = [m.spec.name for m in self.models]
        ids = {c.index: getattr(c, "id", None) for c in self.spec.constraints}
        for t in self.terms:
            r = t.report(self.world).as_dict()
            entry = {"constraint": t.index, "id": None if t.index is None else ids.get(t.index),
                     "type": t.kind, "actors": [names[i] for i in t.actors]}
            entry.update(r)
            out.append(entry)
        return out
