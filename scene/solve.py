"""Solve a scene: the one path the Solve button and ``animate`` both take (Section 4.2).

The scene becomes a spec (:func:`.spec_from_scene.spec_from_scene`), its
libraries are opened and the spec is checked against them
(:func:`core.spec.resolve.resolve_spec`); core's optimizer
(:func:`core.search.solve.solve_animation`) solves it; the solution is keyed
onto the actors and stored in the .blend. The work is split like
:mod:`.bake` for the background operator:

- :func:`plan_solve` reads the scene (main thread) and refuses bad input,
  naming the actor and constraint, before anything changes;
- :func:`run_solve` solves (any thread, no bpy);
- :func:`apply_solve` writes the result into the scene (main thread).

The Solve operator runs them as a background job and shows improvements as
they come (:class:`LiveView`: keys for what changed, preview images spread
over timer ticks), putting the scene back when the solve fails; ``animate``
runs them in a row, headless.
"""

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field

from ..core.costs.levers import LEVERS
from ..core.errors import VideoSpritesError
from ..core.search.solve import solution_from_result, solve_animation
from ..core.spec.resolve import resolve_spec
from . import actors, apply_solution, bake, libraries, preview, spec_from_scene

__all__ = ["SolvePlan", "plan_solve", "run_solve", "apply_solve", "LiveView", "IMAGES_PER_TICK", "blender_words",
           "mark_refused", "REFUSED", "spec_parts", "parts_digest", "stale_reason"]

#: preview images a live update rewrites at once (about 4 ms at 128 x 128); the rest follow on the next
#: timer ticks, so one update of a crowd of 64 stays within the viewport's 20 ms
IMAGES_PER_TICK = 16

#: core's levers (:data:`core.costs.levers.LEVERS`, the spec's words) in the panels' words
_BLENDER_LEVERS = {
    "turns": "import the footage again with Turns: Quarter Turns (turned copies walk every heading)",
    "max_length": "the actor's Max Length",
    "min_length": "the actor's Min Length",
    "length": "the actor's frame range (Start to End)",
    "start_sprite": "the actor's first sprite",
    "end_sprite": "the actor's last sprite",
    "tolerance": "the path constraint's Tolerance",
    "window": "the path constraint's Window",
    "transitions": "Find Transitions again with a lower Strictness (more transitions)",
    "time_limit": "a longer Time Limit in the Solve panel (0 runs until the solution stops improving)",
    "max_iterations": "a higher Patience in the Solve panel",
}
#: ``animate``'s own flag for the one lever it has
_ANIMATE_LEVERS = dict(_BLENDER_LEVERS, time_limit="a longer --time-limit (or the scene's Time Limit; 0 runs "
                                                   "until the solution stops improving)")

#: how :attr:`solve_stopped <properties.VSPRITES_PG_scene.solve_stopped>` starts after a refused solve
REFUSED = "refused: "


def blender_words(text, flags=False):
    """Core's solve messages with the spec's levers in the Solve and Sprite Actor panels' words.

    Parameters
    ----------
    text : str
    flags : bool
        For ``animate``: its ``--time-limit`` flag where it has one.
    """
    words = _ANIMATE_LEVERS if flags else _BLENDER_LEVERS
    for key, spec_words in LEVERS.items():
        text = text.replace(spec_words, words.get(key, spec_words))
    return text


def _in_words(solution, words):
    """``solution`` with its cost rows' reasons and its unmet lines in ``words``."""
    costs = [dict(c, reason=words(c["reason"])) if c.get("reason") else c for c in solution.costs]
    return dataclasses.replace(solution, costs=costs, unmet=[words(u) for u in solution.unmet])


def _reworded(err, words):
    """``err`` (a VideoSpritesError) with its message in ``words``, its fields kept."""
    return type(err)(words(str(err)), path=err.path, actor=err.actor, constraint=err.constraint,
                     constraint_id=err.constraint_id)


def mark_refused(scene, message):
    """Mark the stored cost rows as an earlier solve's: the last one was refused with ``message``.

    The rows and the stored solution stay (the actors still show that solve's
    keys); the Solve panel heads them "from the last solve, before ..." until
    a solve or a loaded solution replaces them
    (:func:`.apply_solution.store_solution` resets the mark).
    """
    settings = scene.video_sprites
    if len(settings.costs) or settings.total_cost >= 0:
        settings.solve_stopped = REFUSED + str(message)


@dataclass(frozen=True)
class SolvePlan:
    """What :func:`run_solve` solves (plain data, safe to hand to a worker thread).

    Attributes
    ----------
    spec : core.spec.types.AnimationSpec
        ``parts`` (below) are the spec's pieces hashed, to compare with the
        stored solution's (:func:`stale_reason`).
    libraries : list of core.io.library.Library
        The libraries the spec's actors' indices refer to, open.
    paths : list of str
        Each library's folder, as the solution names it.
    objects : tuple of str
        The actor objects solved, in the spec's actor order.
    sources : dict
        Constraint id -> ``(object name, constraint name, kind)``, naming the
        solution's cost rows after the constraint rows.
    warnings : tuple of str
        What the export did that the artist may not expect, one line each.
    """

    spec: object
    libraries: list
    paths: list
    objects: tuple
    sources: dict = field(default_factory=dict)
    warnings: tuple = ()
    #: :func:`spec_parts` of the spec the scene made, stored with the solution to tell whether it is current
    parts: dict = field(default_factory=dict)

    @property
    def digest(self):
        """:func:`parts_digest` of :attr:`parts`."""
        return parts_digest(self.parts)


def plan_solve(scene, depsgraph=None, selected_only=False, seed=None, time_limit=None):
    """The spec of ``scene`` with its libraries open, checked and ready to solve.

    Parameters
    ----------
    scene : bpy.types.Scene
    depsgraph : bpy.types.Depsgraph, optional
        See :func:`.spec_from_scene.spec_from_scene`.
    selected_only : bool
        Solve the selected actors (and the actors their constraints name)
        rather than all of the scene's.
    seed, time_limit : optional
        Override the scene's Seed and Time Limit.

    Returns
    -------
    SolvePlan

    Raises
    ------
    VideoSpritesError
        With ``actor`` and ``constraint_id`` where one is at fault: no actor
        (selected), a constraint the scene cannot export, a library that
        cannot be opened or does not fit, a spec core refuses. Nothing in the
        scene changes.
    """
    objects = None
    if selected_only:
        objects = actors.actor_objects(scene, selected_only=True)
        if not objects:
            raise VideoSpritesError("Selected Only is on but no sprite actor is selected")
    made = spec_from_scene.spec_from_scene(scene, depsgraph, objects=objects, seed=seed, time_limit=time_limit)
    # Blender keeps its libraries open (scene.libraries): the solve reads those, not fresh copies.
    opened = {}
    for actor in made.data["actors"]:
        path = actor["library"]
        if path not in opened:
            opened[path] = libraries.open_library(path)
    resolved = resolve_spec(made.data, cache=opened)
    return SolvePlan(resolved.spec, resolved.libraries, resolved.paths, made.objects, made.sources,
                     made.warnings, spec_parts(made.data))


#: significant digits floats keep in :func:`spec_parts`: far below a millimetre, above float noise
_DIGITS = 9
#: a library's files whose contents count as part of the spec (the sprites' identity, tags, transitions)
_LIBRARY_FILES = ("manifest.json", "tags.json", os.path.join("transitions", "transitions.json"))


def _canonical(value):
    """``value`` with floats rounded to :data:`_DIGITS` digits and tuples as lists, for a stable JSON."""
    if isinstance(value, float):
        return float(f"{value:.{_DIGITS}g}")
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _canonical(value.tolist())
    return value


def _hash(value):
    text = json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _library_hash(path):
    """The library's small descriptive files hashed: re-extracted, retagged or new transitions change it."""
    h = hashlib.sha256(os.path.normcase(os.path.normpath(path)).encode("utf-8"))
    for name in _LIBRARY_FILES:
        try:
            with open(os.path.join(path, name), "rb") as fh:
                h.update(name.encode() + b"\0" + fh.read() + b"\0")
        except OSError:
            h.update(name.encode() + b"\0-\0")
    return h.hexdigest()[:16]


def spec_parts(data):
    """The spec dict ``data`` (from ``spec_from_scene``) in named, hashed pieces.

    A stored solution is current when the spec the scene makes now has the
    same pieces; which pieces differ say what changed. The seed and the
    optimizer settings are kept as values (they are short and a message can
    quote them); actors, constraints and libraries as hashes.

    Returns
    -------
    dict
        ``{"seed": int, "optimizer": dict, "timing": str, "actor <name>": str, "constraint <id>": str,
        "library <path>": str}``
    """
    parts = {"seed": data.get("seed"), "optimizer": _canonical(data.get("optimizer") or {}),
             "timing": _hash([data.get("time_unit"), data.get("fps")])}
    for actor in data.get("actors", ()):
        parts[f"actor {actor['name']}"] = _hash(actor)
        lib = actor.get("library")
        if isinstance(lib, str):
            parts[f"library {lib}"] = _library_hash(lib)
    for k, con in enumerate(data.get("constraints", ())):
        parts[f"constraint {con.get('id', k)}"] = _hash(con)
    return parts


def parts_digest(parts):
    """One hash of :func:`spec_parts`' pieces (the whole spec)."""
    return _hash(parts)


def _part_words(key, sources):
    kind, _, name = key.partition(" ")
    if kind == "actor":
        return f"actor {name!r} (its start, frames, library or settings)"
    if kind == "constraint":
        src = sources.get(name)
        return f"constraint {src[1]!r} of actor {src[0]!r}" if src else f"constraint {name!r}"
    if kind == "library":
        return f"library {name}"
    if kind == "timing":
        return "the scene's frame rate"
    return key


def stale_reason(stored, parts, sources=None, objects=()):
    """None when the stored solution is current for a plan; else what changed, in a line.

    Parameters
    ----------
    stored : dict or None
        The pieces stored with the solution (:func:`.apply_solution.stored_spec_parts`);
        None: no solution, or one stored without them (loaded from a file).
    parts : dict
        :func:`spec_parts` of the spec the scene makes now.
    sources : dict, optional
        Constraint id -> ``(object, constraint name, kind)``, to name constraints as rows.
    objects : sequence of bpy.types.Object
        The plan's actors: each must still carry the solved keys.
    """
    sources = sources or {}
    if stored is None:
        return "no stored solution made from this scene (none yet, or one loaded from a file)"
    for obj in objects:
        if not obj.video_sprites_actor.solved:
            return f"actor {obj.name!r} has no solved keys"
    changed = []
    if stored.get("seed") != parts.get("seed"):
        changed.append(f"the Seed ({stored.get('seed')} -> {parts.get('seed')})")
    if stored.get("optimizer") != parts.get("optimizer"):
        changed.append(f"the optimizer settings ({json.dumps(stored.get('optimizer'), sort_keys=True)} -> "
                       f"{json.dumps(parts.get('optimizer'), sort_keys=True)})")
    for key in sorted(set(stored) | set(parts)):
        if key in ("seed", "optimizer") or stored.get(key) == parts.get(key):
            continue
        what = _part_words(key, sources)
        if key not in stored:
            changed.append(f"{what} was added")
        elif key not in parts:
            changed.append(f"{what} was removed")
        else:
            changed.append(f"{what} changed")
    if not changed:
        return None
    return "since the last solve: " + "; ".join(changed)


def run_solve(plan, progress=None, cancel=None, on_snapshot=None, keep_best_on_cancel=False, words=blender_words):
    """Solve ``plan``: core's optimizer, no bpy (any thread).

    What the solution and a refusal say of the spec's settings (a longer
    max_length, turned copies, ...) is put in ``words``: by default the
    panels' (:func:`blender_words`).

    Parameters
    ----------
    plan : SolvePlan
    progress, cancel : callable, optional
        See :mod:`core.progress`.
    on_snapshot : callable, optional
        ``on_snapshot(tracks, total)`` with the best tracks so far, a few times
        a second (see :func:`core.search.solve.solve_animation`).
    keep_best_on_cancel : bool
        A cancel returns the best solution so far (``stats["stopped"] ==
        "cancelled"``) instead of raising :class:`~core.errors.Cancelled`.
    words : callable
        ``words(text) -> text``: core's messages in the front end's words.

    Returns
    -------
    core.io.solution_file.Solution

    Raises
    ------
    VideoSpritesError
        In ``words``, when no solution can be made (no sequence long enough, ...).
    """
    try:
        result = solve_animation(plan.spec, plan.libraries, progress=progress, cancel=cancel,
                                 on_snapshot=on_snapshot, keep_best_on_cancel=keep_best_on_cancel)
    except VideoSpritesError as err:
        raise _reworded(err, words) from None
    return _in_words(solution_from_result(result, plan.paths), words)


def _plan_objects(scene, plan):
    return [scene.objects[n] for n in plan.objects if n in scene.objects]


def apply_solve(scene, plan, solution):
    """Key ``solution`` onto the plan's actors and store it in the .blend.

    A baked actor shows its preview again (the baked files stay; bake again
    to render the new solution). Actors deleted while the solve ran are
    skipped.

    Returns
    -------
    list of bpy.types.Object
        The actors that were keyed.
    """
    bake.unbake(scene, _plan_objects(scene, plan))
    keyed = apply_solution.apply_tracks(scene, solution.actors)
    # The spec's pieces go with the solution: animate skips the solve while the scene still makes them.
    apply_solution.store_solution(scene, solution, plan.sources, spec_parts=plan.parts or None)
    return keyed


class LiveView:
    """A live solve's improvements on the actors while it runs, and undone if it fails.

    Each :meth:`show` keys only the actors whose track changed and rewrites
    at most ``images_per_tick`` preview images; :meth:`tick` draws the rest
    on later timer ticks. :meth:`finish` or :meth:`undo` ends it.
    """

    def __init__(self, plan, images_per_tick=IMAGES_PER_TICK):
        self.plan = plan
        self.images_per_tick = images_per_tick
        self.shown = False  # some improvement was keyed
        self._applied = {}  # what was keyed last, so unchanged actors are skipped
        self._left = set()  # actors whose preview image waits for a later tick

    def show(self, scene, tracks):
        """Key ``tracks`` (core's snapshot) onto the actors."""
        if not self.shown:
            # A baked actor shows its image sequence; the live solve shows the preview instead.
            bake.unbake(scene, _plan_objects(scene, self.plan))
        apply_solution.apply_tracks(scene, tracks, previous=self._applied, image_limit=self.images_per_tick,
                                    left=self._left)
        self.shown = True

    def tick(self, scene):
        """Draw preview images an earlier :meth:`show` left for later."""
        if self._left:
            preview.refresh_left(scene, self._left, self.images_per_tick)

    def finish(self, scene, solution):
        """:func:`apply_solve`, and every preview image drawn now."""
        keyed = apply_solve(scene, self.plan, solution)
        self._left.clear()
        preview.refresh(scene)
        return keyed

    def undo(self, scene):
        """Put back what the scene showed before the solve: the stored solution's keys, or none."""
        if not self.shown:
            return
        try:
            before = apply_solution.stored_solution(scene)
        except VideoSpritesError:
            before = None
        kept = set()
        if before is not None:
            kept = {obj.name for obj in apply_solution.apply_tracks(scene, before.actors)}
        apply_solution.clear_solution(scene, [obj for obj in _plan_objects(scene, self.plan)
                                              if obj.name not in kept])
        self.shown = False
