"""Variety (no twins): actors of one library should not show the same footage at the same moment.

Two actors that play the same or neighbouring source frames at one output
frame move in step, visibly twins, even when one of them is mirrored or
turned (mirrored and turned copies of a sprite share its ``source_frame``).
Real crowds are out of step. This term charges every such pair of steps a
small cost, so that where the other constraints leave a choice the solve
takes sprites from elsewhere in the footage; it is meant to stay small next
to them (see :data:`VARIETY_DEFAULT`), never to trade a met constraint for
variety. It is on by default; ``"optimizer": {"variety": 0}`` turns it off.
"""

import numpy as np

from .smoothness import typical_jump_cost
from .term import Term, TermReport

__all__ = ["VarietyTerm", "variety_terms", "twin_window", "VARIETY_DEFAULT", "TWIN_WINDOW_S"]

#: default strength: a twin step costs up to this many of the library's median jumps. Twins run
#: for many steps, so breaking a run of them pays for a few jumps; the constraints' strengths
#: are larger (a formation of strength 2000 charges 5 for one step 5 cm off, a collision 500
#: per metre too close), so met constraints stay met (measured in tests/core/test_variety.py)
VARIETY_DEFAULT = 2.0
#: two steps count as twins when their source frames are at most this many seconds apart
TWIN_WINDOW_S = 0.5
# The share of the step's charge that does not fall with the distance in source frames: twins
# at the window's edge still pay half, so the search is pushed out of the window, not to its edge.
_FLAT = 0.5


def twin_window(fps):
    """``W``: the most source frames apart two steps may be and still count as twins, at ``fps``."""
    return max(int(round(TWIN_WINDOW_S * fps)), 0)


def variety_terms(models, strength, constraints=()):
    """One :class:`VarietyTerm` per library used by two or more actors (none at ``strength`` 0).

    Parameters
    ----------
    models : list of core.costs.state.ActorModel
    strength : float
        The spec's ``optimizer["variety"]``.
    constraints : sequence of constraint specs
        A follow constraint (location ``relative_to``) with ``in_step`` asks
        its two actors to walk in step: that pair is left out.

    Returns
    -------
    list of VarietyTerm
    """
    if not strength:
        return []
    by_lib = {}
    for i, m in enumerate(models):
        by_lib.setdefault(m.spec.library, []).append(i)
    in_step = set()
    for c in constraints:
        if getattr(c, "in_step", False) and getattr(c, "relative_to", None) is not None:
            in_step |= {(c.actor, c.relative_to), (c.relative_to, c.actor)}
    return [VarietyTerm(tuple(a), models, float(strength), in_step) for _, a in sorted(by_lib.items())
            if len(a) > 1]


class VarietyTerm(Term):
    """Twin steps of every pair of ``actors`` (all of one library), where both play.

    A step of actor ``a`` at output frame ``t`` showing source frame ``s``
    pays, for each other member showing source frame ``s'`` at ``t`` with
    ``|s - s'| <= W`` (``W`` = :data:`TWIN_WINDOW_S` seconds of frames),
    ``strength * cascade * (0.5 + 0.5 * (1 - |s - s'| / (W + 1)))``, where
    ``cascade`` is the library's median non-natural transition cost (the
    smoothness term's unit): the nearer in the footage, the more it costs.
    Like a collision, a pair's cost is counted once in the total and once in
    each of its actors' own part.

    Parameters
    ----------
    actors : tuple of int
    models : list of core.costs.state.ActorModel
    strength : float
    in_step : set of (int, int)
        Pairs of actors left out (asked to walk in step), both ways round.
    """

    kind = "variety"
    index = None

    def __init__(self, actors, models, strength, in_step=frozenset()):
        self.actors = actors
        self.in_step = set(in_step)
        self.members = np.asarray(actors, np.int64)
        m = models[actors[0]]
        self.strength = strength
        self.fps = m.fps
        self.window = twin_window(m.fps)
        self.source = np.asarray(m.library.source_frame, np.int64)
        jump = typical_jump_cost(m.graph, m.library.successor) if m.graph is not None else 0.0
        # A library whose jumps are all free (or has none) still needs a unit: one per step.
        self.unit = self.strength * (jump if jump > 0 else 1.0)

    def _charge(self, gap):
        """Cost of a pair of steps ``gap`` source frames apart (0 beyond the window)."""
        near = gap <= self.window
        return np.where(near, self.unit * (_FLAT + (1.0 - _FLAT) * (1.0 - gap / (self.window + 1.0))), 0.0)

    def frame_costs(self, a, batch, world, cache=None):
        """Twin charges per candidate step from every other member at that step's frame."""
        out = np.zeros((batch.size, batch.width))
        others = self.members[self.members != a]
        gi = world.index(batch.frames)
        inside = batch.mask & (gi >= 0) & (gi < world.span)
        if not inside.any() or others.size == 0:
            return batch.frames, out
        g = np.clip(gi, 0, world.span - 1)
        src = self.source[np.where(batch.mask, batch.seqs, 0)]
        for o in others:
            if (a, int(o)) in self.in_step:
                continue
            gap = np.abs(src - self.source[world.sprite[o, g]])
            out += np.where(world.present[o, g], self._charge(gap), 0.0)
        return batch.frames, np.where(inside, out, 0.0)

    def value(self, world):
        return self.report(world).cost

    def report(self, world):
        """Cost, and the share of output frames where some pair of actors are twins."""
        src = self.source[world.sprite[self.members]]             # (K, G)
        pres = world.present[self.members]
        k = len(self.members)
        iu = np.triu_indices(k, 1)
        gap = np.abs(src[iu[0]] - src[iu[1]])                     # (pairs, G)
        both = pres[iu[0]] & pres[iu[1]]
        both[[(int(self.members[i]), int(self.members[j])) in self.in_step for i, j in zip(*iu)]] = False
        cost = float(np.where(both, self._charge(gap), 0.0).sum())
        twin = both & (gap <= self.window)
        shown = both.any(axis=0)                                  # frames where some pair both play
        frames = int(shown.sum())
        twin_frames = int(twin.any(axis=0).sum())
        share = twin_frames / frames if frames else 0.0
        names = [world.models[i].spec.name for i in self.members]
        worst = [[names[iu[0][p]], names[iu[1][p]], int(twin[p].sum())] for p in np.argsort(-twin.sum(axis=1))
                 if twin[p].any()]
        return TermReport(cost=cost, terms={"variety": cost},
                          measures={"twin_share": share, "twin_frames": twin_frames, "frames": frames,
                                    "window_s": TWIN_WINDOW_S, "pairs": worst[:50]},
                          # A preference, never unmet: it gives way to every constraint.
                          unmet=False,
                          reason="")
