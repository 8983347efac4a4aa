"""The scene's actors and constraints as the spec dict that ``solve`` reads.

Everything is read from the evaluated scene at export time, so what the
artist sees is what the solver gets: curves are sampled in world space after
modifiers, parenting and animation, and projected onto the ground (world XY);
target objects are followed frame by frame; windows that open at a timeline
marker follow the marker. Times are scene frames (``"time_unit": "frames"``),
positions metres (Blender units) on the ground.

Nothing in the scene changes: frames are visited to evaluate animation, and
the current frame is put back afterwards, also when an error stops the export.
Every problem is a :class:`~core.errors.VideoSpritesError` naming the actor
(``.actor``) and the constraint row (``.constraint_id`` = the row's ``uid``).
"""

from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils.geometry import interpolate_bezier
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..core.errors import VideoSpritesError
from ..core.spec.parse import follow_loop
from .actors import delta_to_world
from .constraint_rows import label as _label
from .frame_rate import fmt_fps, rates_agree, scene_fps
from .libraries import actor_library, library_abspath

__all__ = ["SceneSpec", "spec_from_scene"]

# Ground points closer than this are one point (1 micrometre): a curve drawn
# straight up projects onto repeats of the same spot.
_SAME_POINT = 1e-6


@dataclass(frozen=True)
class SceneSpec:
    """An exported spec and the way back from it to the scene.

    Attributes
    ----------
    data : dict
        The spec (see ``docs/solve.md``); actors' ``library`` are absolute folders.
    objects : tuple of str
        The actor object names, in the spec's actor order.
    sources : dict
        Constraint ``id`` -> ``(object name, constraint name, kind)``, so that a
        cost row of the solution points back to its constraint row.
    warnings : tuple of str
        Things the export did that the artist may not expect (a curve with
        several splines, repeated constraint ids), one line each.
    """

    data: dict
    objects: tuple
    sources: dict
    warnings: tuple = field(default=())


def _fail(obj, con, message, **extra):
    """Raise the error for constraint row ``con`` of actor ``obj`` (or the actor, ``con`` None)."""
    if con is None:
        raise VideoSpritesError(f"actor {obj.name!r}: {message}", actor=obj.name, **extra)
    raise VideoSpritesError(f"actor {obj.name!r}, constraint {_label(con)!r}: {message}", actor=obj.name,
                            constraint_id=con.uid or None, **extra)


def _enabled(obj):
    return [c for c in obj.video_sprites_actor.constraints if c.enabled]


def _is_actor(obj):
    return obj is not None and obj.video_sprites_actor.is_actor


# --------------------------------------------------------------------------- actors


def _named_actors(scene, obj, con):
    """Actor objects that constraint ``con`` of ``obj`` names (checked: present, actors, not ``obj``)."""
    if con.kind == "FOLLOW":
        who = con.leader
        if who is None:
            _fail(obj, con, "it has no leader; pick the actor to follow")
        if who == obj:
            _fail(obj, con, "an actor cannot follow itself; pick another leader")
        return [_check_other(scene, obj, con, who, "leader")]
    if con.kind == "AVOID":
        if con.avoid_mode == "ACTOR":
            who = con.other
            if who is None:
                _fail(obj, con, "it names no actor to avoid; pick one")
            if who == obj:
                _fail(obj, con, "an actor cannot avoid itself; pick another actor")
            return [_check_other(scene, obj, con, who, "actor to avoid")]
        coll = con.collection
        if coll is None:
            _fail(obj, con, "it names no collection; pick the collection of actors to avoid")
        others = sorted((o for o in coll.all_objects if _is_actor(o) and o != obj and o.name in scene.objects),
                        key=lambda o: o.name)
        if not others:
            _fail(obj, con, f"collection {coll.name!r} holds no other sprite actor in this scene")
        return others
    return []


def _check_other(scene, obj, con, who, role):
    if who.name not in scene.objects:
        _fail(obj, con, f"its {role} {who.name!r} is not in this scene")
    if not _is_actor(who):
        _fail(obj, con, f"its {role} {who.name!r} is no longer a sprite actor")
    return who


def _choose_actors(scene, objects):
    """The exported actors, sorted by name: all of the scene's, or ``objects`` plus those they name."""
    if objects is None:
        chosen = {o.name: o for o in scene.objects if _is_actor(o)}
        if not chosen:
            raise VideoSpritesError("the scene has no sprite actor; add one first")
    else:
        chosen = {}
        for o in objects:
            if isinstance(o, str):
                name, o = o, scene.objects.get(o)
                if o is None:
                    raise VideoSpritesError(f"no object {name!r} in the scene", actor=name)
            if o.name not in scene.objects:
                raise VideoSpritesError(f"actor {o.name!r} is not in this scene", actor=o.name)
            if not _is_actor(o):
                raise VideoSpritesError(f"object {o.name!r} is not a sprite actor", actor=o.name)
            chosen[o.name] = o
        if not chosen:
            raise VideoSpritesError("no sprite actor chosen to solve")
    # Named actors bring their own constraints, which may name further actors.
    todo = list(chosen.values())
    while todo:
        obj = todo.pop()
        for con in _enabled(obj):
            for other in _named_actors(scene, obj, con):
                if other.name not in chosen:
                    chosen[other.name] = other
                    todo.append(other)
    return [chosen[n] for n in sorted(chosen)]


def _actor_frames(obj):
    """``(length, min_length, max_length, (lo, hi))``: frames the actor may occupy, half-open."""
    s = obj.video_sprites_actor
    length = s.frame_end - s.frame_start + 1
    if length < 2:
        _fail(obj, None, f"its End frame ({s.frame_end}) must come at least one frame after its Start "
                         f"({s.frame_start})")
    lo = s.min_length or length
    hi = s.max_length or length
    if lo > length:
        _fail(obj, None, f"Min Length {lo} is longer than its {length} frames from Start {s.frame_start} to End "
                         f"{s.frame_end}; lower Min Length or move End")
    if lo < 2:
        _fail(obj, None, f"Min Length {lo} must be at least 2 frames")
    if hi < length:
        _fail(obj, None, f"Max Length {hi} is shorter than its {length} frames from Start {s.frame_start} to End "
                         f"{s.frame_end}; raise Max Length (0 is the Start-End length) or move End")
    if s.fixed == "START":
        span = (s.frame_start, s.frame_start + hi)
    else:
        span = (s.frame_end - hi + 1, s.frame_end + 1)
    return length, lo, hi, span


# --------------------------------------------------------------------------- evaluation at frames


class _Frames:
    """Reads evaluated world data at scene frames, visiting each frame once.

    Requests are gathered first, then :meth:`run` steps through the frames in
    order and puts the scene's frame back, error or not. Frames are changed
    with ``frame_current`` plus a depsgraph update (not ``frame_set``), so
    frame-change handlers such as the sprite preview do not run per frame.
    """

    def __init__(self, scene, depsgraph):
        self.scene = scene
        self.depsgraph = depsgraph
        self.wanted = {}   # frame -> {(what, object name)}
        self.got = {}      # (frame, what, object name) -> value

    def want(self, frame, what, name):
        self.wanted.setdefault(int(frame), set()).add((what, name))

    def __getitem__(self, key):
        return self.got[key]

    def run(self):
        scene, dg = self.scene, self.depsgraph
        frame0, sub0 = scene.frame_current, scene.frame_subframe
        try:
            for k, frame in enumerate(sorted(self.wanted)):
                moved = scene.frame_current != frame or scene.frame_subframe != 0.0
                if moved:
                    scene.frame_current = frame
                    scene.frame_subframe = 0.0
                if moved or k == 0:  # also brings edits made since the depsgraph was last evaluated
                    dg.update()
                for what, name in sorted(self.wanted[frame]):
                    ev = scene.objects[name].evaluated_get(dg)
                    self.got[frame, what, name] = _READERS[what](ev, dg)
        finally:
            if scene.frame_current != frame0 or scene.frame_subframe != sub0:
                scene.frame_current = frame0
                scene.frame_subframe = sub0
                dg.update()


def _origin_xy(ev, dg):
    t = ev.matrix_world.translation
    return float(t.x), float(t.y)


def _anchor_xy(ev, dg):
    # The solve keys delta_location; the anchor is where the object stands without it.
    p = np.array(ev.matrix_world.translation) - delta_to_world(ev) @ np.array(ev.delta_location)
    return float(p[0]), float(p[1])


def _curve_lines(ev, dg):
    """``(lines, error)``: the evaluated curve's lines in world space as ``[(points (n, 3), cyclic)]``."""
    mesh = ev.to_mesh()
    if mesh is None:  # a curve without splines has no geometry at all
        ev.to_mesh_clear()
        return [], None
    try:
        nv, ne, nf = len(mesh.vertices), len(mesh.edges), len(mesh.polygons)
        co = np.empty(nv * 3, np.float64)
        mesh.vertices.foreach_get("co", co)
        edges = np.empty(ne * 2, np.int64)
        mesh.edges.foreach_get("vertices", edges)
    finally:
        ev.to_mesh_clear()
    mw = np.array(ev.matrix_world, dtype=np.float64)
    if nf:
        # Bevel or extrude turned the line into a surface: read the curve itself.
        return _spline_lines(ev, dg, mw)
    co = co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3]
    return _edge_chains(co, edges.reshape(-1, 2))


def _edge_chains(co, edges):
    """The lines of a mesh of edges, each walked in vertex order; ``(lines, error)``."""
    if len(edges) == 0:
        return [], None
    n = len(co)
    adj = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    adj = ((adj + adj.T) > 0).tocsr()
    degree = np.diff(adj.indptr)
    if degree.max() > 2:
        return [], "branches (a vertex joins more than two edges)"
    _, comp = connected_components(adj, directed=False)
    lines = []
    for c in dict.fromkeys(comp[np.unique(edges)]):
        members = np.nonzero(comp == c)[0]
        ends = members[degree[members] == 1]
        cyclic = len(ends) == 0
        start = int(ends.min() if len(ends) else members.min())
        order = [start]
        prev, here = -1, start
        while True:
            nbrs = [int(v) for v in adj.indices[adj.indptr[here]:adj.indptr[here + 1]] if v != prev]
            if not nbrs:
                break
            nxt = min(nbrs)
            if nxt == start:
                break
            order.append(nxt)
            prev, here = here, nxt
        lines.append((co[order], cyclic))
    return lines, None


def _spline_lines(ev, dg, mw):
    curve = ev.to_curve(dg, apply_modifiers=True)
    try:
        lines = []
        for spline in curve.splines:
            if spline.type == "BEZIER":
                pts = list(spline.bezier_points)
                segs = list(zip(pts[:-1], pts[1:])) + ([(pts[-1], pts[0])] if spline.use_cyclic_u and pts else [])
                out = [tuple(pts[0].co)] if pts else []
                for a, b in segs:
                    out += [tuple(v) for v in interpolate_bezier(a.co, a.handle_right, b.handle_left, b.co,
                                                                 spline.resolution_u + 1)[1:]]
                if spline.use_cyclic_u and len(out) > 1:
                    out.pop()  # the closing point is the first one again
            elif spline.type == "POLY":
                out = [tuple(p.co)[:3] for p in spline.points]
            else:
                return [], (f"{spline.type.title()} splines with Bevel or Extrude cannot be sampled; "
                            "set Geometry > Extrude and Bevel Depth to 0, or use a Bezier or Poly curve")
            if out:
                co = np.asarray(out, np.float64) @ mw[:3, :3].T + mw[:3, 3]
                lines.append((co, bool(spline.use_cyclic_u)))
        return lines, None
    finally:
        ev.to_curve_clear()


_READERS = {"origin": _origin_xy, "anchor": _anchor_xy, "curve": _curve_lines}


# --------------------------------------------------------------------------- constraints


def _window(scene, obj, con, fps, span):
    """The constraint's window ``[start, end)`` in frames, or None for the whole actor."""
    if con.window_mode == "NONE":
        return None
    if con.window_mode == "RANGE":
        # The panel's range is inclusive, like Blender's own frame ranges; the spec's is half-open.
        w = (con.frame_start, con.frame_end + 1)
        what = f"its window (frames {con.frame_start} to {con.frame_end})"
    else:
        if not con.marker:
            _fail(obj, con, "its window opens at a marker, but none is chosen; pick a timeline marker")
        marker = scene.timeline_markers.get(con.marker)
        if marker is None:
            _fail(obj, con, f"its window opens at marker {con.marker!r}, which is not on the timeline "
                            "(deleted or renamed?); pick another marker")
        w = (marker.frame, marker.frame + int(round(con.duration * fps)))
        what = f"its window (marker {con.marker!r} at frame {marker.frame}, for {con.duration:g} s)"
    if w[1] <= w[0]:
        _fail(obj, con, f"{what} is empty; make it at least one frame long")
    if w[0] < span[0] or w[1] > span[1]:
        _fail(obj, con, f"{what} reaches outside the actor's frames {span[0]} to {span[1] - 1}; "
                        "move the window or the actor's Start/End")
    return [int(w[0]), int(w[1])]


def _check_in_scene(scene, obj, con, target, role):
    if target is None:
        _fail(obj, con, f"its {role} was deleted; pick {'a curve' if role == 'curve' else 'one'}")
    if target.name not in scene.objects:
        _fail(obj, con, f"its {role} {target.name!r} is not in this scene; pick another")


class _Export:
    """One constraint row on its way into the spec: checked, then sampled, then written."""

    def __init__(self, obj, con, cid, entry, finish=None):
        self.obj, self.con, self.cid, self.entry, self.finish = obj, con, cid, entry, finish


def _constraint(scene, obj, con, fps, span, lib, item, frames):
    """The spec entry of one enabled row (without frame-sampled keys), and how to finish it."""
    base = {"actor": obj.name}
    kind = con.kind
    finish = None
    if kind == "PATH":
        _check_in_scene(scene, obj, con, con.curve, "curve")
        if con.curve.type != "CURVE":
            _fail(obj, con, f"its curve {con.curve.name!r} is a {con.curve.type.lower()} object, not a curve; "
                            "pick a curve")
        window = _window(scene, obj, con, fps, span)
        at = window[0] if window else obj.video_sprites_actor.frame_start
        frames.want(at, "curve", con.curve.name)
        entry = dict(base, type="path", angle_strength=con.angle_strength, distance_strength=con.distance_strength,
                     remaining_strength=con.remaining_strength, tolerance=con.tolerance)
        if window:
            entry["window"] = window
        name = con.curve.name

        def finish(entry, warnings):
            lines, problem = frames[at, "curve", name]
            if problem:
                _fail(obj, con, f"its curve {name!r} has {problem}")
            if not lines:
                _fail(obj, con, f"its curve {name!r} is empty (no points to walk); draw the path or pick another curve")
            if len(lines) > 1:
                warnings.append(f"actor {obj.name!r}, constraint {_label(con)!r}: curve {name!r} has {len(lines)} "
                                "splines; only the first is used")
            entry["points"] = _ground_points(obj, con, name, *lines[0])
    elif kind == "LOCATION":
        entry = dict(base, type="location", strength=con.strength, tolerance=con.tolerance)
        if con.target_mode == "POINT":
            if not span[0] <= con.at_frame < span[1]:
                _fail(obj, con, f"its At Frame {con.at_frame} lies outside the actor's frames {span[0]} to "
                                f"{span[1] - 1}")
            entry.update(target=[float(con.point[0]), float(con.point[1])], at=int(con.at_frame))
        else:
            _check_in_scene(scene, obj, con, con.target, "target object")
            window = _window(scene, obj, con, fps, span)
            if window:
                entry["window"] = window
            lo, hi = window or span
            name = con.target.name
            for f in range(lo, hi):
                frames.want(f, "origin", name)

            def finish(entry, warnings):
                track = np.array([[f, *frames[f, "origin", name]] for f in range(lo, hi)], np.float64)
                if np.all(np.abs(track[:, 1:] - track[0, 1:]) <= _SAME_POINT):
                    entry["target"] = [float(track[0, 1]), float(track[0, 2])]
                else:
                    entry["track"] = [[int(f), float(x), float(y)] for f, x, y in track]
    elif kind == "AVOID":
        others = _named_actors(scene, obj, con)
        entry = {"type": "collision", "actors": [obj.name] + [o.name for o in others], "d_min": con.d_min,
                 "strength": con.strength}
    elif kind == "FOLLOW":
        leader = _named_actors(scene, obj, con)[0]
        entry = dict(base, type="location", relative_to=leader.name,
                     offset=[float(con.offset[0]), float(con.offset[1])], offset_frame=con.offset_frame.lower(),
                     strength=con.strength, tolerance=con.tolerance)
        if con.in_step:
            entry["in_step"] = True
        window = _window(scene, obj, con, fps, span)
        if window:
            entry["window"] = window
    elif kind == "POSE":
        if not con.tag:
            _fail(obj, con, "it names no tag; pick a tag group of the library")
        if con.tag not in lib.tags:
            known = ", ".join(sorted(lib.tags)) or "none"
            _fail(obj, con, f"library {item.name!r} has no tag {con.tag!r} (its tags: {known}); tag its sprites "
                            "or pick another tag")
        entry = dict(base, type="frame", tag=con.tag, strength=con.strength, min_fraction=con.min_fraction)
        window = _window(scene, obj, con, fps, span)
        if window:
            entry["window"] = window
    elif kind == "LENGTH":
        entry = dict(base, type="length", min_length=int(con.min_length), strength=con.strength)
    elif kind == "HOLD":
        # The whole actor when no window is chosen: stand where it starts.
        window = _window(scene, obj, con, fps, span) or [int(span[0]), int(span[1])]
        entry = dict(base, type="hold", window=window, radius=con.radius, strength=con.strength)
    elif kind == "SPEED":
        entry = dict(base, type="speed", strength=con.strength)
        if con.reference_speed > 0:
            entry["reference_speed"] = con.reference_speed
    else:
        _fail(obj, con, f"unknown constraint kind {kind!r}")
    return entry, finish


def _ground_points(obj, con, name, co, cyclic):
    """A curve line projected onto the ground: repeats dropped, closed when the curve is cyclic."""
    xy = co[:, :2]
    keep = [0]
    for i in range(1, len(xy)):
        if np.linalg.norm(xy[i] - xy[keep[-1]]) > _SAME_POINT:
            keep.append(i)
    xy = xy[keep]
    if cyclic:
        while len(xy) > 1 and np.linalg.norm(xy[-1] - xy[0]) <= _SAME_POINT:
            xy = xy[:-1]
    if len(xy) < 2:
        _fail(obj, con, f"its curve {name!r} is vertical: all its points lie above one spot of the ground, so "
                        "there is no path to walk; draw it along the ground (world XY)")
    if cyclic:
        xy = np.vstack([xy, xy[:1]])
    return [[float(x), float(y)] for x, y in xy]


def _follow_checks(exports):
    """Loops of followers, and followers that must also keep further away than their offset."""
    follows = {}
    for ex in exports:
        if ex.con.kind == "FOLLOW":
            follows.setdefault(ex.obj.name, []).append(ex)
    # The rule is core's (parse_spec refuses a loop too); here it is worded for the panel.
    found = follow_loop((ex.obj.name, ex.entry["relative_to"], ex) for ex in exports if ex.con.kind == "FOLLOW")
    if found is not None:
        loop, ex = found
        text = " follows ".join(f"'{n}'" for n in loop)
        _fail(ex.obj, ex.con, f"actors follow each other in a loop ({text}): a formation needs a leader "
                              "that follows nobody; disable one of these Follow constraints")
    keep = {}
    for ex in exports:
        if ex.entry.get("type") == "collision":
            members = ex.entry["actors"]
            for i, a in enumerate(members):
                for b in members[i + 1:]:
                    pair = frozenset((a, b))
                    if pair not in keep or keep[pair][0] < ex.entry["d_min"]:
                        keep[pair] = (ex.entry["d_min"], ex)
    for name in sorted(follows):
        for ex in follows[name]:
            leader = ex.entry["relative_to"]
            hit = keep.get(frozenset((name, leader)))
            dist = float(np.hypot(*ex.entry["offset"]))
            if hit is not None and dist < hit[0]:
                d_min, avoid = hit
                raise VideoSpritesError(
                    f"actor {name!r} follows {leader!r} at {dist:.2f} m (constraint {_label(ex.con)!r}) but must "
                    f"keep {d_min:.2f} m from it (constraint {_label(avoid.con)!r} of actor {avoid.obj.name!r}): "
                    "both cannot hold; lengthen the offset or lower Min Distance",
                    actor=name, constraint_id=ex.con.uid or None)


# --------------------------------------------------------------------------- the spec


def spec_from_scene(scene, depsgraph=None, objects=None, seed=None, time_limit=None):
    """The scene's actors and enabled constraints as a spec dict for ``solve``.

    Parameters
    ----------
    scene : bpy.types.Scene
    depsgraph : bpy.types.Depsgraph, optional
        The evaluated depsgraph of the scene's view layer (default: the
        context's for the context scene, else the first view layer's).
    objects : list of bpy.types.Object or str, optional
        The actors to export (default: every actor object in the scene). Every
        actor their enabled constraints name (leaders, avoided actors, actors of
        an avoided collection) is exported too, and in turn the actors those
        name, since their constraints come along.
    seed : int, optional
        The spec's seed (default: the scene's Video Sprites seed).
    time_limit : float, optional
        Seconds to optimize (default: the scene's setting); written only when
        positive. The scene's Patience always goes into ``optimizer``.

    Returns
    -------
    SceneSpec

    Notes
    -----
    Actors are in the spec sorted by object name; their constraints follow the
    actors' order, then row order. An actor's anchor is its world XY at its
    Start frame (fixed start) or End frame (fixed end), without the solved
    ``delta_location``. A path is the curve's first spline at the window's
    first frame (or the actor's Start), sampled at the curve's resolution. An
    Avoid of a collection keeps every pair of the actor and the collection's
    actors apart. A Location target object that does not move over the window
    becomes a fixed ``target``, otherwise a ``track`` with a key per frame.

    Raises
    ------
    VideoSpritesError
        With ``actor`` (object name) and ``constraint_id`` (row ``uid``) set:
        a missing or moved library, a scene frame rate other than a library's,
        a deleted, empty or vertical curve, a removed target, a missing marker,
        a leader that is the actor itself or follows in a loop, a Follow offset
        shorter than an Avoid distance between the same actors, a tag the
        library lacks, windows outside the actor's frames.
    """
    fps = scene_fps(scene)
    if depsgraph is None:
        if bpy.context.scene == scene:
            depsgraph = bpy.context.evaluated_depsgraph_get()
        else:
            depsgraph = scene.view_layers[0].depsgraph
    chosen = _choose_actors(scene, objects)
    frames = _Frames(scene, depsgraph)
    actors, exports = [], []
    used_ids, sources, warnings = set(), {}, []
    for obj in chosen:
        item, lib = actor_library(obj, need_transitions=True, scene=scene)
        if not rates_agree(lib.fps, fps):
            _fail(obj, None, f"the scene runs at {fmt_fps(fps)} fps but library {item.name!r} was filmed at "
                             f"{fmt_fps(lib.fps)} fps: set the scene's frame rate to {fmt_fps(lib.fps)} fps "
                             "(Output Properties > Format, or Match Frame Rate in the Video Sprites panel)",
                  path=library_abspath(item))
        s = obj.video_sprites_actor
        length, lo, hi, span = _actor_frames(obj)
        anchor = s.frame_start if s.fixed == "START" else s.frame_end
        frames.want(anchor, "anchor", obj.name)
        actor = {"name": obj.name, "library": library_abspath(item), "length": length}
        if lo != length:
            actor["min_length"] = lo
        if hi != length:
            actor["max_length"] = hi
        actor["smoothness"] = s.smoothness
        actors.append((actor, s.fixed, anchor))
        for index, con in enumerate(s.constraints):
            if not con.enabled:
                continue
            entry, finish = _constraint(scene, obj, con, fps, span, lib, item, frames)
            cid = con.uid or f"{obj.name}:{index}"
            if cid in used_ids:
                warnings.append(f"actor {obj.name!r}, constraint {_label(con)!r}: its id {cid!r} repeats another "
                                "constraint's (a duplicated object?); exported as "
                                f"{cid + '@' + obj.name!r}")
                cid = f"{cid}@{obj.name}"
            used_ids.add(cid)
            sources[cid] = (obj.name, con.name, con.kind)
            exports.append(_Export(obj, con, cid, entry, finish))
    _follow_checks(exports)
    frames.run()
    out_actors = []
    for actor, fixed, anchor in actors:
        key = "start" if fixed == "START" else "end"
        xy = list(frames[anchor, "anchor", actor["name"]])
        out_actors.append({"name": actor["name"], "library": actor["library"], key: xy, f"{key}_frame": anchor,
                           **{k: v for k, v in actor.items() if k not in ("name", "library")}})
    constraints = []
    for ex in exports:
        if ex.finish is not None:
            ex.finish(ex.entry, warnings)
        constraints.append({"id": ex.cid, **ex.entry})
    data = {"time_unit": "frames", "fps": float(fps),
            "seed": int(scene.video_sprites.seed if seed is None else seed),
            "actors": out_actors, "constraints": constraints}
    optimizer = {"patience": int(scene.video_sprites.patience)}
    if scene.video_sprites.start != "auto":  # the core's default
        optimizer["init"] = scene.video_sprites.start
    limit = scene.video_sprites.time_limit if time_limit is None else time_limit
    if limit and limit > 0:
        optimizer["time_limit"] = float(limit)
    data["optimizer"] = optimizer
    return SceneSpec(data, tuple(a["name"] for a in out_actors), sources, tuple(warnings))
