"""Bake: a solved actor's sprites as a PNG image sequence, with the contact shadow.

The paper (Section 6, rendering) composites each sprite over the background
with the shadow the subject cast in the footage. A baked frame is that
composite on the billboard raster, before the plate: the library's shadow
opacity ``s`` (:mod:`core.io.library`, ``shadow.npy``) as black *under* the
sprite's straight-alpha colour ``(rgb_s, a_s)``, by the Porter-Duff *over*
operator::

    a   = a_s + s (1 - a_s)
    rgb = rgb_s a_s / a          (0 where a = 0)

so one PNG per output frame, straight alpha, darkens whatever lies beneath it
(the plate, another actor) and shows the sprite on top. Shown on an upright
plane whose origin is the sprite's ground point, it stands where the solve put
the actor.

Layout of a bake folder (one per actor)::

    FOLDER/
      0001.png ... NNNN.png   one per output step, straight-alpha RGBA (OpenCV writes them)
      bake.json               format, version, the files, first frame, count, size, and a
                              digest of the track it shows

Re-baking removes only the files the previous ``bake.json`` listed; anything
else in the folder (an artist's notes, a grade) stays. The new sequence is
written in a hidden sibling folder and swapped in at the end, so a failed or
cancelled bake leaves the old sequence as it was.
"""

import hashlib
import os
import shutil
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..io.atomic import atomic_write_json, make_temp
from ..io.json_files import read_json
from ..io.library import BACKGROUND_PNG
from ..io.solution_file import validate_track
from ..progress import check_cancel, report
from .dissolve import dissolve_jumps

__all__ = ["BAKE_FORMAT", "BAKE_VERSION", "BAKE_JSON", "BACKGROUND_PNG", "BakeRecord", "composite_sprite",
           "bake_actor", "stage_actor", "StagedBake", "read_bake", "track_digest", "plate_path", "frame_file"]

BAKE_FORMAT = "video-sprites-bake"
BAKE_VERSION = 1
BAKE_JSON = "bake.json"


@dataclass(frozen=True)
class BakeRecord:
    """What one bake wrote.

    Attributes
    ----------
    folder : str
        Absolute bake folder.
    files : tuple of str
        File names in ``folder``, in frame order (``0001.png``, ...).
    first_frame : int
        Output frame the first file shows.
    count : int
        Number of files.
    size : (int, int)
        Width and height of every image.
    digest : str
        :func:`track_digest` of the track baked.
    dissolve : bool
        Whether its jumps were cross-dissolved.
    """

    folder: str
    files: tuple
    first_frame: int
    count: int
    size: tuple
    digest: str = ""
    dissolve: bool = False

    @property
    def first_path(self):
        """Path of the first image (what an image-sequence texture is loaded from)."""
        return os.path.join(self.folder, self.files[0])


def frame_file(k):
    """File name of the ``k``-th baked image (``k`` from 0): ``0001.png`` for 0."""
    return f"{k + 1:04d}.png"


def composite_sprite(rgba, shadow):
    """The sprite over its contact shadow, straight alpha.

    Parameters
    ----------
    rgba : ndarray (H, W, 4) uint8
        Sprite colour and alpha, straight (not premultiplied), RGB order.
    shadow : ndarray (H, W) uint8
        Contact-shadow opacity (black at this opacity).

    Returns
    -------
    ndarray (H, W, 4) uint8
        RGB order, straight alpha; colour 0 where alpha is 0.
    """
    rgba = np.asarray(rgba)
    shadow = np.asarray(shadow)
    if rgba.ndim != 3 or rgba.shape[2] != 4 or shadow.shape != rgba.shape[:2]:
        raise VideoSpritesError(f"composite_sprite: sprite of shape {rgba.shape} and shadow of shape "
                                f"{shadow.shape} do not match")
    a_s = rgba[..., 3].astype(np.float32) / 255.0
    s = shadow.astype(np.float32) / 255.0
    a = a_s + s * (1.0 - a_s)
    out = np.zeros(rgba.shape, np.uint8)
    # The shadow is black, so it adds alpha but no colour: rgb = rgb_s a_s / a.
    weight = np.divide(a_s, a, out=np.zeros_like(a), where=a > 0)
    out[..., :3] = np.clip(rgba[..., :3].astype(np.float32) * weight[..., None] + 0.5, 0, 255).astype(np.uint8)
    out[..., 3] = np.clip(a * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return out


def track_digest(sprites, frames):
    """A short hash of what a bake shows: the sprite played at each frame.

    A bake whose digest differs from the actor's current solution is out of date.
    """
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.asarray(frames, np.int64)).tobytes())
    h.update(np.ascontiguousarray(np.asarray(sprites, np.int64)).tobytes())
    return h.hexdigest()[:16]


def read_bake(folder):
    """The :class:`BakeRecord` of ``folder/bake.json``, or None when there is none.

    Raises
    ------
    VideoSpritesError
        When ``bake.json`` exists but is not a bake record.
    """
    folder = os.path.abspath(os.fspath(folder))
    path = os.path.join(folder, BAKE_JSON)
    d = read_json(path, "bake record", missing_ok=True)
    if d is None:
        return None
    try:
        if d.get("format") != BAKE_FORMAT or d.get("version") != BAKE_VERSION:
            raise ValueError(f"not a {BAKE_FORMAT} version {BAKE_VERSION} record")
        files = tuple(str(f) for f in d["files"])
        if any(os.path.basename(f) != f or f in ("", ".", "..") for f in files):
            raise ValueError("a file name holds a folder")
        return BakeRecord(folder, files, int(d["first_frame"]), int(d["count"]),
                          (int(d["size"][0]), int(d["size"][1])), str(d.get("digest", "")),
                          bool(d.get("dissolve", False)))
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as err:
        raise VideoSpritesError(f"{path}: not a bake record: {err}", path=path) from None


def _check_track(actor, library):
    """``(name, frames, sprites)`` of a track this library can bake (the track rule is the solution file's)."""
    name = getattr(actor, "name", "?")
    frames, sprites, _ = validate_track(name, actor.frames, actor.sprites, sprite_count=len(library),
                                        library=library.path)
    if frames.size > 9999:
        raise VideoSpritesError(f"actor {name!r}: {frames.size} frames are more than a bake folder holds (9999)",
                                actor=name)
    return name, frames, sprites


class StagedBake:
    """A bake written to a hidden sibling of its folder, not yet swapped in.

    :meth:`commit` swaps it in (keeping the folder's strangers) and returns
    the :class:`BakeRecord`; :meth:`discard` deletes it. Several actors are
    staged first and committed together, so a failure in one leaves every
    folder as it was.
    """

    def __init__(self, tmp, record, old):
        self.tmp = tmp
        self.record = record
        self._old = old
        self.done = False

    def commit(self):
        if self.done:
            raise RuntimeError("this bake was already committed or discarded")
        try:
            _swap_in(self.tmp, self.record.folder, self._old)
        except BaseException:
            self.discard()
            raise
        self.done = True
        return self.record

    def discard(self):
        if not self.done:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.done = True


def stage_actor(actor, library, folder, progress=None, cancel=None, dissolve=False):
    """Write ``actor``'s bake beside ``folder`` without touching it; see :func:`bake_actor`.

    Returns
    -------
    StagedBake
    """
    name, frames, sprites = _check_track(actor, library)
    folder = os.path.abspath(os.fspath(folder))
    parent = os.path.dirname(folder)
    if not os.path.isdir(parent):
        raise VideoSpritesError(f"cannot bake actor {name!r} into {folder}: folder {parent} does not exist",
                                path=folder, actor=name)
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise VideoSpritesError(f"cannot bake actor {name!r}: {folder} is a file, not a folder", path=folder,
                                actor=name)
    old = read_bake(folder) if os.path.isdir(folder) else None
    h, w = library.rgba.shape[1:3]
    files = tuple(frame_file(k) for k in range(len(frames)))
    try:
        tmp = make_temp(parent, "." + os.path.basename(folder) + ".", ".partial", directory=True)
    except OSError as err:
        raise VideoSpritesError(f"cannot bake actor {name!r}: {parent} is not writable ({err.strerror})",
                                path=folder, actor=name) from None
    def sprite_image(k):
        return composite_sprite(library.rgba[k], library.shadow[k])

    try:
        plain = None  # the previous frame as the sprite shows it, before any dissolve
        for k, (file, sprite) in enumerate(zip(files, sprites)):
            check_cancel(cancel)
            out = sprite_image(sprite)
            if dissolve and k > 0:
                # one frame at a time: the frame after a jump blends what would have come next
                _, blended = dissolve_jumps([plain, out], sprites[k - 1:k + 1], library.successor, sprite_image)
                plain, out = out, blended
            else:
                plain = out
            if not cv2.imwrite(os.path.join(tmp, file), cv2.cvtColor(out, cv2.COLOR_RGBA2BGRA)):
                raise VideoSpritesError(f"cannot bake actor {name!r}: writing {file} in {parent} failed",
                                        path=folder, actor=name)
            if k % 16 == 0:
                report(progress, 0.95 * k / len(files), f"{name}: frame {int(frames[k])}")
        digest = track_digest(sprites, frames)
        atomic_write_json(os.path.join(tmp, BAKE_JSON), {
            "format": BAKE_FORMAT, "version": BAKE_VERSION, "actor": name, "library": library.path,
            "first_frame": int(frames[0]), "count": len(files), "size": [int(w), int(h)],
            "files": list(files), "digest": digest, "dissolve": bool(dissolve)})
        check_cancel(cancel)
        if old is not None:
            clash = [n for n in os.listdir(folder) if n not in set(old.files) | {BAKE_JSON} and n in set(files)]
        else:
            clash = [n for n in os.listdir(folder) if n in set(files)] if os.path.isdir(folder) else []
        if clash:
            raise VideoSpritesError(f"{folder}: {', '.join(sorted(clash)[:3])} would be overwritten but the last "
                                    "bake did not write it; move it away or bake into another folder",
                                    path=folder, actor=name)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    report(progress, 1.0, f"{name}: baked {len(files)} frames")
    return StagedBake(tmp, BakeRecord(folder, files, int(frames[0]), len(files), (int(w), int(h)), digest,
                                      bool(dissolve)), old)


def bake_actor(actor, library, folder, progress=None, cancel=None, dissolve=False):
    """Write ``actor``'s solved sprites as a PNG sequence in ``folder``.

    Parameters
    ----------
    actor : core.io.solution_file.ActorSolution
        Needs ``name``, ``frames`` (consecutive) and ``sprites``.
    library : core.io.library.Library
        The library the sprites index.
    folder : str
        The actor's bake folder; made when missing (its parent must exist).
    progress, cancel : callable, optional
        See :mod:`core.progress`.
    dissolve : bool
        Cross-dissolve each jump over one frame (:func:`core.playback.dissolve.dissolve_jumps`):
        the frame after a jump ``i -> j`` is the even blend of ``i``'s natural
        successor and ``j``. Measured by ``bench/bench_dissolve.py``: the largest
        frame-to-frame change around a jump falls to 0.83 of what it was.

    Returns
    -------
    BakeRecord

    Raises
    ------
    VideoSpritesError
        A track that does not fit the library, an unwritable folder, a
        ``bake.json`` that is not a bake record, or a file the last bake did
        not write that the new one would overwrite. Nothing changes in
        ``folder`` then, nor when cancelled (:class:`~core.errors.Cancelled`).
    """
    return stage_actor(actor, library, folder, progress, cancel, dissolve).commit()


def _swap_in(tmp, folder, old):
    """Make ``folder`` hold the new sequence from ``tmp`` plus whatever ``old`` did not list.

    The folder is renamed aside, its strangers are moved into ``tmp``, and
    ``tmp`` is renamed into place; on failure the old folder comes back whole.
    """
    if not os.path.isdir(folder):
        os.rename(tmp, folder)
        return
    ours = set(old.files) | {BAKE_JSON} if old is not None else {BAKE_JSON}
    fresh = set(os.listdir(tmp))
    strangers = [n for n in os.listdir(folder) if n not in ours]
    clash = [n for n in strangers if n in fresh]
    if clash:  # a file that appeared since staging
        raise VideoSpritesError(f"{folder}: {', '.join(sorted(clash)[:3])} would be overwritten but the last bake "
                                "did not write it; move it away or bake into another folder", path=folder)
    parent = os.path.dirname(folder)
    aside = make_temp(parent, "." + os.path.basename(folder) + ".", ".old", directory=True)
    os.rmdir(aside)
    os.rename(folder, aside)
    moved = []
    try:
        for n in strangers:
            os.rename(os.path.join(aside, n), os.path.join(tmp, n))
            moved.append(n)
        os.rename(tmp, folder)
    except BaseException:
        for n in moved:
            os.rename(os.path.join(tmp, n), os.path.join(aside, n))
        os.rename(aside, folder)
        raise
    shutil.rmtree(aside, ignore_errors=True)


def plate_path(library):
    """The library's background plate (``LIBRARY/background.png``), or None when it has none.

    Parameters
    ----------
    library : core.io.library.Library or str
        A library or its folder.
    """
    folder = library if isinstance(library, (str, os.PathLike)) else library.path
    path = os.path.join(os.path.abspath(os.fspath(folder)), BACKGROUND_PNG)
    return path if os.path.isfile(path) else None
