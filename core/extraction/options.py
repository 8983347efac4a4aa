"""What :func:`core.extraction.extract.extract` is asked to do, and what it did.

:class:`ExtractOptions` holds every parameter (all recorded in the library's
manifest) and checks them before any frame is read; :class:`ExtractResult` is
the summary, with the camera model used and the frames dropped by reason.
"""

import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import VideoSpritesError

__all__ = ["ExtractOptions", "ExtractResult", "DROP_REASONS", "CAMERA_LABELS", "CAMERA_MODELS", "still_subject",
           "CLI_CLEAN_PLATE", "CLI_CALIBRATE", "CLI_NO_TURNS", "CLI_TOPDOWN", "CLI_SCALE"]

#: why a frame gives no sprite, as counted in the summary and the manifest; with several
#: subjects, ``merged``: the subject shares one blob with another, ``identity``: the
#: library's subject is gone and another is in view (it does not take the library, see
#: :class:`core.extraction.sprites.Identities`)
DROP_REASONS = ("missing", "border", "cut", "merged", "still", "identity")

#: the camera models as the summary names them
CAMERA_LABELS = {"pinhole": "calibrated", "topdown": "top-down", "side": "side view",
                 "oblique": "oblique, uncalibrated"}

#: the uncalibrated models ``camera_model`` may choose (besides ``auto``)
CAMERA_MODELS = ("topdown", "side", "oblique")

# How the command line words its remedies, as core's messages put them (other front ends put
# their own words in their place: see operators/import_footage.py blender_words).
#: calibrating the camera, for an oblique view's sizes
CLI_CALIBRATE = ("calibrate the camera (calibrate --points POINTS.csv --footage FOOTAGE -o CAMERA.json, with four "
                 "or more floor points: pixel u,v and ground x,y in metres) and extract again with --camera "
                 "CAMERA.json")
#: no turned copies
CLI_NO_TURNS = "leave out --turns (or give --turns 1)"
#: the top-down model, chosen
CLI_TOPDOWN = "give --camera-model topdown"
#: an uncalibrated view's scale
CLI_SCALE = "--known-length or --subject-height (or a calibrated --camera)"


@dataclass
class ExtractOptions:
    """Parameters of :func:`extract` (all recorded in the library's manifest).

    Attributes
    ----------
    key : {"auto", "chroma", "difference", "alpha"}
        Keying method; ``auto`` decides from the footage.
    key_colour : (int, int, int) or None
        RGB chroma-key colour; estimated from the footage when None.
    mirror : bool
        Add a mirrored copy of every sprite.
    subjects : int
        Number of subjects to track, each into its own library.
    min_motion : float
        Drop frames whose subject moves slower than this (metres per second).
    min_area : int or None
        Smallest subject in pixels (default: 0.02% of the frame, at least 20).
    raster_height : int or None
        Billboard raster height in pixels (default: the footage's own
        resolution at the nearest sprite, at most 256).
    samples : int
        Frames sampled for the key, the background and the raster size.
    softness : float
        Width of the key's soft edge relative to the default.
    shadow_min : float
        Darkest background scaling still counted as shadow (difference key).
    scale : float or None
        Metres per pixel of an uncalibrated view (top-down or side); None:
        from ``known_length`` or ``subject_height``, else 1 mm per pixel is
        assumed (and the summary says so).
    camera_model : {"auto", "topdown", "side", "oblique"}
        Uncalibrated model without a camera file; ``auto`` tells a level side
        view (an upright subject whose feet stay on one row), an oblique
        view (an elevated, tilted camera: the subject's size grows with its
        row, or it stands upright while its feet wander) and a view from
        straight above apart, and says why
        (:func:`core.extraction.view.choose_view`). An oblique view's sizes
        and speeds are unknown without calibration: the summary's note says
        so and how to calibrate.
    known_length : float or None
        A length in the footage, metres, between the pixels ``between``: sets
        the scale.
    between : (float, float, float, float) or None
        ``x1, y1, x2, y2``: the two ends of ``known_length``, frame pixels.
    subject_height : float or None
        The subject's height, metres: sets a side view's scale (from its
        median height in the sampled frames).
    register : {"auto", "on", "off"}
        Register frames to the background (a camera that moves): ``auto``
        does when the footage shows the camera moving (registered pairs of
        frames four apart, or a temporal median that does not explain the
        frames); ``off`` keeps positions in the picture's frame and says so.
    fps : float or None
        Frame rate override (image sequences default to 30).
    start, stop : int or None
        Use only frames ``start <= i < stop`` of the footage.
    smooth : float
        Standard deviation, in frames, of the smoothing of each run's ground
        track (0: positions exactly as measured).
    turns : {"auto", 1, 2, 4}
        ``auto`` (the default): 4 where the footage is seen from above
        (top-down, chosen or told from the footage), 1 elsewhere; the
        manifest's ``camera_model["turns"]`` says what was chosen and why.
        A view from above only: 4 adds copies of every sprite turned by 90,
        180 and 270 degrees about its ground point, with its motion (2: the
        half turn). Seen from straight above and lit from above, a turned
        animal looks like the same animal heading another way, as a mirrored
        one does (the paper's argument for mirroring), and footage that rarely
        heads one way gets runs that do. Quarter turns make the raster square.
    clean_plate : str or int or None
        The background to key against instead of the temporal median of the
        sampled frames: an image of the empty scene (a path, the footage's
        size), or the index of a frame of the clip where the subject is away.
        For a subject that sits still most of the clip (the median then holds
        the subject, and its frames drop as missing). A plate means a still
        camera.
    """

    key: str = "auto"
    key_colour: tuple = None
    mirror: bool = False
    subjects: int = 1
    min_motion: float = 0.0
    min_area: int = None
    raster_height: int = None
    samples: int = 40
    softness: float = 1.0
    shadow_min: float = 0.5
    scale: float = None
    camera_model: str = "auto"
    known_length: float = None
    between: tuple = None
    subject_height: float = None
    register: str = "auto"
    fps: float = None
    start: int = 0
    stop: int = None
    smooth: float = 6.0
    turns: object = "auto"
    clean_plate: object = None

    def validate(self):
        if self.key not in ("auto", "chroma", "difference", "alpha"):
            raise VideoSpritesError(f"unknown key {self.key!r}; choose auto, chroma, difference or alpha")
        if self.subjects < 1:
            raise VideoSpritesError("subjects must be at least 1")
        if self.min_motion < 0:
            raise VideoSpritesError("min-motion must not be negative")
        if self.raster_height is not None and not 16 <= self.raster_height <= 2048:
            raise VideoSpritesError("raster height must be between 16 and 2048 pixels")
        if self.samples < 5:
            raise VideoSpritesError("samples must be at least 5")
        if self.scale is not None and not (self.scale > 0 and np.isfinite(self.scale)):
            raise VideoSpritesError("scale must be positive")
        if self.camera_model not in ("auto",) + CAMERA_MODELS:
            raise VideoSpritesError(f"unknown camera model {self.camera_model!r}; choose auto, topdown, side or "
                                    "oblique")
        if self.register not in ("auto", "on", "off"):
            raise VideoSpritesError(f"register must be auto, on or off (got {self.register!r})")
        if (self.known_length is None) != (self.between is None):
            raise VideoSpritesError("a known length needs both the length (metres) and the two pixels it lies "
                                    "between (--known-length L --between X1,Y1,X2,Y2)")
        if self.known_length is not None:
            if not (self.known_length > 0 and np.isfinite(self.known_length)):
                raise VideoSpritesError("known length must be a positive number of metres")
            if len(self.between) != 4 or not all(np.isfinite(float(v)) for v in self.between):
                raise VideoSpritesError("between must be four pixel coordinates X1,Y1,X2,Y2")
            x1, y1, x2, y2 = (float(v) for v in self.between)
            if np.hypot(x2 - x1, y2 - y1) < 2.0:
                raise VideoSpritesError("the known length's two ends must be at least 2 pixels apart")
        if self.subject_height is not None and not (self.subject_height > 0 and np.isfinite(self.subject_height)):
            raise VideoSpritesError("subject height must be a positive number of metres")
        given = [n for n, v in (("--scale", self.scale), ("--known-length", self.known_length),
                                ("--subject-height", self.subject_height)) if v is not None]
        if len(given) > 1:
            raise VideoSpritesError(f"give one scale, not {' and '.join(given)}")
        if self.subject_height is not None and self.camera_model == "topdown":
            raise VideoSpritesError("a subject height sets the scale of a side view; seen from above, give "
                                    "--known-length instead")
        if self.smooth < 0:
            raise VideoSpritesError("smooth must not be negative")
        if isinstance(self.turns, bool) or self.turns not in ("auto", 1, 2, 4):
            raise VideoSpritesError(f"turns must be auto, 1 (none), 2 (half turn) or 4 (quarter turns), got "
                                    f"{self.turns!r}")
        if self.turns != "auto" and self.turns > 1 and self.camera_model in ("side", "oblique"):
            raise VideoSpritesError(f"turned copies need a view from above; a {CAMERA_LABELS[self.camera_model]}'s "
                                    "subject stands upright, and a turned copy would lie on its side")
        if self.start < 0 or (self.stop is not None and self.stop <= self.start):
            raise VideoSpritesError(f"frame range {self.start}:{self.stop} is empty")
        plate = self.clean_plate
        if plate is not None:
            if isinstance(plate, bool) or not isinstance(plate, (str, os.PathLike, int, np.integer)):
                raise VideoSpritesError(f"clean plate must be an image path or a frame number, got {plate!r}")
            if isinstance(plate, (int, np.integer)) and plate < 0:
                raise VideoSpritesError(f"clean plate frame {plate} must not be negative")
            if isinstance(plate, (str, os.PathLike)) and not os.fspath(plate):
                raise VideoSpritesError("clean plate: the image path is empty")
        if self.key_colour is not None and (len(self.key_colour) != 3 or
                                            not all(0 <= int(c) <= 255 for c in self.key_colour)):
            raise VideoSpritesError("key colour must be three values from 0 to 255 (R,G,B)")


@dataclass
class ExtractResult:
    """What :func:`extract` did.

    ``camera_model`` names the camera model used, its scale and why (also in
    the manifest as ``camera_model``); ``offsets`` maps each frame index to
    the background's registered shift in pixels (a camera that moves; empty
    otherwise); ``notes`` are lines on what went wrong and what to do (a
    subject that sat still, say), also ending :meth:`summary`.
    """

    libraries: list
    key: str
    key_reason: str
    frames: int
    kept: list
    dropped: list
    raster: dict
    seconds: float
    params: dict = field(default_factory=dict)
    camera_model: dict = field(default_factory=dict)
    offsets: dict = field(default_factory=dict, repr=False)
    notes: list = field(default_factory=list)

    def camera_line(self):
        """One line naming the camera model used, its scale and why (as the key is named)."""
        cm = self.camera_model
        if not cm:
            return "camera: unknown"
        text = f"camera: {CAMERA_LABELS.get(cm['model'], cm['model'])}"
        if cm.get("metres_per_pixel") is not None:
            text += f", {cm['metres_per_pixel'] * 1000:.3f} mm/px ({cm['scale_from']})"
        if cm.get("floor_row") is not None:
            text += f", floor at row {cm['floor_row']:.0f}"
        text += f"; {cm['reason']}"
        if cm.get("sizes") == "unknown":
            text += "; sizes and speeds unknown (see the note)"
        reg = cm.get("registered")
        if reg:
            text += (f"; registered to the moving background ({reg['motion']}, {reg['frames']} frames, "
                     f"{reg['key_frames']} key frames, camera moved {reg['extent_px'][0]:.0f} x "
                     f"{reg['extent_px'][1]:.0f} px)")
        elif cm.get("moving"):
            text += "; the camera moves and registration is off: positions follow the camera"
        return text

    @property
    def copies(self):
        """Sprites in a library per kept frame: turned and mirrored copies included."""
        return int(self.params.get("turns", 1)) * (2 if self.params.get("mirror") else 1)

    def summary(self):
        """Human-readable lines."""
        lines = [f"key: {self.key} ({self.key_reason})", self.camera_line()]
        turns = self.camera_model.get("turns") if self.camera_model else None
        if turns:
            lines.append(f"turns: {turns['turns']} ({turns['reason']})")
        lines += [
                 f"frames read: {self.frames} in {self.seconds:.1f} s ({self.frames / max(self.seconds, 1e-9):.0f}/s)",
                 f"raster: {self.raster['width']}x{self.raster['height']} px at "
                 f"{self.raster['metres_per_pixel'] * 1000:.2f} mm/px"]
        for path, kept, dropped in zip(self.libraries, self.kept, self.dropped):
            why = ", ".join(f"{n} {r}" for r, n in dropped.items() if n) or "none"
            copies = f" ({kept * self.copies} with turned and mirrored copies)" if self.copies > 1 else ""
            lines.append(f"{path}: {kept} sprites{copies}; dropped: {why}")
        return lines + [f"note: {n}" for n in self.notes]


#: more of the frames read than this dropped as missing, with the temporal median: the subject sat still
STILL_MISSING = 0.5


#: how the command line asks for a clean plate, as the still-subject note words it (other front ends
#: put their own words in its place)
CLI_CLEAN_PLATE = "--clean-plate IMAGE_OR_FRAME"


def still_subject(kind, moving, clean_plate, dropped, frames):
    """What to tell when most frames dropped as missing against a temporal median, or None.

    The temporal median of a still camera's frames is the empty scene only
    when the subject moves about; one that sits still in most of them is in
    the median, and keyed against it, it vanishes (its frames drop as
    "missing" with no other reason). A clean plate is the remedy.

    Parameters
    ----------
    kind : str
        The key used.
    moving : bool
        The camera moves (its background is no temporal median).
    clean_plate : str or int or None
        The clean plate given.
    dropped : list of dict
        Each library's drop counts by reason.
    frames : int
        Frames read.

    Returns
    -------
    dict or None
        ``missing``, ``frames`` and ``note`` (the summary's line).
    """
    if kind != "difference" or moving or clean_plate is not None or frames <= 0:
        return None
    missing = max(d.get("missing", 0) for d in dropped) if dropped else 0
    if missing <= STILL_MISSING * frames:
        return None
    note = (f"{missing} of {frames} frames dropped as missing: the subject seems to sit still for most of the "
            "clip, so the background (the median of the sampled frames) holds it and it keys as background; "
            "give a clean plate (an image of the empty scene, or the number of a frame where the subject is "
            f"away: {CLI_CLEAN_PLATE})")
    return {"missing": int(missing), "frames": int(frames), "note": note}
