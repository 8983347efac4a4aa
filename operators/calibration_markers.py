"""Calibration markers: empties on the footage frame with their floor coordinates (:mod:`scene.calibration`).

Add Calibration Marker puts one on the floor near the centre of the scene
camera's view; Add Calibration Rectangle four, at the corners of a known
floor rectangle; Remove Calibration Marker deletes the active row's. The
artist moves each onto its point of the picture in camera view and types its
floor coordinates in the sidebar's marker list.
"""

import bpy
from bpy.props import FloatProperty

from ..core.errors import VideoSpritesError
from ..scene import calibration
from ._report import reports_errors


class VIDEO_SPRITES_OT_add_calibration_marker(bpy.types.Operator):
    """Add a calibration marker: move it onto a floor point of the footage in camera view and give that point's floor coordinates"""

    bl_idname = "video_sprites.add_calibration_marker"
    bl_label = "Add Calibration Marker"
    bl_options = {"REGISTER", "UNDO"}

    floor_x: FloatProperty(name="Floor X", default=0.0, unit="LENGTH",
                           description="The marked point's X on the real floor, metres")
    floor_y: FloatProperty(name="Floor Y", default=0.0, unit="LENGTH",
                           description="The marked point's Y on the real floor, metres")

    @reports_errors
    def execute(self, context):
        scene = context.scene
        obj = calibration.add_marker(scene, (self.floor_x, self.floor_y))
        scene.video_sprites.active_marker = calibration.marker_objects(scene).index(obj)
        n = len(calibration.marker_objects(scene))
        more = f"; {4 - n} more needed" if n < 4 else ""
        self.report({"INFO"}, f"added {obj.name} at floor ({self.floor_x:g}, {self.floor_y:g}) m: move it onto "
                              f"that point of the picture in camera view{more}")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_add_calibration_rectangle(bpy.types.Operator):
    """Add four calibration markers at the corners of a known floor rectangle (a rug, a tile, a box): move each onto its corner of the picture"""

    bl_idname = "video_sprites.add_calibration_rectangle"
    bl_label = "Add Calibration Rectangle"
    bl_options = {"REGISTER", "UNDO"}

    width: FloatProperty(name="Width", default=1.0, min=0.0, unit="LENGTH",
                         description="The rectangle's side along floor X, metres")
    depth: FloatProperty(name="Depth", default=1.0, min=0.0, unit="LENGTH",
                         description="The rectangle's side along floor Y, metres")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    @reports_errors
    def execute(self, context):
        objs = calibration.add_rectangle(context.scene, self.width, self.depth)
        self.report({"INFO"}, f"added {', '.join(o.name for o in objs)} at the corners of a {self.width:g} x "
                              f"{self.depth:g} m rectangle: move each onto its corner of the picture")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_remove_calibration_marker(bpy.types.Operator):
    """Delete the calibration marker of the list's active row"""

    bl_idname = "video_sprites.remove_calibration_marker"
    bl_label = "Remove Calibration Marker"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not calibration.marker_objects(context.scene):
            cls.poll_message_set("There are no calibration markers")
            return False
        return True

    @reports_errors
    def execute(self, context):
        scene = context.scene
        markers = calibration.marker_objects(scene)
        k = scene.video_sprites.active_marker
        if not 0 <= k < len(markers):
            raise VideoSpritesError("no calibration marker is active; pick one in the marker list")
        name = markers[k].name
        bpy.data.objects.remove(markers[k])
        scene.video_sprites.active_marker = max(min(k, len(markers) - 2), 0)
        self.report({"INFO"}, f"removed {name}")
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_add_calibration_marker, VIDEO_SPRITES_OT_add_calibration_rectangle,
           VIDEO_SPRITES_OT_remove_calibration_marker)
