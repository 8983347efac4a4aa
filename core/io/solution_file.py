"""The solution file: solved tracks and what they cost, typed and as JSON (``docs/solve.md``).

:class:`Solution` (one :class:`ActorSolution` of numpy arrays per actor) is a
solved animation in memory; ``Solution.to_dict`` gives the file's JSON object,
:func:`write_solution` writes it atomically and :func:`load_solution` reads and
validates it; :func:`validate_track` is the rule for one actor's track that
every reader of a track (this file, the Blender keys, the bake) checks. The
format knows nothing of the search that made it:
:func:`core.search.solve.solution_from_result` builds a Solution from a solve.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import VideoSpritesError
from .atomic import atomic_write_json
from .json_files import read_json

__all__ = ["SOLUTION_FORMAT", "SOLUTION_VERSION", "ActorSolution", "Solution", "load_solution", "write_solution",
           "validate_track", "jsonable"]

SOLUTION_FORMAT = "video-sprites-solution"
SOLUTION_VERSION = 1


@dataclass(eq=False)
class ActorSolution:
    """One actor's solved track: per output step, numpy arrays of equal length ``n``.

    Attributes
    ----------
    name : str
    library : str
        How the library is named in the solution (its folder by default).
    library_index : int
        Index of the library in the solve's libraries.
    frames : ndarray of int64, (n,)
        Output frame of each step (consecutive).
    sprites : ndarray of int64, (n,)
        Sprite played at each step.
    positions : ndarray of float64, (n, 2)
        Ground position ``p_t``, metres.
    velocities : ndarray of float64, (n, 2)
        Velocity ``v_t``, metres per frame.
    mirrored : ndarray of bool, (n,)
        Whether the sprite is a mirrored copy.
    jumps : dict, optional
        How often and how visibly the track jumps
        (:func:`core.costs.smoothness.jump_stats`: ``jumps``, ``jumps_per_second``,
        ``close_jumps``, ``shortest_gap``, ``repeats``, ``moving_repeats``,
        ``mean_cost``, ``mean_jump_cost``, ``typical_jump_cost``,
        ``natural_fraction``); the solution's ``"jumps"`` block. Derived from
        the sprites and the library, so not compared by ``==``; ``None`` when
        read from a file without it.
    """

    name: str
    library: str
    library_index: int
    frames: np.ndarray
    sprites: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    mirrored: np.ndarray
    jumps: dict = None

    @property
    def first_frame(self):
        """Output frame of the first step."""
        return int(self.frames[0])

    @property
    def length(self):
        """Number of steps."""
        return int(len(self.frames))

    def __eq__(self, other):
        if not isinstance(other, ActorSolution):
            return NotImplemented
        return (self.name, self.library, self.library_index) == (other.name, other.library, other.library_index) \
            and all(np.array_equal(getattr(self, k), getattr(other, k))
                    for k in ("frames", "sprites", "positions", "velocities", "mirrored"))

    def to_dict(self):
        """This actor's entry of the solution JSON."""
        frames = [{"frame": f, "sprite": s, "position": p, "velocity": v, "mirrored": m}
                  for f, s, p, v, m in zip(self.frames.tolist(), self.sprites.tolist(), self.positions.tolist(),
                                           self.velocities.tolist(), self.mirrored.tolist())]
        out = {"name": self.name, "library": self.library, "library_index": self.library_index,
               "first_frame": self.first_frame, "length": self.length, "frames": frames}
        if self.jumps is not None:
            out["jumps"] = jsonable(self.jumps)
        return out


@dataclass
class Solution:
    """A solved animation: the tracks and what they cost (the solution file, typed).

    Attributes
    ----------
    fps : float
    seed : int
    method : str
    total_cost : float
    actors : list of ActorSolution
    costs : list of dict
        One row per actor's smoothness and per constraint (``CostModel.breakdown``),
        each with the constraint's index and ``id``.
    unmet : list of str
    history : list of [float, int, float]
        ``[seconds, try, total cost]``.
    stats : dict
    """

    fps: float
    seed: int
    method: str
    total_cost: float
    actors: list
    costs: list = field(default_factory=list)
    unmet: list = field(default_factory=list)
    history: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)

    def actor(self, name):
        """The track of the actor called ``name``."""
        for a in self.actors:
            if a.name == name:
                return a
        raise VideoSpritesError(f"the solution has no actor {name!r} "
                                f"(its actors: {', '.join(repr(a.name) for a in self.actors)})", actor=name)

    def to_dict(self):
        """The solution JSON object (``docs/solve.md``)."""
        return {"format": SOLUTION_FORMAT, "version": SOLUTION_VERSION, "fps": self.fps, "seed": self.seed,
                "method": self.method, "total_cost": self.total_cost, "actors": [a.to_dict() for a in self.actors],
                "costs": self.costs, "unmet": self.unmet, "history": self.history, "stats": self.stats}

    @classmethod
    def from_dict(cls, d, source="solution"):
        """Validate a solution JSON object and type it.

        Parameters
        ----------
        d : dict
        source : str
            Names the solution in errors (its file).

        Raises
        ------
        VideoSpritesError
            Naming ``source``, the actor and the key at fault.
        """
        return _parse_solution(d, source)


def validate_track(name, frames, sprites, positions=None, sprite_count=None, library=None, source=None):
    """Check one actor's solved track and return it as arrays.

    The rule for a track wherever one is read: at least one step; one sprite
    (and one ground position, when given) per step; consecutive output
    frames; sprites that exist (non-negative, and fewer than
    ``sprite_count`` when given); finite positions.

    Parameters
    ----------
    name : str
        The actor, named in messages and in the error's ``actor``.
    frames, sprites : array_like of int, (n,)
    positions : array_like of float, (n, 2), optional
    sprite_count : int, optional
        Sprites in the actor's library.
    library : str, optional
        How messages name that library (its folder).
    source : str, optional
        The solution's file (or text): messages start ``solution SOURCE:``
        and the error's ``path`` is it.

    Returns
    -------
    frames, sprites : ndarray of int64, (n,)
    positions : ndarray of float64, (n, 2), or None
        None when no positions were given.

    Raises
    ------
    VideoSpritesError
        ``actor 'NAME': ...`` saying what is wrong and at which step.
    """
    head = f"actor {name!r}: " if source is None else f"solution {source}: actor {name!r}: "

    def fail(msg):
        raise VideoSpritesError(head + msg, actor=name, path=source)

    frames = np.asarray(frames, np.int64).ravel()
    sprites = np.asarray(sprites, np.int64).ravel()
    n = frames.size
    if positions is not None:
        positions = np.asarray(positions, np.float64)
    if sprites.shape != (n,) or (positions is not None and positions.shape != (n, 2)):
        shape = "" if positions is None else f" and positions of shape {positions.shape}"
        fail(f"the solved track has {n} frames, {sprites.size} sprites{shape}: it needs one sprite"
             + ("" if positions is None else " and one [x, y] position") + " per frame")
    if n == 0:
        fail("the solved track has no frames")
    steps = np.diff(frames)
    bad = np.nonzero(steps != 1)[0]
    if bad.size:
        i = int(bad[0])
        a, b = int(frames[i]), int(frames[i + 1])
        how = "do not increase" if b <= a else "are not consecutive"
        fail(f"steps {i} and {i + 1} are at frames {a} and {b}: frames must be consecutive, and {a} and {b} {how}")
    if np.any(sprites < 0):
        k = int(np.argmax(sprites < 0))
        fail(f"step {k}: 'sprite' must be non-negative, got {int(sprites[k])}")
    if sprite_count is not None and sprites.max() >= sprite_count:
        k = int(np.argmax(sprites))
        lib = "its library" if library is None else f"library {library}"
        fail(f"the solution plays sprite {int(sprites[k])} (step {k}), but {lib} holds {sprite_count}; solve again")
    if positions is not None and not np.all(np.isfinite(positions)):
        k = int(np.argmax(~np.all(np.isfinite(positions), axis=1)))
        fail(f"step {k}: the position {positions[k].tolist()} is not finite")
    return frames, sprites, positions


class _Bad:
    """Error messages for one part of a solution."""

    def __init__(self, source, where="", actor=None):
        self.source, self.where, self.actor = source, where, actor

    def fail(self, msg):
        raise VideoSpritesError(f"solution {self.source}: {self.where}{msg}", path=self.source, actor=self.actor)

    def get(self, d, key, kinds, what, default=None, required=True):
        if key not in d:
            if required:
                self.fail(f"'{key}' is missing")
            return default
        v = d[key]
        if isinstance(v, bool) and bool not in kinds or not isinstance(v, kinds):
            self.fail(f"'{key}' must be {what}, got {v!r}")
        return v


def _parse_solution(d, source):
    top = _Bad(source)
    if not isinstance(d, dict):
        top.fail("the top level must be an object")
    if d.get("format") != SOLUTION_FORMAT:
        top.fail(f"not a solution file ('format' is {d.get('format')!r}, not {SOLUTION_FORMAT!r})")
    version = top.get(d, "version", (int,), "an integer")
    if version > SOLUTION_VERSION:
        top.fail(f"version {version} is newer than this add-on reads ({SOLUTION_VERSION})")
    fps = top.get(d, "fps", (int, float), "a frame rate")
    if not (math.isfinite(fps) and fps > 0):
        top.fail(f"'fps' must be positive, got {fps!r}")
    seed = top.get(d, "seed", (int,), "an integer", 0, required=False)
    method = top.get(d, "method", (str,), "a string", "", required=False)
    total = top.get(d, "total_cost", (int, float, type(None)), "a number")
    raw = top.get(d, "actors", (list,), "a list of actors")
    if not raw:
        top.fail("'actors' is empty")
    actors, names = [], set()
    for i, a in enumerate(raw):
        actors.append(_parse_actor(a, i, names, source, top))
    costs = top.get(d, "costs", (list,), "a list", [], required=False)
    for k, c in enumerate(costs):
        if not isinstance(c, dict) or not isinstance(c.get("type"), str) or "cost" not in c:
            top.fail(f"costs row {k} must be an object with 'type' and 'cost'")
    unmet = top.get(d, "unmet", (list,), "a list", [], required=False)
    if not all(isinstance(u, str) for u in unmet):
        top.fail("'unmet' must be a list of strings")
    history = top.get(d, "history", (list,), "a list", [], required=False)
    for k, h in enumerate(history):
        if not (isinstance(h, list) and len(h) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in h)):
            top.fail(f"history entry {k} must be [seconds, try, cost], got {h!r}")
    stats = top.get(d, "stats", (dict,), "an object", {}, required=False)
    return Solution(fps=fps, seed=seed, method=method, total_cost=total, actors=actors, costs=costs, unmet=unmet,
                    history=history, stats=stats)


def _parse_actor(a, i, names, source, top):
    """One actor's entry of a solution file, checked, as an :class:`ActorSolution`."""
    if not isinstance(a, dict):
        top.fail(f"actor {i} must be an object")
    name = _Bad(source, f"actor {i}: ").get(a, "name", (str,), "a name")
    if not name:
        top.fail(f"actor {i}: 'name' is empty")
    bad = _Bad(source, f"actor {name!r}: ", actor=name)
    if name in names:
        bad.fail("two actors have this name")
    names.add(name)
    lib = bad.get(a, "library", (str,), "a library path")
    li = bad.get(a, "library_index", (int,), "a library index")
    if li < 0:
        bad.fail(f"'library_index' must be non-negative, got {li}")
    first = bad.get(a, "first_frame", (int,), "an output frame")
    frames = bad.get(a, "frames", (list,), "a list of steps")
    if not frames:
        bad.fail("'frames' is empty")
    n = bad.get(a, "length", (int,), "a number of steps", len(frames), required=False)
    if n != len(frames):
        bad.fail(f"'length' is {n} but there are {len(frames)} frames")
    cols = {"frame": [], "sprite": [], "position": [], "velocity": [], "mirrored": []}
    for t, f in enumerate(frames):
        step = _Bad(source, f"actor {name!r}, step {t}: ", actor=name)
        if not isinstance(f, dict):
            step.fail("must be an object")
        cols["frame"].append(step.get(f, "frame", (int,), "an output frame"))
        cols["sprite"].append(step.get(f, "sprite", (int,), "a sprite index"))
        for key in ("position", "velocity"):
            v = step.get(f, key, (list,), "[x, y]")
            if len(v) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                      and math.isfinite(x) for x in v):
                step.fail(f"'{key}' must be [x, y] (finite numbers), got {v!r}")
            cols[key].append(v)
        cols["mirrored"].append(step.get(f, "mirrored", (bool,), "true or false"))
    fr, sprites, positions = validate_track(name, cols["frame"], cols["sprite"], cols["position"], source=source)
    if fr[0] != first:
        bad.fail(f"'first_frame' is {first} but the first step is at frame {int(fr[0])}")
    jumps = bad.get(a, "jumps", (dict,), "an object", None, required=False)
    if jumps is not None:
        for key, v in jumps.items():
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                bad.fail(f"'jumps' entry {key!r} must be a number or null, got {v!r}")
    return ActorSolution(name, lib, li, fr, sprites, positions, np.asarray(cols["velocity"], np.float64),
                         np.asarray(cols["mirrored"], bool), jumps)


def load_solution(path):
    """Read and validate a solution file.

    Raises
    ------
    VideoSpritesError
        When the file is missing, not JSON, or not a valid solution (naming
        the actor and key).
    """
    return Solution.from_dict(read_json(path, "solution"), source=str(path))


def jsonable(obj):
    """``obj`` with numpy scalars as Python numbers and non-finite floats as None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_solution(path, solution):
    """Write a solution dict as JSON, atomically."""
    atomic_write_json(path, solution)
