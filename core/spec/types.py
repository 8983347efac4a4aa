"""The animation spec, typed: actors and the constraints of Section 5 as frozen dataclasses.

:func:`core.spec.parse.parse_spec` makes them from a JSON spec, checked; the
cost terms (:mod:`core.costs`) read them. Times are output frames, windows
half-open ``[start, end)``, positions metres on the ground plane.
"""

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ActorSpec", "LocationSpec", "PathSpec", "CollisionSpec", "FrameSpec", "LengthSpec",
           "SpeedSpec", "HoldSpec", "AnimationSpec", "OPTIMIZER_DEFAULTS", "INIT_CHOICES"]


@dataclass(frozen=True)
class ActorSpec:
    """One sprite actor.

    Attributes
    ----------
    name : str
    library : int
        Index into the libraries given to the solver.
    fixed : {"start", "end"}
        Which end of the sequence has a fixed position.
    position : tuple of float
        That position, metres.
    anchor_frame : int
        Output frame of the first step (fixed start) or of the last step (fixed end).
    length, min_length, max_length : int
        Initial, smallest and largest sequence length in frames.
    start_sprite, end_sprite : int or None
        Sprites the sequence must start or end with.
    smoothness : float
        Weight of the transition (smoothness) cost.
    """

    name: str
    library: int
    fixed: str
    position: tuple
    anchor_frame: int
    length: int
    min_length: int
    max_length: int
    start_sprite: object = None
    end_sprite: object = None
    smoothness: float = 1.0

    @property
    def frame_range(self):
        """Output frames ``[lo, hi)`` the actor can occupy at any allowed length."""
        if self.fixed == "start":
            return self.anchor_frame, self.anchor_frame + self.max_length
        return self.anchor_frame - self.max_length + 1, self.anchor_frame + 1


@dataclass(frozen=True)
class LocationSpec:
    """Eq. 7, ``gamma * |p - p_target|^2`` per step of the window.

    The target is fixed (``target``), a track of ``(frame, x, y)`` keys
    interpolated linearly (``track``), or another actor's position plus
    ``offset`` (``relative_to``; ``offset_frame`` ``"heading"`` turns the offset
    with that actor's direction of motion, x ahead and y to the left).
    ``in_step``: a follower that starts as a copy of its leader's sequence
    copies it frame for frame (walks in step) instead of from half a second in
    (:func:`core.search.replacement.copy_followers`).
    """

    index: int
    actor: int
    strength: float
    window: object
    target: object = None
    track: object = None
    relative_to: object = None
    offset: tuple = (0.0, 0.0)
    offset_frame: str = "world"
    tolerance: float = 0.1
    in_step: bool = False
    type: str = "location"
    id: object = None


@dataclass(frozen=True)
class PathSpec:
    """Eq. 8 along a polyline, plus the last-frame penalty for path not yet reached."""

    index: int
    actor: int
    points: np.ndarray
    angle_strength: float
    distance_strength: float
    remaining_strength: float
    window: object
    tolerance: float = 0.1
    type: str = "path"
    id: object = None


@dataclass(frozen=True)
class CollisionSpec:
    """Eq. 9, ``mu * max(d_min - |p1 - p2|, 0)`` for every pair of ``actors``."""

    index: int
    actors: tuple
    d_min: float
    strength: float
    type: str = "collision"
    id: object = None


@dataclass(frozen=True)
class FrameSpec:
    """Eq. 10, ``lambda`` per step of the window whose sprite is outside the tagged group."""

    index: int
    actor: int
    tags: tuple
    strength: float
    window: object
    min_fraction: float = 0.9
    type: str = "frame"
    id: object = None


@dataclass(frozen=True)
class LengthSpec:
    """``strength * max(L - n, 0)``: penalizes sequences shorter than ``min_length``."""

    index: int
    actor: int
    min_length: int
    strength: float
    type: str = "length"
    id: object = None


@dataclass(frozen=True)
class SpeedSpec:
    """``strength * max(1 - |v| / v_ref, 0)`` per step: favours fast sprites."""

    index: int
    actor: int
    strength: float
    reference_speed: object = None
    type: str = "speed"
    id: object = None


@dataclass(frozen=True)
class HoldSpec:
    """Stay within ``radius`` of the position at the window's start, preferring sprites that move little.

    Per step of the window: ``strength * max(|p - p_start| - radius, 0)^2 +
    speed_strength * |v|^2`` (metres, metres per second), ``p_start`` the
    actor's position at the window's first frame. ``note`` says what the
    hold took from a path of the same actor over the same frames (see
    :func:`core.spec.parse.parse_spec`), empty when nothing.
    """

    index: int
    actor: int
    window: tuple
    radius: float
    strength: float = 1000.0
    speed_strength: float = 1.0
    note: str = ""
    type: str = "hold"
    id: object = None


#: the optimizer's starts (``"init"``), the default first
INIT_CHOICES = ("auto", "both", "beam", "random", "reach")

OPTIMIZER_DEFAULTS = {
    "method": "replace",      # or "beam"
    "init": "auto",           # "beam", "random", "both" (optimize from each, keep the better),
                              # "reach" (beam, with each path walked by core.search.reach.reach_search),
                              # or "auto": "reach" under a time limit or tries when some actor has a
                              # path it can walk, else "both" (a converged solve walks unmet paths)
    "n_nearest": 200,         # N, the size of F(i) and B(i)
    "patience": 3000,         # failed tries in a row (per actor) that end the search
    "max_iterations": None,   # tries in all
    "time_limit": None,       # seconds
    "turn": 100,              # tries per actor before the next actor's turn
    "beam_width": 32,         # for the "beam" method
    "init_width": 8,          # beam width of the initial sequences
    "follower_width": 64,     # beam width that starts formation followers once their leaders settled
    "reach_width": 400,       # sequences the reach search keeps per stretch of the path (core.search.reach)
    "variety": 2.0,           # no twins: strength of core.costs.variety (actors of one library out of step); 0 off
}


@dataclass(frozen=True)
class AnimationSpec:
    """A parsed, validated animation spec."""

    fps: float
    actors: tuple
    constraints: tuple
    seed: int = 0
    optimizer: dict = field(default_factory=lambda: dict(OPTIMIZER_DEFAULTS))

    def actor_index(self, name):
        for i, a in enumerate(self.actors):
            if a.name == name:
                return i
        raise KeyError(name)
