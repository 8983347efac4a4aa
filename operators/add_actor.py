"""Add Sprite Actor, and Face Camera for actors made before the camera.

Add Sprite Actor puts a sprite plane of a listed library at the 3D cursor,
dropped onto the ground (z = 0): upright and facing the scene camera, or
lying flat for top-down footage (:func:`scene.actors.create_actor`). Face
Camera points every upright actor's Locked Track at the scene's camera, for a
camera added or replaced later (flat actors face up and keep no Locked Track).
"""

import bpy
from bpy.props import StringProperty

from ..core.errors import VideoSpritesError
from ..scene import actors, libraries
from ._report import reports_errors


def _library_names(self, context, edit_text):
    return [item.name for item in context.scene.video_sprites.libraries if edit_text.lower() in item.name.lower()]


def _show_materials(context):
    """Switch a 3D view in Solid shading to Material Preview, where the sprites show.

    Solid shading draws the plane in its material's flat colour: a newcomer
    would see grey cards and think the sprites were missing.
    """
    space = getattr(context, "space_data", None)
    if space is not None and space.type == "VIEW_3D" and space.shading.type == "SOLID":
        space.shading.type = "MATERIAL"


class VIDEO_SPRITES_OT_add_actor(bpy.types.Operator):
    """Add a sprite actor of a listed library at the 3D cursor, on the ground, facing the camera"""

    bl_idname = "video_sprites.add_actor"
    bl_label = "Add Sprite Actor"
    bl_options = {"REGISTER", "UNDO"}

    library: StringProperty(name="Library", search=_library_names,
                            description="Sprite library of the new actor; empty takes the active library")

    @classmethod
    def poll(cls, context):
        if context.scene is None or not context.scene.video_sprites.libraries:
            cls.poll_message_set("The scene lists no sprite library; import footage or add a library folder first")
            return False
        return True

    def _library_item(self, context):
        settings = context.scene.video_sprites
        if self.library:
            item = libraries.library_item(context.scene, self.library)
            if item is None:
                raise VideoSpritesError(f"no sprite library named {self.library!r} is listed on the scene")
            return item
        if not 0 <= settings.active_library < len(settings.libraries):
            raise VideoSpritesError("no sprite library is active; choose one in the Libraries list")
        return settings.libraries[settings.active_library]

    @reports_errors
    def execute(self, context):
        item = self._library_item(context)
        cursor = context.scene.cursor.location
        obj = actors.create_actor(context, item, location=(cursor.x, cursor.y, 0.0))
        self.library = item.name
        for other in context.view_layer.objects:
            if other.select_get():
                other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        _show_materials(context)
        if context.scene.camera is None and not actors.lies_flat(obj):
            self.report({"WARNING"}, f"Added {obj.name!r}; the scene has no camera to face "
                                     "(add one, then use Face Camera)")
        else:
            self.report({"INFO"}, f"Added sprite actor {obj.name!r} of library {item.name!r}")
        return {"FINISHED"}


class VIDEO_SPRITES_OT_face_camera(bpy.types.Operator):
    """Turn every upright sprite actor to face the scene's camera (about world Z); flat ones face up"""

    bl_idname = "video_sprites.face_camera"
    bl_label = "Face Camera"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        scene = context.scene
        if scene is None or scene.camera is None:
            cls.poll_message_set("The scene has no camera")
            return False
        if not actors.actor_objects(scene):
            cls.poll_message_set("The scene has no sprite actor")
            return False
        return True

    def execute(self, context):
        scene = context.scene
        objs = actors.actor_objects(scene)
        flat = 0
        for obj in objs:
            actors.face_camera(obj, scene.camera)
            flat += actors.lies_flat(obj)
        turned = len(objs) - flat
        message = f"{turned} actor{'s' if turned != 1 else ''} face {scene.camera.name!r}"
        if flat:
            message += (f"; {flat} lie{'s' if flat == 1 else ''} flat (top-down footage) and "
                        f"face{'s' if flat == 1 else ''} up")
        self.report({"INFO"}, message)
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_add_actor, VIDEO_SPRITES_OT_face_camera)
