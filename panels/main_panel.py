"""The "Video Sprites" tab of the 3D view's sidebar (N panel).

Lists the scene's sprite libraries (with buttons to add a folder, remove a
row and relink a moved one), offers the add-on's actions and shows the
progress of a running job. ``draw()`` only reads properties: the list lives on
``Scene.video_sprites``, the progress on ``WindowManager.video_sprites_job``
(updated by :class:`operators._job.BackgroundJob`).
"""

import bpy

#: (operator idname, button text, icon) in workflow order. A button is drawn
#: only once its operator is registered, so the panel works while operators
#: are still being added; each operator's poll() greys its button out when it
#: does not apply.
ACTIONS = (
    ("video_sprites.import_footage", "Import Footage", "FILE_MOVIE"),
    ("video_sprites.find_transitions", "Find Transitions", "GRAPH"),
    ("video_sprites.label_transitions", "Label Transitions", "CHECKMARK"),
)

#: (operator idname, button text, icon): calibrating the active library's camera (scene/calibration.py)
CALIBRATE_ACTIONS = (
    ("video_sprites.calibrate_from_markers", "Calibrate From Markers", "TRACKER"),
    ("video_sprites.calibrate_from_camera", "Calibrate From Camera", "CAMERA_DATA"),
)

#: the calibration markers' collection (scene.calibration.MARKER_COLLECTION; panels import no scene code)
MARKER_COLLECTION = "Calibration Markers"

#: buttons beside the Libraries list: add a folder, remove the row, relink it
LIST_ACTIONS = (
    ("video_sprites.add_library", "ADD"),
    ("video_sprites.remove_library", "REMOVE"),
    ("video_sprites.relink_library", "FILE_FOLDER"),
)

# Blender 4.0 added UILayout.progress; older builds get a slider instead.
_HAS_PROGRESS = "progress" in bpy.types.UILayout.bl_rna.functions


def operator_registered(idname):
    """Whether the operator ``"module.name"`` is registered with Blender."""
    module, _, name = idname.partition(".")
    return hasattr(bpy.types, f"{module.upper()}_OT_{name}")


class VSPRITES_UL_libraries(bpy.types.UIList):
    """One row per sprite library: its name and sprite count."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        # A label, not an editable name: actors refer to their library by this name.
        row.label(text=item.name, icon="RENDERLAYERS")
        row.label(text=str(item.count))


class VSPRITES_UL_markers(bpy.types.UIList):
    """One row per calibration marker: its name and its floor coordinates (editable)."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False, icon="EMPTY_DATA")
        marker = getattr(item, "video_sprites_marker", None)
        if marker is not None:
            row.prop(marker, "floor_x", text="X")
            row.prop(marker, "floor_y", text="Y")


class VSPRITES_PT_main(bpy.types.Panel):
    """Sprite libraries, actions and job progress."""

    bl_idname = "VSPRITES_PT_main"
    bl_label = "Video Sprites"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.video_sprites
        job = context.window_manager.video_sprites_job

        layout.label(text="Sprite Libraries")
        row = layout.row()
        row.template_list("VSPRITES_UL_libraries", "", settings, "libraries",
                          settings, "active_library", rows=3)
        side = row.column(align=True)
        for idname, icon in LIST_ACTIONS:
            if operator_registered(idname):
                side.operator(idname, text="", icon=icon)
        if 0 <= settings.active_library < len(settings.libraries):
            # Shown, not edited here: Relink checks a new folder before taking it.
            layout.label(text=settings.libraries[settings.active_library].path, icon="FILE_FOLDER")
            if operator_registered("video_sprites.match_frame_rate"):
                layout.operator("video_sprites.match_frame_rate", icon="TIME")
        elif not settings.libraries:
            layout.label(text="Import footage or add a library folder", icon="INFO")

        actions = layout.column(align=True)
        # One job at a time: the BackgroundJob progress is a single slot.
        actions.enabled = not job.running
        for idname, text, icon in ACTIONS:
            if operator_registered(idname):
                actions.operator(idname, text=text, icon=icon)

        draw_calibration(layout, settings, job)

        if job.running:
            box = layout.box()
            if _HAS_PROGRESS:
                box.progress(text=job.label, factor=job.progress, type="BAR")
            else:
                box.prop(job, "progress", text=job.label, slider=True)
            if job.message:
                box.label(text=job.message)
            box.label(text="Esc cancels", icon="CANCEL")


def draw_calibration(layout, settings, job):
    """Markers with their floor coordinates, the two calibration routes and the last fit."""
    if not operator_registered(CALIBRATE_ACTIONS[0][0]):
        return
    box = layout.box()
    box.label(text="Calibration", icon="CAMERA_DATA")
    coll = bpy.data.collections.get(MARKER_COLLECTION)
    if coll is not None and coll.objects:
        row = box.row()
        row.template_list("VSPRITES_UL_markers", "", coll, "objects", settings, "active_marker", rows=4)
        side = row.column(align=True)
        side.operator("video_sprites.add_calibration_marker", text="", icon="ADD")
        side.operator("video_sprites.remove_calibration_marker", text="", icon="REMOVE")
    else:
        box.label(text="Mark four or more floor points on the plate", icon="INFO")
    row = box.row(align=True)
    row.operator("video_sprites.add_calibration_marker", text="Add Marker", icon="EMPTY_DATA")
    row.operator("video_sprites.add_calibration_rectangle", text="Add Rectangle", icon="MESH_PLANE")
    col = box.column(align=True)
    col.enabled = not job.running
    for idname, text, icon in CALIBRATE_ACTIONS:
        col.operator(idname, text=text, icon=icon)
    if settings.calibration_report:
        box.label(text=settings.calibration_report, icon="CHECKMARK")


classes = (VSPRITES_UL_libraries, VSPRITES_UL_markers, VSPRITES_PT_main)
