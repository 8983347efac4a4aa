"""The Transitions sub-panel of the Video Sprites sidebar tab.

Shows the counts of the last Find Transitions, a button for the picture of the
transition structure, and the labelling session: the pair on show, Accept /
Reject / Skip, Retrain and the label counts. ``draw()`` only reads
``WindowManager.video_sprites_transitions`` (set by the operators).
"""

import bpy

from ..scene.libraries import library_abspath


def _active_path(context):
    settings = context.scene.video_sprites
    if not 0 <= settings.active_library < len(settings.libraries):
        return None
    return library_abspath(settings.libraries[settings.active_library])


class VSPRITES_PT_transitions(bpy.types.Panel):
    """Transitions of the active library and labelling."""

    bl_idname = "VSPRITES_PT_transitions"
    bl_label = "Transitions"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"
    bl_parent_id = "VSPRITES_PT_main"

    @classmethod
    def poll(cls, context):
        return hasattr(context.window_manager, "video_sprites_transitions")

    def draw(self, context):
        layout = self.layout
        state = context.window_manager.video_sprites_transitions
        path = _active_path(context)
        if path is None:
            layout.label(text="No active library", icon="INFO")
            return
        if state.library_path == path and state.transitions >= 0:
            col = layout.column(align=True)
            col.label(text=f"Transitions kept: {state.transitions}")
            col.label(text=f"Mean per frame: {state.mean_per_frame:.2f}")
            col.label(text=f"Frames with none: {state.frames_with_none}")
            col.label(text=f"Stage 1 rejected: {state.stage1_rejection * 100:.2f}%")
            layout.operator("video_sprites.show_transitions", icon="IMAGE_DATA")
        else:
            layout.label(text="Find Transitions to see them here")

        job = context.window_manager.video_sprites_job
        if state.label_library != path:
            return
        box = layout.box()
        box.label(text="Labelling", icon="CHECKMARK")
        if job.running:
            box.label(text=f"{job.label}: {job.message or 'working'} (Esc cancels)", icon="SORTTIME")
        if state.label_a >= 0:
            box.label(text=f"Pair {state.label_a} / {state.label_b} (image: VS Transition Pair)")
            box.label(text=state.label_message)
            row = box.row(align=True)
            row.operator("video_sprites.label_pair", text="Accept", icon="CHECKMARK").action = "ACCEPT"
            row.operator("video_sprites.label_pair", text="Reject", icon="X").action = "REJECT"
            row.operator("video_sprites.label_pair", text="Skip", icon="FORWARD").action = "SKIP"
        else:
            box.label(text=state.label_message or "no pair on show")
        box.label(text=f"Labels: {state.label_accepted} accepted, {state.label_rejected} rejected")
        if state.label_cv >= 0:
            box.label(text=f"Cross-validated accuracy: {state.label_cv * 100:.0f}%")
        row = box.row(align=True)
        row.operator("video_sprites.retrain_transitions", icon="FILE_REFRESH")
        row.operator("video_sprites.end_labelling", text="Done", icon="PANEL_CLOSE")


classes = (VSPRITES_PT_transitions,)
