"""Every PropertyGroup of the add-on, and where each one hangs.

Persistent data lives on the Scene and on Objects, so it is saved in the .blend
and takes part in undo:

- ``Scene.video_sprites`` (:class:`VSPRITES_PG_scene`): the sprite libraries,
  solve settings, and the last solve's cost breakdown for the panel.
- ``Object.video_sprites_actor`` (:class:`VSPRITES_PG_actor`): an actor's
  settings and its list of constraints (:class:`VSPRITES_PG_constraint`).
- ``Object.video_sprites_marker`` (:class:`VSPRITES_PG_marker`): a calibration
  marker's floor coordinates (the empties of the *Calibration Markers*
  collection, :mod:`scene.calibration`).

Transient state lives on the WindowManager and is not saved:

- ``WindowManager.video_sprites_job``: the running job's progress.
- ``WindowManager.video_sprites_transitions``: the last Find Transitions
  result and the labelling session.
- ``WindowManager.video_sprites_browser``: the sprite browser of the tagging
  tool.

Times an artist types are in scene frames unless the name says seconds.
Positions are metres on the ground plane (Blender's world XY, Z up).
"""

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)


def _is_actor(self, obj):
    return getattr(obj, "video_sprites_actor", None) is not None and obj.video_sprites_actor.is_actor


def _is_curve(self, obj):
    return obj.type == "CURVE"


def _actor_library_changed(self, context):
    # The plane takes the new library's metric size and sprites at once.
    from .scene import actors, libraries

    item = libraries.library_item(context.scene, self.library)
    if item is not None and self.is_actor:
        try:
            actors.set_library(self.id_data, item)
        except Exception as err:  # an update callback cannot report; Solve names the problem later
            print(f"Video Sprites: actor {self.id_data.name!r}: {err}")


def _browser_changed(self, context):
    # The browser image follows the slider; the scene layer owns the pixels.
    from .scene import browser

    browser.show_sprite(context, self)


# Blender 5.0 warns when a path property without this option holds a '//' path; 4.2 lacks the option.
_RELATIVE_PATH = {"PATH_SUPPORTS_BLEND_RELATIVE"} if bpy.app.version >= (5, 0, 0) else set()


class VSPRITES_PG_library(bpy.types.PropertyGroup):
    """A sprite library on disk, listed on the scene (``name`` is how actors refer to it)."""

    name: StringProperty(name="Name")
    path: StringProperty(name="Path", subtype="DIR_PATH", options=_RELATIVE_PATH,
                         description="The library folder; relative to the .blend (//) once it is saved")
    count: IntProperty(name="Sprites", min=0)


CONSTRAINT_KINDS = (
    ("PATH", "Path", "Walk along a curve object (eq. 8)", "CURVE_BEZCURVE", 0),
    ("LOCATION", "Location", "Be at an object or a point (eq. 7)", "EMPTY_AXIS", 1),
    ("AVOID", "Avoid", "Keep a minimum distance from other actors (eq. 9)", "MOD_PHYSICS", 2),
    ("FOLLOW", "Follow", "Keep an offset from a leader actor (formation)", "CON_FOLLOWPATH", 3),
    ("POSE", "Pose", "Show sprites of a tag group over a window (eq. 10)", "ARMATURE_DATA", 4),
    ("LENGTH", "Length", "Penalize sequences shorter than a minimum", "TIME", 5),
    ("SPEED", "Speed", "Prefer fast sprites", "FORCE_FORCE", 6),
    ("HOLD", "Hold", "Stay within a radius of where the actor is over a window, playing sprites that move little",
     "PINNED", 7),
)


class VSPRITES_PG_constraint(bpy.types.PropertyGroup):
    """One constraint of an actor. Which fields apply depends on ``kind``.

    ``uid`` is stable for the constraint's life and goes into the exported
    spec as the constraint's ``id``, so a cost row points back to it.
    """

    name: StringProperty(name="Name")
    uid: StringProperty(name="Id", options={"HIDDEN"})
    kind: EnumProperty(name="Type", items=CONSTRAINT_KINDS, default="PATH")
    enabled: BoolProperty(name="Enabled", default=True)

    strength: FloatProperty(name="Strength", default=10.0, min=0.0, soft_max=10000.0,
                            description="Weight of this constraint's cost")
    angle_strength: FloatProperty(name="Angle", default=1.0, min=0.0, description="Weight of heading along the path")
    distance_strength: FloatProperty(name="Distance", default=1000.0, min=0.0,
                                     description="Weight of the distance from the path")
    remaining_strength: FloatProperty(name="Remaining", default=1000.0, min=0.0,
                                      description="Weight of the path left unwalked at the end")
    tolerance: FloatProperty(name="Tolerance", default=0.1, min=0.001, unit="LENGTH",
                             description="Distance within which the constraint counts as met")

    window_mode: EnumProperty(name="Window", default="NONE", items=(
        ("NONE", "Whole Actor", "The actor's whole frame range"),
        ("RANGE", "Frame Range", "From a start frame to an end frame (exclusive)"),
        ("MARKER", "Marker", "From a timeline marker, for a duration"),
    ))
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=100, description="Last frame of the window (inclusive)")
    marker: StringProperty(name="Marker", description="Timeline marker where the window opens")
    duration: FloatProperty(name="Duration", default=1.0, min=0.0, unit="TIME_ABSOLUTE",
                            description="Length of the window after the marker, in seconds")

    # PATH
    curve: PointerProperty(name="Curve", type=bpy.types.Object, poll=_is_curve,
                           description="Curve object (Bezier, NURBS or poly), projected onto the ground")
    # LOCATION
    target_mode: EnumProperty(name="Target", default="OBJECT", items=(
        ("OBJECT", "Object", "An empty or any object; its world position per frame is the target"),
        ("POINT", "Point", "A fixed point at one frame"),
    ))
    target: PointerProperty(name="Object", type=bpy.types.Object)
    point: FloatVectorProperty(name="Point", size=2, unit="LENGTH")
    at_frame: IntProperty(name="At Frame", default=1)
    # AVOID
    avoid_mode: EnumProperty(name="Avoid", default="ACTOR", items=(
        ("ACTOR", "Actor", "Another actor"),
        ("COLLECTION", "Collection", "Every actor in a collection"),
    ))
    other: PointerProperty(name="Actor", type=bpy.types.Object, poll=_is_actor)
    collection: PointerProperty(name="Collection", type=bpy.types.Collection)
    d_min: FloatProperty(name="Min Distance", default=0.3, min=0.001, unit="LENGTH")
    # FOLLOW
    leader: PointerProperty(name="Leader", type=bpy.types.Object, poll=_is_actor)
    offset: FloatVectorProperty(name="Offset", size=2, default=(0.0, 0.4), unit="LENGTH")
    offset_frame: EnumProperty(name="Offset In", default="WORLD", items=(
        ("WORLD", "World", "The offset is in world X and Y"),
        ("HEADING", "Heading", "X ahead of the leader, Y to its left"),
    ))
    in_step: BoolProperty(name="In Step", default=False,
                          description="Copy the leader's sprites frame for frame (walk in step); off, a follower "
                          "that copies its leader starts half a second in, out of step")
    # POSE
    tag: StringProperty(name="Tag", description="Tag group of the actor's library")
    min_fraction: FloatProperty(name="Min Fraction", default=0.9, min=0.0, max=1.0, subtype="FACTOR")
    # LENGTH
    min_length: IntProperty(name="Min Length", default=100, min=1, description="Frames")
    # HOLD
    radius: FloatProperty(name="Radius", default=0.05, min=0.001, soft_max=1.0, unit="LENGTH",
                          description="How far the actor may move from where it is when the window opens")
    # SPEED
    reference_speed: FloatProperty(name="Reference Speed", default=0.0, min=0.0, unit="VELOCITY",
                                   description="Speed that costs nothing; 0 takes the library's fast sprites")


class VSPRITES_PG_actor(bpy.types.PropertyGroup):
    """A sprite actor's settings, on its plane object."""

    is_actor: BoolProperty(name="Sprite Actor", default=False)
    library: StringProperty(name="Library", description="Name of a sprite library listed on the scene",
                            update=_actor_library_changed)
    # The object's own location is the anchor: where the actor starts (START) or ends (END).
    # A solve animates delta_location, so moving the object moves the anchor.
    fixed: EnumProperty(name="Fixed", default="START", items=(
        ("START", "Start", "Starts where the object stands at the start frame"),
        ("END", "End", "Free start; ends where the object stands at the end frame"),
    ))
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250, description="Last frame (inclusive)")
    min_length: IntProperty(name="Min Length", default=0, min=0, description="Frames; 0 is the start-end length")
    max_length: IntProperty(name="Max Length", default=0, min=0, description="Frames; 0 is the start-end length")
    smoothness: FloatProperty(name="Smoothness", default=1.0, min=0.0, description="Weight of the transition cost")
    constraints: CollectionProperty(type=VSPRITES_PG_constraint)
    active_constraint: IntProperty(name="Active Constraint", default=0, min=0)
    # Shown sprite; keyframed (constant) by a solve, read by the viewport preview.
    sprite: IntProperty(name="Sprite", default=0, min=0)
    solved: BoolProperty(name="Solved", default=False)
    # Set by a bake: the plane shows its image sequence (scene/bake.py).
    baked: BoolProperty(name="Baked", default=False)


class VSPRITES_PG_cost(bpy.types.PropertyGroup):
    """One row of the last solve's cost breakdown."""

    name: StringProperty(name="Constraint")
    kind: StringProperty(name="Type")
    uid: StringProperty(name="Id")
    actors: StringProperty(name="Actors")
    cost: FloatProperty(name="Cost")
    unmet: BoolProperty(name="Unmet")
    reason: StringProperty(name="Why")


class VSPRITES_PG_marker(bpy.types.PropertyGroup):
    """Where a calibration marker's point is on the real floor (metres, Blender's world X and Y)."""

    floor_x: FloatProperty(name="Floor X", default=0.0, unit="LENGTH",
                           description="The marked point's X on the real floor, metres")
    floor_y: FloatProperty(name="Floor Y", default=0.0, unit="LENGTH",
                           description="The marked point's Y on the real floor, metres")


class VSPRITES_PG_scene(bpy.types.PropertyGroup):
    libraries: CollectionProperty(type=VSPRITES_PG_library)
    active_library: IntProperty(name="Active Library", default=0, min=0)
    # solve settings
    seed: IntProperty(name="Seed", default=0, min=0)
    time_limit: FloatProperty(name="Time Limit", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                              description="Seconds to optimize; 0 runs until the solution stops improving")
    patience: IntProperty(name="Patience", default=3000, min=10, soft_max=20000,
                          description="Failed tries in a row after which the solve counts as converged")
    start: EnumProperty(
        name="Start", default="auto",
        items=[("both", "Beam and Random", "Optimize from a beam-search start and from a random walk, "
                                           "keep the better"),
               ("beam", "Beam", "Optimize from a beam-search start (suits paths)"),
               ("random", "Random", "Optimize from a random walk (suits goals such as 'be there at 4 s')"),
               ("reach", "Reach Path End", "Walk each actor's path to its end first, then optimize: for slow "
                                           "footage whose walks stall partway along a path (takes longer)"),
               ("auto", "Auto", "With a Time Limit, Reach Path End when an actor has a path to walk; else "
                                "Beam and Random (a solve left to converge walks unmet paths at its end)")],
        description="Where the optimization starts from")
    selected_only: BoolProperty(name="Selected Only", default=False,
                                description="Solve the selected actors and the actors their constraints name "
                                            "(leaders, actors to avoid); the rest keep their keys")
    # last solve
    costs: CollectionProperty(type=VSPRITES_PG_cost)
    active_cost: IntProperty(default=0)
    total_cost: FloatProperty(name="Total Cost", default=-1.0)
    solve_stopped: StringProperty(name="Stopped")
    solution_text: StringProperty(name="Solution", description="Text datablock holding the stored solution JSON")
    convergence_image: StringProperty(name="Convergence", description="Image of the cost history")
    # bake and render settings (scene/bake.py, scene/render.py)
    bake_folder: StringProperty(name="Bake Folder", default="//sprites", subtype="DIR_PATH", options=_RELATIVE_PATH,
                                description="Folder of the baked image sequences, one sub-folder per actor")
    dissolve_jumps: BoolProperty(name="Dissolve Jumps", default=False,
                                 description="Blend the frame after each jump between the pose that would have "
                                             "come next and the one jumped to (softens the jump; a faint double "
                                             "image for one frame)")
    render_engine: EnumProperty(name="Engine", default="CYCLES", items=(
        ("CYCLES", "Cycles", "Path traced; the ground can be a shadow catcher"),
        ("EEVEE", "EEVEE", "Rasterized; no shadow catcher, sprites sorted per object"),
    ))
    render_samples: IntProperty(name="Samples", default=16, min=1, soft_max=256)
    # calibration (scene/calibration.py): the marker list's active row, the last fit
    active_marker: IntProperty(name="Active Marker", default=0, min=0)
    calibration_report: StringProperty(name="Calibration",
                                       description="How the last calibration reprojects its markers")
    render_output: StringProperty(name="Output", default="//render", subtype="DIR_PATH", options=_RELATIVE_PATH,
                                  description="Folder of the rendered frames, the movie and the contact sheet")


class VSPRITES_PG_job(bpy.types.PropertyGroup):
    """Transient progress of the running job, shown in the sidebar."""

    running: BoolProperty(default=False)
    label: StringProperty(default="")
    message: StringProperty(default="")
    # the last job's error, shown in the panels until the next job starts
    error: StringProperty(default="")
    error_label: StringProperty(default="")
    progress: FloatProperty(default=0.0, min=0.0, max=1.0, subtype="FACTOR")


class VSPRITES_PG_transitions(bpy.types.PropertyGroup):
    """Last Find Transitions result and the labelling session, for the sidebar."""

    library_path: StringProperty(name="Library")
    transitions: IntProperty(name="Transitions", default=-1)
    natural: IntProperty(name="Natural Successors")
    mean_per_frame: FloatProperty(name="Mean per Frame")
    frames_with_none: IntProperty(name="Frames with None")
    stage1_rejection: FloatProperty(name="Stage-1 Rejection", subtype="FACTOR")
    image_name: StringProperty(name="Structure Image")
    # labelling session (operators/label_transitions.py)
    label_library: StringProperty(name="Labelling")
    label_a: IntProperty(default=-1)
    label_b: IntProperty(default=-1)
    label_margin: FloatProperty()
    label_accepted: IntProperty()
    label_rejected: IntProperty()
    label_cv: FloatProperty(default=-1.0)
    label_message: StringProperty()


class VSPRITES_PG_browser(bpy.types.PropertyGroup):
    """The sprite browser of the tagging tool (scrub a library, tag a range of it)."""

    library: StringProperty(name="Library", description="Name of the browsed library")
    sprite: IntProperty(name="Sprite", default=0, min=0, update=_browser_changed,
                        description="Sprite on show; drag to scrub the library")
    range_start: IntProperty(name="From", default=0, min=0, description="First source frame to tag")
    range_end: IntProperty(name="To", default=0, min=0, description="Last source frame to tag (inclusive)")
    tag: StringProperty(name="Tag", default="standing")
    image_name: StringProperty(name="Image")
    source_frame: IntProperty(name="Source Frame", default=-1)
    tags_here: StringProperty(name="Tags", description="Tags of the sprite on show")


classes = (VSPRITES_PG_library, VSPRITES_PG_constraint, VSPRITES_PG_actor, VSPRITES_PG_cost, VSPRITES_PG_marker,
           VSPRITES_PG_scene,
           VSPRITES_PG_job, VSPRITES_PG_transitions, VSPRITES_PG_browser)

#: (type, attribute, PropertyGroup) pointers added after the classes register
POINTERS = (
    (bpy.types.Scene, "video_sprites", VSPRITES_PG_scene),
    (bpy.types.Object, "video_sprites_actor", VSPRITES_PG_actor),
    (bpy.types.Object, "video_sprites_marker", VSPRITES_PG_marker),
    (bpy.types.WindowManager, "video_sprites_job", VSPRITES_PG_job),
    (bpy.types.WindowManager, "video_sprites_transitions", VSPRITES_PG_transitions),
    (bpy.types.WindowManager, "video_sprites_browser", VSPRITES_PG_browser),
)


def register_pointers():
    for owner, attr, group in POINTERS:
        setattr(owner, attr, PointerProperty(type=group))


def unregister_pointers():
    for owner, attr, _ in reversed(POINTERS):
        if hasattr(owner, attr):
            delattr(owner, attr)
