"""Sprite actors: planes that show one sprite of their library, facing the camera the footage had.

An actor is a mesh object with ``video_sprites_actor.is_actor`` set. Its quad
has the library raster's metric size, with the origin at the sprite's ground
point: column ``width / 2``, row ``ground_row`` (Section 2.1's billboard). How
it stands follows the library's camera model (the manifest's ``camera``):

* side-view and calibrated footage (``side``, ``pinhole``): upright, vertices
  in the object's XZ plane, face normal -Y, object rotation 0. A Locked Track
  constraint turns it about world Z to face the scene camera, the way the
  footage camera saw the subject.
* top-down footage (``topdown``): flat on the ground, face normal +Z, its
  image axes fixed to the ground the way the footage saw them (core's topdown
  camera: image x along world +x, image y, down, along world -y; a turned
  sprite is a turned picture in the library), and no Locked Track. The ground
  point is the raster's centre (``ground_row = height / 2``), the subject's
  centroid. The quad floats :data:`FLAT_LIFT` above its origin, so the
  ground's shadow catcher (z = 0) does not cut through it.
* oblique footage without calibration (``oblique``): flat too, the same way;
  its ground is the picture of the floor and its sprite stands up the
  picture from the feet (``ground_row`` of the upright raster), so under the
  Footage Camera (straight down over that picture) it shows where and as
  the footage did. Its sizes are the picture's, not the world's.

Its material is unshaded: Emission from the preview image's colour, mixed with
a Transparent BSDF by the image's alpha (straight alpha, as the library stores
it). The preview image belongs to the actor and holds one sprite at a time;
:func:`show_sprite` rewrites its pixels, skipping the write when that sprite is
already on show.
"""

import bpy
import numpy as np

from ..core.errors import VideoSpritesError
from .images import write_rgba
from .libraries import library_abspath, open_library
from .materials import unshaded_sprite

__all__ = ["actor_objects", "create_actor", "set_library", "face_camera", "lies_flat", "library_lies_flat",
           "show_sprite", "preview_image", "forget_shown", "FACE_CAMERA", "SPRITE_NODE", "FLAT_LIFT"]

#: name of the Locked Track constraint that faces the camera
FACE_CAMERA = "VS Face Camera"
#: name of the material's image node that shows the sprite
SPRITE_NODE = "VS Sprite"
#: metres a flat (top-down) actor's quad lies above its origin on the ground
FLAT_LIFT = 0.001

# image session_uid -> (library path, id of the opened Library, sprite) on show. The pixels of a
# generated image are not saved with the .blend, so the preview forgets this on load.
_shown = {}


def actor_objects(scene, selected_only=False):
    """The scene's sprite actors (objects with ``video_sprites_actor.is_actor``), in scene order."""
    out = []
    for obj in scene.objects:
        settings = getattr(obj, "video_sprites_actor", None)
        if settings is None or not settings.is_actor:
            continue
        if selected_only and not obj.select_get():
            continue
        out.append(obj)
    return out


def delta_to_world(obj):
    """The 3x3 map from ``obj.delta_location`` to a world offset (numpy).

    The solve keys ``delta_location``, which lives in the parent's space: the
    identity without a parent, the parent's (and parent-inverse) linear part
    with an object parent; for bone or vertex parents, the basis-to-world map
    (exact while no constraint moves the actor).
    """
    if obj.parent is None:
        return np.eye(3)
    if obj.parent_type == "OBJECT":
        m = obj.parent.matrix_world @ obj.matrix_parent_inverse
    else:
        m = obj.matrix_world @ obj.matrix_basis.inverted_safe()
    return np.array(m.to_3x3(), np.float64)


def anchor_world(obj):
    """Where ``obj`` stands in the world without its solved ``delta_location`` (numpy, (3,)).

    For an unparented actor that is its location; with an object parent, the
    parent's world matrix (and parent-inverse) applied to it.
    """
    loc = np.array(obj.location, np.float64)
    if obj.parent is None:
        return loc
    if obj.parent_type == "OBJECT":
        m = np.array(obj.parent.matrix_world @ obj.matrix_parent_inverse, np.float64)
    else:
        m = np.array(obj.matrix_world @ obj.matrix_basis.inverted_safe(), np.float64)
    return m[:3, :3] @ loc + m[:3, 3]


def _raster_size(library):
    r = library.raster
    return int(r["width"]), int(r["height"]), float(r["metres_per_pixel"]), int(r["ground_row"])


def library_lies_flat(library):
    """True when ``library`` (a core Library) was filmed from above: its actors lie on the ground."""
    camera = library.camera
    # an uncalibrated oblique library's ground is the picture's floor: its actors lie in that map, the
    # picture's up along +y, under the footage camera straight down (scene/camera.py)
    return isinstance(camera, dict) and camera.get("model") in ("topdown", "oblique")


def lies_flat(obj):
    """True when actor ``obj``'s plane lies flat (all its vertices at one height): a top-down actor."""
    mesh = getattr(obj, "data", None)
    verts = getattr(mesh, "vertices", None)
    if not verts:
        return False
    co = np.empty(3 * len(verts), np.float64)
    verts.foreach_get("co", co)
    co = co.reshape(-1, 3)
    extent = np.ptp(co, axis=0)
    return bool(extent[2] < 1e-6 and extent[0] > 0 and extent[1] > 0)


def _quad(library):
    """Vertices (4, 3) of the quad, origin at the ground point, counter-clockwise seen from the front.

    Upright: XZ plane, normal -Y, image up along +Z. Flat (top-down): XY plane
    at :data:`FLAT_LIFT`, normal +Z, image up (raster row 0) along +Y.
    """
    w, h, mpp, ground = _raster_size(library)
    half = 0.5 * w * mpp
    top, bottom = ground * mpp, -(h - ground) * mpp
    if library_lies_flat(library):
        z = FLAT_LIFT
        return np.array([(-half, bottom, z), (half, bottom, z), (half, top, z), (-half, top, z)], np.float32)
    return np.array([(-half, 0.0, bottom), (half, 0.0, bottom), (half, 0.0, top), (-half, 0.0, top)], np.float32)


def _build_mesh(name, library):
    mesh = bpy.data.meshes.new(name)
    # Counter-clockwise seen from the front (-Y upright, +Z flat), so the face normal points there;
    # UV (0, 0) is the image's bottom left.
    mesh.from_pydata(_quad(library).tolist(), [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", np.array([(0, 0), (1, 0), (1, 1), (0, 1)], np.float32).ravel())
    mesh.update()
    return mesh


def _new_material(name, image):
    mat = bpy.data.materials.new(name)
    unshaded_sprite(mat, image, SPRITE_NODE, shadow_method="HASHED")
    return mat


def _new_image(name, library):
    w, h, _, _ = _raster_size(library)
    image = bpy.data.images.new(name, width=w, height=h, alpha=True)
    image.alpha_mode = "STRAIGHT"
    return image


def preview_image(obj):
    """The image ``obj``'s material shows, or None when its material was replaced."""
    mat = obj.active_material
    tree = mat.node_tree if mat is not None else None
    node = tree.nodes.get(SPRITE_NODE) if tree is not None else None
    return getattr(node, "image", None)


def _open(library_item):
    path = library_abspath(library_item)
    if not path:
        raise VideoSpritesError(f"sprite library {library_item.name!r} has no folder set")
    try:
        library = open_library(path)
    except VideoSpritesError as err:
        raise VideoSpritesError(f"sprite library {library_item.name!r}: {err}; relink it in the Libraries list",
                                path=path) from None
    if len(library) == 0:
        raise VideoSpritesError(f"sprite library {library_item.name!r} holds no sprites", path=path)
    return library


def face_camera(obj, camera):
    """Make (or re-target) ``obj``'s Locked Track to ``camera``: -Y towards it, turning about Z.

    An actor that lies flat (top-down footage) faces up whatever the camera:
    its Locked Track, if it has one, is removed.

    Returns the constraint, or None when there is no camera and no constraint
    yet, or the actor lies flat.
    """
    con = obj.constraints.get(FACE_CAMERA)
    if con is not None and (con.type != "LOCKED_TRACK" or lies_flat(obj)):
        obj.constraints.remove(con)
        con = None
    if lies_flat(obj):
        return None
    if con is None:
        if camera is None:
            return None
        con = obj.constraints.new("LOCKED_TRACK")
        con.name = FACE_CAMERA
    con.target = camera
    con.track_axis = "TRACK_NEGATIVE_Y"
    con.lock_axis = "LOCK_Z"
    return con


def create_actor(context, library_item, name=None, location=None):
    """Add a sprite actor for ``library_item`` (a row of the scene's Libraries list).

    Parameters
    ----------
    context : bpy.types.Context
    library_item : VSPRITES_PG_library
    name : str, optional
        Object name; the library's name without its extension by default.
    location : sequence of 3 float, optional
        The anchor (the object's location); the origin by default.

    Returns
    -------
    bpy.types.Object
        Linked into the active collection: flat on the ground for a top-down
        library, else upright and facing the scene camera when there is one.

    Raises
    ------
    VideoSpritesError
        When the library's folder is unset, gone or not a library; nothing is created then.
    """
    library = _open(library_item)
    scene = context.scene
    name = name or library_item.name.rsplit(".", 1)[0] or "Sprite Actor"
    mesh = _build_mesh(name, library)
    obj = bpy.data.objects.new(name, mesh)
    if location is not None:
        obj.location = location
    image = _new_image(f"VS Sprite {obj.name}", library)
    mesh.materials.append(_new_material(f"VS Sprite {obj.name}", image))
    settings = obj.video_sprites_actor
    settings.library = library_item.name  # before is_actor: the library's update callback waits for it
    settings.is_actor = True
    settings.frame_start = scene.frame_start
    settings.frame_end = scene.frame_end
    settings.sprite = 0
    context.view_layer.active_layer_collection.collection.objects.link(obj)
    face_camera(obj, scene.camera)
    show_sprite(obj, library, 0)
    return obj


def set_library(obj, library_item):
    """Switch actor ``obj`` to ``library_item``: new plane size and image size, sprite re-shown.

    A library filmed another way (top-down after side view, say) lays the
    plane down or stands it up, and drops or adds its Locked Track.

    Raises VideoSpritesError (nothing changed) when the library cannot be opened.
    """
    library = _open(library_item)
    was_flat = lies_flat(obj)
    mesh = obj.data
    if len(mesh.vertices) == 4:
        mesh.vertices.foreach_set("co", _quad(library).ravel())
        mesh.update()
    else:  # the artist edited the quad: start from a fresh one
        old = obj.data
        obj.data = _build_mesh(old.name, library)
        for mat in old.materials:
            obj.data.materials.append(mat)
        if old.users == 0:
            bpy.data.meshes.remove(old)
    con = obj.constraints.get(FACE_CAMERA)
    if lies_flat(obj) and con is not None:
        face_camera(obj, None)  # laid down: no Locked Track
    elif was_flat and not lies_flat(obj):  # stood up: face the scene camera, as a new actor does
        face_camera(obj, getattr(getattr(bpy.context, "scene", None), "camera", None))
    settings = obj.video_sprites_actor
    if settings.library != library_item.name:  # set from the panel, it is already; setting it calls us again
        settings.library = library_item.name
    image = preview_image(obj)
    w, h, _, _ = _raster_size(library)
    if image is None:
        image = _new_image(f"VS Sprite {obj.name}", library)
        obj.data.materials.clear()
        obj.data.materials.append(_new_material(f"VS Sprite {obj.name}", image))
    elif tuple(image.size) != (w, h):
        image.scale(w, h)
    _shown.pop(image.session_uid, None)
    show_sprite(obj, library, min(settings.sprite, len(library) - 1))
    return obj


def show_sprite(obj, library, sprite):
    """Show sprite ``sprite`` of ``library`` (a core Library) on actor ``obj``.

    The pixels are written only when another sprite was on show; an image of
    another size (a different library) is resized first.

    Returns
    -------
    bool
        True when the pixels were written.
    """
    sprite = int(sprite)
    if not 0 <= sprite < len(library):
        raise VideoSpritesError(f"actor {obj.name!r}: sprite {sprite} is outside its library "
                                f"({len(library)} sprites)", actor=obj.name)
    image = preview_image(obj)
    if image is None:
        return False
    key = (library.path, id(library), sprite)
    uid = image.session_uid
    if _shown.get(uid) == key:
        return False
    write_rgba(image, library.rgba[sprite])
    _shown[uid] = key
    return True


def forget_shown():
    """Forget which sprites are on show (after loading a file, whose preview images start blank)."""
    _shown.clear()
