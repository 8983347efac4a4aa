"""Constraint rows of the active actor: add, remove, reorder, a new path curve, and
selecting what a row (or a cost row of the last solve) was authored with."""

import math

import bpy
from bpy.props import EnumProperty, FloatProperty, StringProperty

from ..properties import CONSTRAINT_KINDS
from ..scene import actors, constraint_rows


def _active_actor(context):
    obj = context.active_object
    if obj is not None and obj.video_sprites_actor.is_actor:
        return obj
    return None


def _poll_actor(cls, context):
    if _active_actor(context) is None:
        cls.poll_message_set("Select a sprite actor (Add Sprite Actor makes one)")
        return False
    return True


class VIDEO_SPRITES_OT_constraint_add(bpy.types.Operator):
    """Add a constraint to the active sprite actor"""

    bl_idname = "video_sprites.constraint_add"
    bl_label = "Add Constraint"
    bl_options = {"REGISTER", "UNDO"}

    kind: EnumProperty(name="Type", items=CONSTRAINT_KINDS)

    @classmethod
    def poll(cls, context):
        return _poll_actor(cls, context)

    def execute(self, context):
        obj = _active_actor(context)
        row = constraint_rows.add_constraint(obj, self.kind)
        self.report({"INFO"}, f"added {row.kind.lower()} constraint {row.name!r} to {obj.name!r}")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_constraint_remove(bpy.types.Operator):
    """Remove the active constraint of the active sprite actor"""

    bl_idname = "video_sprites.constraint_remove"
    bl_label = "Remove Constraint"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _poll_actor(cls, context):
            return False
        settings = _active_actor(context).video_sprites_actor
        if not 0 <= settings.active_constraint < len(settings.constraints):
            cls.poll_message_set("The actor has no constraint to remove")
            return False
        return True

    def execute(self, context):
        settings = _active_actor(context).video_sprites_actor
        settings.constraints.remove(settings.active_constraint)
        settings.active_constraint = max(0, min(settings.active_constraint, len(settings.constraints) - 1))
        return {"FINISHED"}


class VIDEO_SPRITES_OT_constraint_move(bpy.types.Operator):
    """Move the active constraint up or down the list"""

    bl_idname = "video_sprites.constraint_move"
    bl_label = "Move Constraint"
    bl_options = {"REGISTER", "UNDO"}

    direction: EnumProperty(items=(("UP", "Up", ""), ("DOWN", "Down", "")))

    @classmethod
    def poll(cls, context):
        if not _poll_actor(cls, context):
            return False
        if len(_active_actor(context).video_sprites_actor.constraints) < 2:
            cls.poll_message_set("Nothing to reorder")
            return False
        return True

    def execute(self, context):
        settings = _active_actor(context).video_sprites_actor
        i = settings.active_constraint
        j = i - 1 if self.direction == "UP" else i + 1
        if not 0 <= j < len(settings.constraints):
            return {"CANCELLED"}
        settings.constraints.move(i, j)
        settings.active_constraint = j
        return {"FINISHED"}


class VIDEO_SPRITES_OT_add_path(bpy.types.Operator):
    """Draw a new path for the active actor: a Bezier circle or line starting where it stands"""

    bl_idname = "video_sprites.add_path"
    bl_label = "New Path"
    bl_options = {"REGISTER", "UNDO"}

    shape: EnumProperty(name="Shape", items=(("CIRCLE", "Circle", "A closed circle, walked counter-clockwise"),
                                             ("LINE", "Line", "A straight line along +X")))
    size: FloatProperty(name="Size", default=0.7, min=0.01, unit="LENGTH",
                        description="Radius of the circle or length of the line")

    @classmethod
    def poll(cls, context):
        return _poll_actor(cls, context)

    def execute(self, context):
        obj = _active_actor(context)
        start = actors.anchor_world(obj)  # where it starts, not where a solve has it now
        curve = constraint_rows.make_path_curve(context.collection or context.scene.collection, start[:2],
                                                self.shape, self.size, name=f"{obj.name} Path")
        settings = obj.video_sprites_actor
        rows = settings.constraints
        active = rows[settings.active_constraint] if 0 <= settings.active_constraint < len(rows) else None
        # Fill the active path row when it has no curve yet; otherwise a new row.
        if active is None or active.kind != "PATH" or active.curve is not None:
            active = constraint_rows.add_constraint(obj, "PATH")
        active.curve = curve
        active.name = curve.name
        length = 2.0 * math.pi * self.size if self.shape == "CIRCLE" else self.size
        longer = constraint_rows.fit_length_to_path(obj, length)
        more = (f"; Max Length raised to {longer[0]} frames, the time its footage takes over {length:.2f} m at "
                f"its usual {longer[1]:.2g} m/s" if longer else "")
        self.report({"INFO"}, f"{obj.name!r} now walks {curve.name!r}{more}; edit the curve to change the path")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_select_constraint(bpy.types.Operator):
    """Select the actor and the object (curve, target, leader) of a constraint"""

    bl_idname = "video_sprites.select_constraint"
    bl_label = "Select Constraint Source"
    bl_options = {"REGISTER", "UNDO"}

    uid: StringProperty(name="Constraint Id")
    actor: StringProperty(name="Actor", description="Actor to select when there is no constraint id")

    def execute(self, context):
        obj, index, row = constraint_rows.find_constraint(context.scene, self.uid)
        if obj is None:
            obj = context.scene.objects.get(self.actor)
        if obj is None:
            self.report({"WARNING"}, "that constraint is no longer in the scene")
            return {"CANCELLED"}
        for other in context.view_layer.objects:
            other.select_set(False)
        source = constraint_rows.source_object(row) if row is not None else None
        for o in (obj, source):
            if o is not None and o.name in context.view_layer.objects:
                o.select_set(True)
        context.view_layer.objects.active = obj
        if row is not None:
            obj.video_sprites_actor.active_constraint = index
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_constraint_add, VIDEO_SPRITES_OT_constraint_remove, VIDEO_SPRITES_OT_constraint_move,
           VIDEO_SPRITES_OT_add_path, VIDEO_SPRITES_OT_select_constraint)
