"""Sidebar panels for the active sprite actor: its settings, its constraints, pose tagging.

``draw()`` only reads properties (``Object.video_sprites_actor``,
``WindowManager.video_sprites_browser``) and lays out operators.
"""

import bpy

from ..properties import CONSTRAINT_KINDS

_ICONS = {k[0]: k[3] for k in CONSTRAINT_KINDS}


def _actor(context):
    obj = context.active_object
    if obj is not None and obj.video_sprites_actor.is_actor:
        return obj
    return None


class VSPRITES_UL_constraints(bpy.types.UIList):
    """One row per constraint: enabled, icon by type, name."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "enabled", text="")
        row.prop(item, "name", text="", emboss=False, icon=_ICONS.get(item.kind, "DOT"))


class VSPRITES_MT_constraint_add(bpy.types.Menu):
    bl_idname = "VSPRITES_MT_constraint_add"
    bl_label = "Add Constraint"

    def draw(self, context):
        for ident, name, _desc, icon, _ in CONSTRAINT_KINDS:
            self.layout.operator("video_sprites.constraint_add", text=name, icon=icon).kind = ident


class VSPRITES_PT_actor(bpy.types.Panel):
    """The active actor's library, anchor, frames and lengths."""

    bl_idname = "VSPRITES_PT_actor"
    bl_label = "Sprite Actor"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"

    def draw(self, context):
        layout = self.layout
        layout.operator("video_sprites.add_actor", icon="IMAGE_PLANE")
        obj = _actor(context)
        if obj is None:
            layout.label(text="Select a sprite actor to edit it", icon="INFO")
            return
        s = obj.video_sprites_actor
        layout.use_property_split = True
        layout.label(text=obj.name, icon="OBJECT_DATA")
        layout.prop_search(s, "library", context.scene.video_sprites, "libraries", icon="RENDERLAYERS")
        layout.prop(s, "fixed", expand=True)
        col = layout.column(align=True)
        col.prop(s, "frame_start", text="Frame Start")
        col.prop(s, "frame_end", text="End")
        col = layout.column(align=True)
        col.prop(s, "min_length")
        col.prop(s, "max_length")
        layout.prop(s, "smoothness")
        where = "starts" if s.fixed == "START" else "ends"
        layout.label(text=f"{where} where the object stands (move it to move the {where[:-1]})", icon="INFO")


def _draw_window(layout, context, row):
    layout.prop(row, "window_mode")
    if row.window_mode == "RANGE":
        sub = layout.column(align=True)
        sub.prop(row, "frame_start", text="Window Start")
        sub.prop(row, "frame_end", text="End")
    elif row.window_mode == "MARKER":
        layout.prop_search(row, "marker", context.scene, "timeline_markers", icon="MARKER")
        layout.prop(row, "duration")


def _draw_fields(layout, context, row):
    kind = row.kind
    if kind == "PATH":
        layout.prop(row, "curve")
        sub = layout.row(align=True)
        sub.operator("video_sprites.add_path", text="New Circle", icon="MESH_CIRCLE").shape = "CIRCLE"
        sub.operator("video_sprites.add_path", text="New Line", icon="IPO_LINEAR").shape = "LINE"
        col = layout.column(align=True)
        col.prop(row, "distance_strength")
        col.prop(row, "angle_strength")
        col.prop(row, "remaining_strength")
        layout.prop(row, "tolerance")
    elif kind == "LOCATION":
        layout.prop(row, "target_mode", expand=True)
        if row.target_mode == "OBJECT":
            layout.prop(row, "target")
        else:
            layout.prop(row, "point")
            layout.prop(row, "at_frame")
        layout.prop(row, "strength")
        layout.prop(row, "tolerance")
    elif kind == "AVOID":
        layout.prop(row, "avoid_mode", expand=True)
        layout.prop(row, "other" if row.avoid_mode == "ACTOR" else "collection")
        layout.prop(row, "d_min")
        layout.prop(row, "strength")
    elif kind == "FOLLOW":
        layout.prop(row, "leader")
        layout.prop(row, "offset")
        layout.prop(row, "offset_frame", expand=True)
        layout.prop(row, "in_step")
        layout.prop(row, "strength")
        layout.prop(row, "tolerance")
    elif kind == "POSE":
        layout.prop(row, "tag")
        layout.prop(row, "strength")
        layout.prop(row, "min_fraction")
    elif kind == "LENGTH":
        layout.prop(row, "min_length")
        layout.prop(row, "strength")
    elif kind == "SPEED":
        layout.prop(row, "strength")
        layout.prop(row, "reference_speed")
    elif kind == "HOLD":
        layout.prop(row, "radius")
        layout.prop(row, "strength")
    if kind in {"PATH", "LOCATION", "FOLLOW", "POSE", "HOLD"} and not (kind == "LOCATION" and row.target_mode == "POINT"):
        _draw_window(layout, context, row)


class VSPRITES_PT_constraints(bpy.types.Panel):
    """The active actor's constraints: a list and the fields of the active one."""

    bl_idname = "VSPRITES_PT_constraints"
    bl_label = "Constraints"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"
    bl_parent_id = "VSPRITES_PT_actor"

    @classmethod
    def poll(cls, context):
        return _actor(context) is not None

    def draw(self, context):
        layout = self.layout
        s = _actor(context).video_sprites_actor
        row = layout.row()
        row.template_list("VSPRITES_UL_constraints", "", s, "constraints", s, "active_constraint", rows=4)
        col = row.column(align=True)
        col.menu("VSPRITES_MT_constraint_add", icon="ADD", text="")
        col.operator("video_sprites.constraint_remove", icon="REMOVE", text="")
        col.separator()
        col.operator("video_sprites.constraint_move", icon="TRIA_UP", text="").direction = "UP"
        col.operator("video_sprites.constraint_move", icon="TRIA_DOWN", text="").direction = "DOWN"
        if not 0 <= s.active_constraint < len(s.constraints):
            layout.label(text="Add a constraint: a path, a target, another actor ...", icon="INFO")
            return
        active = s.constraints[s.active_constraint]
        box = layout.box()
        box.use_property_split = True
        box.prop(active, "kind")
        _draw_fields(box, context, active)


class VSPRITES_PT_tagging(bpy.types.Panel):
    """Browse a library's sprites and tag a range of them as a pose group."""

    bl_idname = "VSPRITES_PT_tagging"
    bl_label = "Pose Tags"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"
    bl_parent_id = "VSPRITES_PT_actor"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        state = context.window_manager.video_sprites_browser
        layout.operator("video_sprites.browse_sprites", icon="IMAGE_DATA")
        if not state.library:
            return
        layout.label(text=f"Library: {state.library}")
        image = bpy.data.images.get(state.image_name) if state.image_name else None
        if image is not None:
            layout.template_icon(icon_value=layout.icon(image), scale=8.0)
        layout.prop(state, "sprite", slider=False)
        layout.label(text=f"Footage frame {state.source_frame}; tags: {state.tags_here}")
        layout.prop(state, "tag")
        row = layout.row(align=True)
        row.operator("video_sprites.browser_mark", text=f"From {state.range_start}").which = "START"
        row.operator("video_sprites.browser_mark", text=f"To {state.range_end}").which = "END"
        row = layout.row(align=True)
        row.prop(state, "range_start")
        row.prop(state, "range_end")
        row = layout.row(align=True)
        row.operator("video_sprites.tag_range", icon="ADD").remove = False
        row.operator("video_sprites.tag_range", text="Untag Range", icon="REMOVE").remove = True


classes = (VSPRITES_UL_constraints, VSPRITES_MT_constraint_add, VSPRITES_PT_actor, VSPRITES_PT_constraints,
           VSPRITES_PT_tagging)
