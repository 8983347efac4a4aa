"""The animation spec: actors and their constraints, parsed from JSON into dataclasses.

See ``docs/solve.md`` for the format. Every time in a spec is in the spec's
``time_unit`` (``"frames"``, the default, or ``"seconds"``), converted here to
output frames at ``fps`` (the libraries' frame rate unless the spec says).
Windows are half-open ``[start, end)``. Positions are metres on the ground
plane; speeds are metres per second.

Validation happens here, before anything is computed; every error is a
:class:`~core.errors.SpecError` naming the actor or constraint, such as
``actor 'hamster', constraint 2 (path): path needs at least 2 points``, with
the same in fields (``actor``, ``constraint``, ``constraint_id``) for front
ends that point at the row at fault. A constraint may carry an ``"id"`` (a
non-empty string, e.g. Blender's constraint row id): it is kept on the parsed
constraint and echoed in the solution's cost rows.
"""

import dataclasses
import math
import os

import numpy as np

from ..errors import SpecError
from ..io.json_files import read_json
from .types import (
    INIT_CHOICES,
    OPTIMIZER_DEFAULTS,
    ActorSpec,
    AnimationSpec,
    CollisionSpec,
    FrameSpec,
    HoldSpec,
    LengthSpec,
    LocationSpec,
    PathSpec,
    SpeedSpec,
)

__all__ = ["CONSTRAINT_TYPES", "parse_spec", "load_spec_json", "library_refs", "follow_loop"]


_ACTOR_KEYS = {"name", "library", "start", "end", "start_frame", "end_frame", "length", "min_length",
               "max_length", "start_sprite", "end_sprite", "smoothness"}
_KEYS = {
    "location": {"type", "actor", "strength", "window", "at", "target", "track", "relative_to", "offset",
                 "offset_frame", "tolerance", "in_step"},
    "path": {"type", "actor", "points", "angle_strength", "distance_strength", "remaining_strength",
             "window", "tolerance"},
    "collision": {"type", "actors", "group", "d_min", "strength"},
    "frame": {"type", "actor", "tags", "tag", "strength", "window", "min_fraction"},
    "length": {"type", "actor", "min_length", "strength"},
    "speed": {"type", "actor", "strength", "reference_speed"},
    "hold": {"type", "actor", "window", "radius", "strength", "speed_strength"},
}
CONSTRAINT_TYPES = tuple(_KEYS)
for _k in _KEYS.values():
    _k.add("id")  # every constraint may carry an id (Blender: its row's uid), echoed in the solution


class _Ctx:
    """Where we are in the spec, for error messages and the :class:`SpecError` fields."""

    def __init__(self, what, actor=None, constraint=None, constraint_id=None):
        self.what = what
        self.actor = actor
        self.constraint = constraint
        self.constraint_id = constraint_id

    def fail(self, msg):
        raise SpecError(f"{self.what}: {msg}", actor=self.actor, constraint=self.constraint,
                        constraint_id=self.constraint_id)

    def number(self, obj, key, default=None, minimum=None, positive=False, required=False):
        if key not in obj or obj[key] is None:
            if required:
                self.fail(f"'{key}' is required")
            return default
        v = obj[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(f"'{key}' must be a finite number, got {v!r}")
        if positive and v <= 0:
            self.fail(f"'{key}' must be positive, got {v}")
        if minimum is not None and v < minimum:
            kind = "non-negative" if minimum == 0 else f"at least {minimum}"
            self.fail(f"'{key}' must be {kind}, got {v}")
        return float(v)

    def point(self, v, key):
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            self.fail(f"'{key}' must be [x, y] in metres, got {v!r}")
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            self.fail(f"'{key}' must be [x, y] in metres, got {v!r}")
        return (float(a[0]), float(a[1]))

    def strength(self, obj, key="strength", default=1.0):
        return self.number(obj, key, default=default, minimum=0)


def load_spec_json(path):
    """Read a spec file as a dict, with a clear error when it is missing or not JSON."""
    return read_json(path, "spec", error=SpecError)


def library_refs(data, base_dir=None):
    """Each actor's library reference: an int index or an absolute path.

    Lets a caller open the libraries (and learn their frame rate) before
    :func:`parse_spec`.
    """
    actors = data.get("actors")
    if not isinstance(actors, list) or not actors:
        raise SpecError("spec: 'actors' must be a non-empty list")
    refs = []
    for i, a in enumerate(actors):
        name = a.get("name", f"#{i}") if isinstance(a, dict) else f"#{i}"
        if not isinstance(a, dict):
            raise SpecError(f"actor {i}: must be an object")
        ref = a.get("library", 0)
        if isinstance(ref, bool) or not isinstance(ref, (int, str)):
            raise SpecError(f"actor {name!r}: 'library' must be an index into the libraries or a path",
                            actor=name if isinstance(name, str) else None)
        if isinstance(ref, str):
            ref = os.path.abspath(os.path.join(base_dir or ".", ref))
        refs.append(ref)
    return refs


def parse_spec(data, fps=None, library_count=None, library_tags=None, seed=None):
    """Validate a spec dict and turn it into an :class:`AnimationSpec`.

    Parameters
    ----------
    data : dict
        The JSON object. Actor ``library`` entries must already be indices
        (:func:`core.spec.resolve.resolve_spec` turns paths into indices and opens
        the libraries; see also :func:`library_refs`).
    fps : float, optional
        Output frame rate (the libraries'); the spec's ``fps`` wins when given.
    library_count : int, optional
        Number of libraries, to check actor library indices.
    library_tags : list of set of str, optional
        Tag names of each library, to check frame constraints.
    seed : int, optional
        Overrides the spec's ``seed``.

    Returns
    -------
    AnimationSpec

    Raises
    ------
    SpecError
        Naming the actor or constraint at fault, in the message and in the
        fields ``actor`` (name), ``constraint`` (index) and ``constraint_id``;
        also for formation followers that follow each other in a loop
        (:func:`follow_loop`), naming the actors of the loop.
    """
    top = _Ctx("spec")
    if not isinstance(data, dict):
        top.fail("the top level must be an object")
    unknown = set(data) - {"time_unit", "fps", "seed", "actors", "constraints", "optimizer", "comment"}
    if unknown:
        top.fail(f"unknown keys {sorted(unknown)}")
    fps = top.number(data, "fps", default=fps, positive=True)
    if fps is None:
        top.fail("no frame rate: give 'fps' or a library")
    unit = data.get("time_unit", "frames")
    if unit not in ("frames", "seconds"):
        top.fail(f"'time_unit' must be 'frames' or 'seconds', got {unit!r}")
    parser = _SpecParser(unit, fps if unit == "seconds" else 1.0, library_count, library_tags)
    actors_raw = data.get("actors")
    if not isinstance(actors_raw, list) or not actors_raw:
        top.fail("'actors' must be a non-empty list")
    for i, a in enumerate(actors_raw):
        parser.actor(i, a)
    cons_raw = data.get("constraints", [])
    if not isinstance(cons_raw, list):
        top.fail("'constraints' must be a list")
    cons = [parser.constraint(k, c) for k, c in enumerate(cons_raw)]
    cons = _hold_over_paths(cons, parser.actors)
    _refuse_follow_loops(cons, parser.actors)
    opt = _optimizer(data.get("optimizer", {}), top)
    s = data.get("seed", 0) if seed is None else seed
    if isinstance(s, bool) or not isinstance(s, int) or s < 0:
        top.fail(f"'seed' must be a non-negative integer, got {s!r}")
    return AnimationSpec(float(fps), tuple(parser.actors), tuple(cons), int(s), opt)


def _optimizer(raw_opt, top):
    """The optimizer options: the defaults, with the spec's checked on top."""
    opt = dict(OPTIMIZER_DEFAULTS)
    if not isinstance(raw_opt, dict):
        top.fail("'optimizer' must be an object")
    octx = _Ctx("spec optimizer")
    for key, v in raw_opt.items():
        if key not in opt:
            octx.fail(f"unknown option {key!r} (known: {', '.join(opt)})")
        if key in ("method", "init"):
            allowed = ("replace", "beam") if key == "method" else INIT_CHOICES
            if v not in allowed:
                octx.fail(f"'{key}' must be one of {allowed}, got {v!r}")
            opt[key] = v
        elif key == "time_limit":
            opt[key] = octx.number(raw_opt, key, None, positive=True)
        elif key == "variety":
            opt[key] = octx.number(raw_opt, key, opt[key], minimum=0)
        else:
            val = octx.number(raw_opt, key, None, positive=True)
            opt[key] = None if val is None else int(val)
    if opt["n_nearest"] is not None and opt["n_nearest"] < 2:
        octx.fail("'n_nearest' must be at least 2")
    return opt


class _SpecParser:
    """Actors and constraints of one spec, parsed in order: each constraint sees the actors."""

    def __init__(self, unit, scale, library_count, library_tags):
        self.unit, self.scale = unit, scale
        self.library_count, self.library_tags = library_count, library_tags
        self.actors = []
        self.names = {}

    def frames(self, ctx, v, key):
        """A time of the spec's unit in frames."""
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            ctx.fail(f"'{key}' must be a time in {self.unit}, got {v!r}")
        return int(round(v * self.scale))

    def actor(self, i, a):
        frames, library_count = self.frames, self.library_count
        if not isinstance(a, dict):
            _Ctx("spec").fail(f"actor {i} must be an object")
        name = a.get("name")
        if not isinstance(name, str) or not name:
            _Ctx("spec").fail(f"actor {i} needs a 'name'")
        ctx = _Ctx(f"actor {name!r}", actor=name)
        if name in self.names:
            ctx.fail("two actors have this name")
        bad = set(a) - _ACTOR_KEYS
        if bad:
            ctx.fail(f"unknown keys {sorted(bad)}")
        lib = a.get("library", 0)
        if isinstance(lib, bool) or not isinstance(lib, int):
            ctx.fail(f"'library' must be an index into the libraries, got {lib!r}")
        if lib < 0 or (library_count is not None and lib >= library_count):
            ctx.fail(f"names library {lib}, but {library_count or 0} "
                     f"librar{'y was' if library_count == 1 else 'ies were'} given")
        if ("start" in a) == ("end" in a):
            ctx.fail("give exactly one of 'start' (fixed start position) or 'end' (fixed end position)")
        fixed = "start" if "start" in a else "end"
        pos = ctx.point(a[fixed], fixed)
        if "length" not in a:
            ctx.fail("'length' is required")
        length = frames(ctx, a["length"], "length")
        if length < 2:
            ctx.fail(f"'length' must be at least 2 frames, got {length}")
        lo = frames(ctx, a["min_length"], "min_length") if "min_length" in a else length
        hi = frames(ctx, a["max_length"], "max_length") if "max_length" in a else length
        if lo < 2 or hi < lo or not lo <= length <= hi:
            ctx.fail(f"lengths must satisfy 2 <= min_length <= length <= max_length, got {lo}, {length}, {hi}")
        start_frame = frames(ctx, a.get("start_frame", 0), "start_frame")
        if fixed == "start":
            if "end_frame" in a:
                ctx.fail("'end_frame' goes with a fixed 'end' position; use 'start_frame'")
            anchor = start_frame
        else:
            anchor = frames(ctx, a["end_frame"], "end_frame") if "end_frame" in a else start_frame + length - 1
        sprites = {}
        for key in ("start_sprite", "end_sprite"):
            v = a.get(key)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
                ctx.fail(f"'{key}' must be a sprite index, got {v!r}")
            sprites[key] = v
        if sprites["start_sprite"] is not None and sprites["end_sprite"] is not None:
            ctx.fail("give at most one of 'start_sprite' and 'end_sprite'")
        smooth = ctx.number(a, "smoothness", default=1.0, minimum=0)
        self.names[name] = i
        self.actors.append(ActorSpec(name, lib, fixed, pos, anchor, length, lo, hi, sprites["start_sprite"],
                                     sprites["end_sprite"], smooth))

    def actor_of(self, ctx, c, key="actor"):
        n = c.get(key)
        if n not in self.names:
            ctx.fail(f"'{key}' must name an actor of the spec, got {n!r}")
        return self.names[n]

    def window(self, ctx, c, actor, allow_at=False):
        lo, hi = actor.frame_range
        if allow_at and "at" in c:
            if "window" in c:
                ctx.fail("give 'at' or 'window', not both")
            g = self.frames(ctx, c["at"], "at")
            w = (g, g + 1)
        elif c.get("window") is None:
            return None
        else:
            v = c["window"]
            if not isinstance(v, (list, tuple)) or len(v) != 2:
                ctx.fail(f"'window' must be [start, end] in {self.unit}, got {v!r}")
            w = (self.frames(ctx, v[0], "window"), self.frames(ctx, v[1], "window"))
        if w[1] <= w[0]:
            ctx.fail(f"window [{w[0]}, {w[1]}) frames is empty")
        if w[0] < lo or w[1] > hi:
            ctx.fail(f"window [{w[0]}, {w[1]}) frames lies outside actor {actor.name!r}'s frames [{lo}, {hi})")
        return w

    def constraint(self, k, c):
        if not isinstance(c, dict):
            _Ctx("spec", constraint=k).fail(f"constraint {k} must be an object")
        t = c.get("type")
        who = c.get("actor")
        who = who if isinstance(who, str) else None
        cid = c.get("id")
        prefix = f"actor {who!r}, constraint {k}" if who is not None else f"constraint {k}"
        where = {"actor": who, "constraint": k, "constraint_id": cid if isinstance(cid, str) and cid else None}
        if t not in _KEYS:
            _Ctx(prefix, **where).fail(f"unknown constraint type {t!r} (known: {', '.join(CONSTRAINT_TYPES)})")
        ctx = _Ctx(f"{prefix} ({t})", **where)
        if "id" in c and where["constraint_id"] is None:
            ctx.fail(f"'id' must be a non-empty string, got {cid!r}")
        cid = where["constraint_id"]
        bad = set(c) - _KEYS[t]
        if bad:
            ctx.fail(f"unknown keys {sorted(bad)}")
        if t == "collision":
            return _collision(ctx, c, k, self.names, self.actors, cid)
        ai = self.actor_of(ctx, c)
        return getattr(self, "_" + t)(ctx, c, k, ai, self.actors[ai], cid)

    def _location(self, ctx, c, k, ai, actor, cid):
        given = [key for key in ("target", "track", "relative_to") if key in c]
        if len(given) != 1:
            ctx.fail("give exactly one of 'target', 'track' or 'relative_to'")
        target = track = rel = None
        offset = (0.0, 0.0)
        if "target" in c:
            target = ctx.point(c["target"], "target")
        elif "track" in c:
            track = self._track(ctx, c["track"])
        else:
            rel = self.actor_of(ctx, c, "relative_to")
            if rel == ai:
                ctx.fail("an actor cannot be relative to itself")
            offset = ctx.point(c.get("offset", [0.0, 0.0]), "offset")
        frame = c.get("offset_frame", "world")
        if frame not in ("world", "heading"):
            ctx.fail(f"'offset_frame' must be 'world' or 'heading', got {frame!r}")
        in_step = c.get("in_step", False)
        if not isinstance(in_step, bool):
            ctx.fail(f"'in_step' must be true or false, got {in_step!r}")
        return LocationSpec(k, ai, ctx.strength(c), self.window(ctx, c, actor, allow_at=True), target, track,
                            rel, offset, frame, ctx.number(c, "tolerance", 0.1, positive=True), in_step=in_step,
                            id=cid)

    def _track(self, ctx, tr):
        try:
            arr = np.asarray(tr, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.ndim != 2 or arr.shape[1] != 3 or len(arr) < 1 or not np.all(np.isfinite(arr)):
            ctx.fail("'track' must be a list of [time, x, y] keys")
        arr = arr.copy()
        arr[:, 0] = np.round(arr[:, 0] * self.scale)
        if np.any(np.diff(arr[:, 0]) <= 0):
            ctx.fail("'track' key times must increase")
        return arr

    def _path(self, ctx, c, k, ai, actor, cid):
        pts = c.get("points")
        try:
            arr = np.asarray(pts, dtype=np.float64) if pts is not None else np.zeros((0, 2))
        except (TypeError, ValueError):
            ctx.fail("'points' must be a list of [x, y]")
        if arr.size == 0 or arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2:
            ctx.fail("path needs at least 2 points")
        if not np.all(np.isfinite(arr)):
            ctx.fail("path points must be finite")
        seg = np.linalg.norm(np.diff(arr, axis=0), axis=1)
        if np.any(seg <= 1e-9):
            ctx.fail(f"path segment {int(np.argmin(seg))} has zero length (repeated point)")
        return PathSpec(k, ai, arr, ctx.strength(c, "angle_strength", 1.0),
                        ctx.strength(c, "distance_strength", 1000.0),
                        ctx.strength(c, "remaining_strength", 1000.0), self.window(ctx, c, actor),
                        ctx.number(c, "tolerance", 0.1, positive=True), id=cid)

    def _frame(self, ctx, c, k, ai, actor, cid):
        if ("tags" in c) == ("tag" in c):
            ctx.fail("give 'tag' or 'tags'")
        tags = c.get("tags", [c.get("tag")])
        if not isinstance(tags, list) or not tags or not all(isinstance(x, str) and x for x in tags):
            ctx.fail("'tags' must be a non-empty list of tag names")
        if self.library_tags is not None:
            known = self.library_tags[actor.library]
            missing = [x for x in tags if x not in known]
            if missing:
                ctx.fail(f"library {actor.library} has no sprites tagged {missing} "
                         f"(its tags: {sorted(known) or 'none'})")
        mf = ctx.number(c, "min_fraction", 0.9, minimum=0)
        if mf > 1:
            ctx.fail(f"'min_fraction' must be at most 1, got {mf}")
        return FrameSpec(k, ai, tuple(tags), ctx.strength(c), self.window(ctx, c, actor), mf, id=cid)

    def _length(self, ctx, c, k, ai, actor, cid):
        if "min_length" not in c:
            ctx.fail("'min_length' is required")
        n = self.frames(ctx, c["min_length"], "min_length")
        if n < 1:
            ctx.fail(f"'min_length' must be at least 1 frame, got {n}")
        return LengthSpec(k, ai, n, ctx.strength(c), id=cid)

    def _hold(self, ctx, c, k, ai, actor, cid):
        if c.get("window") is None:
            ctx.fail(f"'window' is required: [start, end] in {self.unit}, the frames to hold over")
        w = self.window(ctx, c, actor)
        if "radius" not in c or c["radius"] is None:
            ctx.fail("'radius' is required: how far, in metres, the actor may move while it holds")
        r = ctx.number(c, "radius")
        if r <= 0:
            ctx.fail(f"'radius' must be positive (metres), got {r:g}")
        return HoldSpec(k, ai, w, r, ctx.strength(c, default=1000.0), ctx.strength(c, "speed_strength", 1.0),
                        id=cid)

    def _speed(self, ctx, c, k, ai, actor, cid):
        return SpeedSpec(k, ai, ctx.strength(c), ctx.number(c, "reference_speed", None, positive=True), id=cid)


def _hold_over_paths(cons, actors):
    """Where a hold and a path of one actor share frames, the hold wins and the path is walked around it.

    A hold that covers the start of the path's window (the whole sequence for
    a path without one) moves that window's start to the hold's end: "hold,
    then walk the path". One that covers its end moves the window's end to the
    hold's start: "walk, then hold". A hold strictly inside a path's window, or
    over all of it, is refused (there is no one place to resume). The hold's
    ``note`` says what it took.
    """
    cons = list(cons)
    for j, h in enumerate(cons):
        if not isinstance(h, HoldSpec):
            continue
        notes = []
        for i, p in enumerate(cons):
            if not isinstance(p, PathSpec) or p.actor != h.actor:
                continue
            actor = actors[h.actor]
            pw = p.window if p.window is not None else actor.frame_range
            (h0, h1), (p0, p1) = h.window, pw
            if h1 <= p0 or p1 <= h0:
                continue
            what = (f"actor {actor.name!r}, constraint {h.index} (hold): its window [{h0}, {h1}) frames overlaps "
                    f"path constraint {p.index}'s [{p0}, {p1})")
            where = {"actor": actor.name, "constraint": h.index, "constraint_id": h.id}
            if h0 <= p0 and h1 >= p1:
                raise SpecError(f"{what} and covers all of it: nothing is left to walk; end the hold before "
                                f"frame {p1} or give the path a later window", **where)
            if h0 > p0 and h1 < p1:
                raise SpecError(f"{what} and lies inside it: a hold wins over a path, so there is no one place "
                                f"to resume; hold at the path's start or end, or split the path in two", **where)
            pw = (h1, p1) if h0 <= p0 else (p0, h0)
            cons[i] = dataclasses.replace(p, window=pw)
            notes.append(f"the hold wins over path constraint {p.index} in frames [{max(h0, p0)}, {min(h1, p1)}); "
                         f"the path is walked over [{pw[0]}, {pw[1]})")
        if notes:
            cons[j] = dataclasses.replace(h, note="; ".join(notes))
    return cons


def follow_loop(links):
    """The first loop of formation followers in ``links``, or None.

    A formation needs a leader that follows nobody: followers are solved
    after their leaders (:func:`core.search.replacement.formation_stages`),
    and in a loop nobody comes first. The search is depth first over the
    followers in name order, each one's links in the order given, so the same
    links name the same loop.

    Parameters
    ----------
    links : iterable of (str, str, object)
        ``(follower, leader, item)`` per formation link (a location
        constraint ``relative_to`` another actor); ``item`` is handed back.

    Returns
    -------
    (list of str, object) or None
        The loop's actors from the leader that closes it round to it again
        (``["a", "b", "a"]``: a follows b follows a), and the ``item`` of the
        link that closes it.
    """
    follows = {}
    for follower, leader, item in links:
        follows.setdefault(follower, []).append((leader, item))
    state = {}  # 1: on the current trail, 2: done
    for first in sorted(follows):
        if first in state:
            continue
        # An explicit stack rather than recursion: a long chain of followers stays within Python's limit.
        trail, stack = [first], [iter(follows[first])]
        state[first] = 1
        while stack:
            step = next(stack[-1], None)
            if step is None:
                state[trail.pop()] = 2
                stack.pop()
                continue
            leader, item = step
            if state.get(leader) == 1:
                return trail[trail.index(leader):] + [leader], item
            if leader not in state:
                state[leader] = 1
                trail.append(leader)
                stack.append(iter(follows.get(leader, ())))
    return None


def _refuse_follow_loops(cons, actors):
    links = [(actors[c.actor].name, actors[c.relative_to].name, c) for c in cons
             if isinstance(c, LocationSpec) and c.relative_to is not None]
    found = follow_loop(links)
    if found is None:
        return
    loop, c = found
    who = actors[c.actor].name
    text = " follows ".join(f"'{n}'" for n in loop)
    _Ctx(f"actor {who!r}, constraint {c.index} (location)", actor=who, constraint=c.index,
         constraint_id=c.id).fail(f"actors follow each other in a loop ({text}): a formation needs a leader that "
                                  "follows nobody; drop the 'relative_to' of one of these location constraints")


def _collision(ctx, c, k, names, actors, cid=None):
    if ("actors" in c) == ("group" in c):
        ctx.fail("give 'actors' (a pair) or 'group' (a list, or \"all\")")
    group = c.get("actors", c.get("group"))
    if group == "all":
        idx = tuple(range(len(actors)))
    else:
        if not isinstance(group, list) or not all(isinstance(x, str) for x in group):
            ctx.fail("'actors'/'group' must be a list of actor names")
        bad = [x for x in group if x not in names]
        if bad:
            ctx.fail(f"names no such actor {bad[0]!r}")
        idx = tuple(dict.fromkeys(names[x] for x in group))
    if len(idx) < 2:
        ctx.fail("needs at least two different actors")
    d = ctx.number(c, "d_min", required=True, positive=True)
    return CollisionSpec(k, idx, d, ctx.strength(c), id=cid)
