"""The Render panel: bake, plate, camera, render settings and buttons.

``draw()`` only reads: the bake state comes from :func:`scene.bake.bake_state`
(cheap: a text parse and a few ``isfile`` calls), the plate from the compositor.
The Render box's Engine, Samples and frame range (the scene's Start to End)
are what Render Animation and the command line's ``animate`` render with.
"""

import os
import textwrap

import bpy

from ..scene import bake, plate
from ..scene.camera import camera_summary


class VSPRITES_PT_render(bpy.types.Panel):
    """Bake the solved sprites, set the plate and camera, render."""

    bl_idname = "VSPRITES_PT_render"
    bl_label = "Bake and Render"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        settings = scene.video_sprites

        box = layout.box()
        box.label(text="Bake", icon="RENDER_RESULT")
        box.prop(settings, "bake_folder")
        box.prop(settings, "dissolve_jumps")
        box.operator("video_sprites.bake", icon="IMAGE_DATA")
        state = bake.bake_state_for_panel(scene)
        if state is None:
            box.label(text="Baked and up to date", icon="CHECKMARK")
        else:
            for k, line in enumerate(textwrap.wrap(state, 44) or [""]):
                box.label(text=line, icon="INFO" if k == 0 else "BLANK1")

        box = layout.box()
        box.label(text="Plate", icon="IMAGE_BACKGROUND")
        image = plate.plate_image(scene)
        box.label(text=os.path.basename(image.filepath) if image is not None else "No plate")
        row = box.row(align=True)
        row.operator("video_sprites.set_plate", text="Footage Background").from_library = True
        row.operator("video_sprites.set_plate", text="Image or Movie...").from_library = False
        row.operator("video_sprites.clear_plate", text="", icon="X")
        row = box.row(align=True)
        on = plate.shadow_catcher(scene)
        op = row.operator("video_sprites.shadow_catcher", text="Shadow Catcher (Cycles)",
                          icon="CHECKBOX_HLT" if on else "CHECKBOX_DEHLT", depress=on)
        op.enabled = not on

        box = layout.box()
        box.label(text="Camera", icon="CAMERA_DATA")
        cam = scene.camera
        if cam is None:
            box.label(text="No scene camera")
        elif cam.type == "CAMERA" and "video_sprites_model" in cam:  # made by Footage Camera / From File
            box.label(text=f"{cam.name}: {camera_summary(cam)}")
        else:
            box.label(text=cam.name)
        row = box.row(align=True)
        row.operator("video_sprites.camera_from_file", text="Footage Camera").from_library = True
        row.operator("video_sprites.camera_from_file", text="From File...").from_library = False

        box = layout.box()
        box.label(text="Render", icon="RENDER_ANIMATION")
        col = box.column(align=True)
        col.use_property_split = True
        col.prop(settings, "render_engine")
        col.prop(settings, "render_samples")
        col.prop(scene.render, "resolution_percentage", text="Resolution %")
        # The one frame-range rule, shared with animate's default (--frames overrides it there).
        col.label(text=f"Frames {scene.frame_start}-{scene.frame_end} (the scene's Start to End)", icon="TIME")
        col.prop(settings, "render_output")
        row = box.row(align=True)
        row.operator("video_sprites.render_animation", icon="RENDER_ANIMATION").movie = False
        row.operator("video_sprites.render_animation", text="With Movie").movie = True


classes = (VSPRITES_PT_render,)
