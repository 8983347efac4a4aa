"""Import Footage: a clip (or image sequence) becomes a sprite library on disk,
listed on the scene. The extraction runs in a worker thread (see ``_job``).

The library folder is checked before the job starts (a file in its place or a
folder that cannot be made is refused, naming it); it is made only for the
job and removed again when the job fails or is cancelled, so a failed import
leaves nothing behind.
"""

import os

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, StringProperty

from ..core.errors import VideoSpritesError
from ..core.extraction.extract import ExtractOptions, extract, library_paths
from ..core.extraction.options import CLI_CALIBRATE, CLI_CLEAN_PLATE, CLI_NO_TURNS, CLI_SCALE, CLI_TOPDOWN
from ..core.io.atomic import probe_writable
from ..scene.libraries import add_library
from ._job import BackgroundJob, job_idle

VIDEO_EXTENSIONS = ("mp4", "mov", "avi", "mkv", "webm", "m4v", "mpg", "mpeg")
IMAGE_EXTENSIONS = ("png", "jpg", "jpeg", "tif", "tiff", "bmp", "exr", "webp")


#: core's command-line remedies (core/extraction/options.py) and what Blender calls them
BLENDER_WORDS = (
    (CLI_CLEAN_PLATE, "Clean Plate or Clean Plate Frame in Import Footage's options"),
    (CLI_CALIBRATE, "calibrate the camera (Calibrate From Markers or Calibrate From Camera, in the Video Sprites "
                    "sidebar's Calibration box), which extracts the library again with it"),
    (CLI_NO_TURNS, "set Turns to Auto or None"),
    (CLI_TOPDOWN, "set Camera Model to Top-Down"),
    (CLI_SCALE, "Known Length and Between or Subject Height (or a calibrated Camera)"),
)


def blender_words(text):
    """Core's summary lines and messages with the command line's remedies in the Import Footage options' words."""
    for cli, words in BLENDER_WORDS:
        text = text.replace(cli, words)
    return text


def default_library_dir(footage):
    """Beside the .blend (``//video_sprites``) when it is saved, else beside the footage."""
    if bpy.data.filepath:
        return bpy.path.abspath("//video_sprites")
    return os.path.join(os.path.dirname(os.path.abspath(footage)), "video_sprites")


def check_library_folder(folder):
    """Refuse a library folder that is a file, sits under a file, or cannot be made or written.

    Returns the folders that would have to be made (outermost first) so the
    job can make them and take them away again if it fails.

    Raises
    ------
    VideoSpritesError
        Naming the folder and why.
    """
    folder = os.path.normpath(os.path.abspath(folder))
    missing = []
    probe = folder
    while not os.path.isdir(probe):
        if os.path.lexists(probe):
            why = "is a file, not a folder" if probe == folder else f"cannot be created: {probe} is a file"
            raise VideoSpritesError(f"library folder {folder} {why}; choose another Library Folder", path=folder)
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        missing.append(probe)
        probe = parent
    try:
        probe_writable(probe)
    except OSError as err:
        doing = "cannot be created in" if missing else "is not writable:"
        raise VideoSpritesError(f"library folder {folder} {doing} {probe} (cannot write there: {err.strerror}); "
                                "choose another Library Folder", path=folder) from None
    return list(reversed(missing))


def _remove_made(made):
    # Innermost first; a folder something else wrote into meanwhile stays.
    for path in reversed(made):
        try:
            os.rmdir(path)
        except OSError:
            break


def _in_blender_words(err):
    """``err`` with its command-line remedies in Blender's words (the same fields)."""
    out = type(err)(blender_words(str(err)))
    out.__dict__.update(err.__dict__)
    return out


class VIDEO_SPRITES_OT_import_footage(BackgroundJob, bpy.types.Operator):
    """Key a clip of a subject moving on a floor into a sprite library"""

    bl_idname = "video_sprites.import_footage"
    bl_label = "Import Footage"
    bl_options = {"REGISTER", "UNDO"}
    job_label = "Import Footage"

    filepath: StringProperty(name="Footage", subtype="FILE_PATH", options={"SKIP_SAVE"})
    filter_glob: StringProperty(default=";".join(f"*.{e}" for e in VIDEO_EXTENSIONS + IMAGE_EXTENSIONS),
                                options={"HIDDEN"})
    image_sequence: BoolProperty(name="Image Sequence",
                                 description="Use every image in the chosen file's folder, in name order")
    key: EnumProperty(name="Key", default="auto", items=(
        ("auto", "Auto", "Decide from the footage (green screen, background subtraction or alpha)"),
        ("chroma", "Chroma Key", "Green (or other colour) screen"),
        ("difference", "Background Subtraction", "Static camera, no screen"),
        ("alpha", "Alpha", "Images that already carry alpha"),
    ))
    mirror: BoolProperty(name="Mirror", default=True,
                         description="Add a mirrored copy of every sprite (doubles the data)")
    turns: EnumProperty(name="Turns", default="auto", items=(
        ("auto", "Auto", "Quarter turns where the footage is seen from above (top-down), none where the subject "
                         "stands upright (side, oblique or calibrated views)"),
        ("1", "None", "Sprites as recorded"),
        ("2", "Half Turn", "Seen from above: add every sprite turned by 180 degrees, with its motion"),
        ("4", "Quarter Turns", "Seen from above: add every sprite turned by 90, 180 and 270 degrees, with its "
                               "motion (four times the data; footage that rarely heads one way gets runs that do)"),
    ))
    camera_file: StringProperty(name="Camera", subtype="FILE_PATH",
                                description="Ground-calibrated CAMERA.json; empty means an uncalibrated view "
                                            "(Camera Model)")
    camera_model: EnumProperty(name="Camera Model", default="auto", items=(
        ("auto", "Auto", "Without a camera file: tell a level side view, an oblique view (an elevated, tilted "
                         "camera) and a view from above apart by the footage"),
        ("topdown", "Top-Down", "Seen from straight above: the ground position is the centroid"),
        ("side", "Side View", "A level camera from the side: ground from the lowest point, motion across "
                              "the picture only"),
        ("oblique", "Oblique", "An elevated, tilted camera without calibration: positions in the picture, sizes "
                               "and speeds unknown (calibrate for true ones)"),
    ))
    scale: FloatProperty(name="Scale", default=0.0, min=0.0, soft_max=0.1, precision=4, unit="LENGTH",
                         description="Metres per pixel without a camera file (0: from Known Length or "
                                     "Subject Height, else 1 mm per pixel is assumed)")
    known_length: FloatProperty(name="Known Length", default=0.0, min=0.0, unit="LENGTH",
                                description="A length in the footage (an arena's diameter) that sets the scale "
                                            "(0: none); it lies between the pixels of Between")
    between: FloatVectorProperty(name="Between", size=4, default=(0.0, 0.0, 0.0, 0.0),
                                 description="X1, Y1, X2, Y2: the pixels the known length lies between")
    subject_height: FloatProperty(name="Subject Height", default=0.0, min=0.0, unit="LENGTH",
                                  description="The subject's height, setting a side view's scale (0: none)")
    register: EnumProperty(name="Register", default="auto", items=(
        ("auto", "Auto", "Register frames to the background when the footage shows the camera moving"),
        ("on", "On", "The camera moves: register every frame to the background"),
        ("off", "Off", "Keep positions in the picture's frame"),
    ))
    subjects: IntProperty(name="Subjects", default=1, min=1, max=16,
                          description="Track this many subjects, each into its own library")
    min_motion: FloatProperty(name="Min Motion", default=0.0, min=0.0, unit="VELOCITY",
                              description="Drop frames whose subject moves slower than this")
    clean_plate: StringProperty(name="Clean Plate", subtype="FILE_PATH",
                                description="An image of the empty scene, used as the background instead of the "
                                            "median of the frames (for a subject that sits still); empty: none")
    clean_plate_frame: IntProperty(name="Clean Plate Frame", default=-1, min=-1,
                                   description="A frame of the clip that shows the empty scene, used as the "
                                               "background (-1: none)")
    start: IntProperty(name="Start", default=0, min=0,
                       description="First frame of the footage to use (0: its first; frames count from 0, as the "
                                   "summary counts them)")
    stop: IntProperty(name="Stop", default=0, min=0,
                      description="Use the frames before this one (0: to the end of the footage)")
    library_dir: StringProperty(name="Library Folder", subtype="DIR_PATH",
                                description="Where the library goes (default: video_sprites beside the .blend)")
    overwrite: BoolProperty(name="Overwrite", description="Replace an existing library of the same name")

    @classmethod
    def poll(cls, context):
        return job_idle(cls, context)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for name in ("image_sequence", "key", "mirror", "turns", "camera_file", "camera_model", "scale", "known_length",
                     "between", "subject_height", "register", "subjects", "min_motion", "clean_plate",
                     "clean_plate_frame", "start", "stop", "library_dir",
                     "overwrite"):
            layout.prop(self, name)

    def invoke(self, context, event):
        if not self.filepath:
            context.window_manager.fileselect_add(self)
            self._browsing = True
            return {"RUNNING_MODAL"}
        return BackgroundJob.invoke(self, context, event)

    def execute(self, context):
        if getattr(self, "_browsing", False) and context.window is not None:
            # Chosen in the file browser: run again as a modal job with the
            # same settings so the UI stays live during extraction.
            self._browsing = False
            settings = {p.identifier: getattr(self, p.identifier) for p in self.properties.bl_rna.properties
                        if p.identifier not in ("rna_type", "filter_glob")}
            return bpy.ops.video_sprites.import_footage("INVOKE_DEFAULT", **settings)
        return BackgroundJob.execute(self, context)

    # -- BackgroundJob ------------------------------------------------------
    def prepare(self, context):
        footage = bpy.path.abspath(self.filepath)
        if not footage:
            raise VideoSpritesError("Import Footage: choose a video file or an image of a sequence")
        if self.image_sequence and not os.path.isdir(footage):
            footage = os.path.dirname(footage)
        if not os.path.exists(footage):
            raise VideoSpritesError(f"{footage}: no such file")
        folder = bpy.path.abspath(self.library_dir) if self.library_dir else default_library_dir(footage)
        stem = os.path.splitext(os.path.basename(os.path.normpath(footage)))[0]
        dest = os.path.join(folder, stem + ".sprites")
        camera = bpy.path.abspath(self.camera_file) if self.camera_file else None
        if self.clean_plate and self.clean_plate_frame >= 0:
            raise VideoSpritesError("Import Footage: give a Clean Plate image or a Clean Plate Frame, not both")
        clean_plate = (bpy.path.abspath(self.clean_plate) if self.clean_plate
                       else int(self.clean_plate_frame) if self.clean_plate_frame >= 0 else None)
        uncalibrated = camera is None
        turns = "auto" if self.turns == "auto" else int(self.turns)
        options = ExtractOptions(key=self.key, mirror=self.mirror, turns=turns, subjects=self.subjects,
                                 min_motion=self.min_motion, register=self.register,
                                 camera_model=self.camera_model if uncalibrated else "auto",
                                 scale=self.scale if uncalibrated and self.scale > 0 else None,
                                 known_length=self.known_length if uncalibrated and self.known_length > 0 else None,
                                 between=tuple(self.between) if uncalibrated and self.known_length > 0 else None,
                                 subject_height=(self.subject_height if uncalibrated and self.subject_height > 0
                                                 else None),
                                 clean_plate=clean_plate, start=self.start,
                                 stop=self.stop if self.stop > 0 else None)
        try:
            options.validate()
        except VideoSpritesError as err:
            raise _in_blender_words(err) from None
        overwrite = self.overwrite
        to_make = check_library_folder(folder)
        for path in library_paths(dest, self.subjects):
            if os.path.exists(path) and not overwrite:
                raise VideoSpritesError(f"{path} already exists; tick Overwrite to replace it", path=path)

        def work(progress, cancel, improve):
            made = []
            try:
                for path in to_make:
                    if not os.path.isdir(path):
                        os.mkdir(path)
                        made.append(path)
                return extract(footage, dest, camera=camera, options=options, overwrite=overwrite,
                               progress=progress, cancel=cancel)
            except VideoSpritesError as err:
                _remove_made(made)
                raise _in_blender_words(err) from None
            except OSError as err:
                _remove_made(made)
                raise VideoSpritesError(f"cannot write the library in {folder}: {err.strerror or err}",
                                        path=folder) from None
            except BaseException:
                _remove_made(made)
                raise

        return work

    def finish(self, context, result):
        scene = context.scene
        counts = [kept * result.copies for kept in result.kept]
        for path, count in zip(result.libraries, counts):
            add_library(scene, path, count=count)
        # add_library makes the row it wrote active, also a row listed before; the first subject's it is.
        add_library(scene, result.libraries[0], count=counts[0])
        self.report({"INFO"}, "; ".join(blender_words(line) for line in result.summary()))
        for note in result.notes:
            self.report({"WARNING"}, blender_words(note))
        return {"FINISHED"}


classes = (VIDEO_SPRITES_OT_import_footage,)
