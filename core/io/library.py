"""The sprite library: a directory of memory-mapped arrays and a JSON manifest.

Layout (format version :data:`FORMAT_VERSION`)::

    LIBRARY/
      manifest.json        format, version, source file and hash, parameters,
                           camera, raster, fps, counts, array index
      rgba.npy             (N, H, W, 4) uint8   billboard sprite, straight alpha, RGB order
      shadow.npy           (N, H, W)    uint8   contact-shadow opacity on the same raster
      ground.npy           (N, 2)       float32 ground position, metres
      displacement.npy     (N, 2)       float32 ground displacement to the natural successor, metres per frame
      size.npy             (N, 2)       float32 subject width and height on the billboard, metres
      mirrored.npy         (N,)         bool    horizontally mirrored copy
      source_frame.npy     (N,)         int32   frame index in the footage
      successor.npy        (N,)         int32   natural successor sprite, or -1 at the end of a run
      tags.json            {"tag name": [sprite indices]}   pose groups (optional)
      background.png       the footage's temporal median background, BGR PNG at the
                           footage's size: the plate sprites are rendered over
                           (optional; none for a moving camera or alpha footage;
                           manifest "background" names it)
      transitions/         written by :mod:`core.transitions.find` (optional)

The billboard raster is ``raster["width"] x raster["height"]`` pixels at
``raster["metres_per_pixel"]``; the subject's ground point sits at column
``width / 2`` and row ``raster["ground_row"]``; rows below it hold the part of
the contact shadow in front of the subject.

Mirrored sprites, when present, are the second half: sprite ``i + n_original``
mirrors sprite ``i``.
"""

import hashlib
import os

import numpy as np

from ..errors import VideoSpritesError
from .atomic import atomic_write_json
from .json_files import read_json

__all__ = ["FORMAT", "FORMAT_VERSION", "BACKGROUND_PNG", "ARRAYS", "Library", "load_library", "transitions_dir", "file_sha256", "save_tags",
           "predecessors"]

FORMAT = "video-sprites-library"
FORMAT_VERSION = 1
#: file name of the background plate in a library folder
BACKGROUND_PNG = "background.png"

#: name -> (dtype, trailing shape as a function of the raster (H, W))
ARRAYS = {
    "rgba": ("uint8", lambda h, w: (h, w, 4)),
    "shadow": ("uint8", lambda h, w: (h, w)),
    "ground": ("float32", lambda h, w: (2,)),
    "displacement": ("float32", lambda h, w: (2,)),
    "size": ("float32", lambda h, w: (2,)),
    "mirrored": ("bool", lambda h, w: ()),
    "source_frame": ("int32", lambda h, w: ()),
    "successor": ("int32", lambda h, w: ()),
}


def file_sha256(path, chunk=1 << 20):
    """Hex SHA-256 of a file (or of the sorted files of a folder), read in chunks."""
    h = hashlib.sha256()
    paths = [path]
    if os.path.isdir(path):
        paths = sorted(os.path.join(path, n) for n in os.listdir(path) if os.path.isfile(os.path.join(path, n)))
    for p in paths:
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(chunk), b""):
                h.update(block)
    return h.hexdigest()


def transitions_dir(library_path):
    """The folder of a library's transitions (``LIBRARY/transitions``)."""
    return os.path.join(os.fspath(library_path), "transitions")


class Library:
    """A loaded sprite library. Arrays are read-only memory maps.

    Use :func:`load_library` to open one.

    Attributes
    ----------
    path : str
        The library directory.
    manifest : dict
        The parsed ``manifest.json``.
    rgba, shadow, ground, displacement, size, mirrored, source_frame, successor : numpy.ndarray
        See the module docstring.
    tags : dict of str to numpy.ndarray
        Pose groups, sprite indices per tag.
    """

    def __init__(self, path, manifest, arrays, tags):
        self.path = path
        self.manifest = manifest
        self.tags = tags
        for name, arr in arrays.items():
            setattr(self, name, arr)

    def __len__(self):
        return int(self.manifest["count"])

    @property
    def fps(self):
        return float(self.manifest["fps"])

    @property
    def raster(self):
        return self.manifest["raster"]

    @property
    def camera(self):
        return self.manifest.get("camera")

    @property
    def transitions_dir(self):
        return transitions_dir(self.path)

    def __repr__(self):
        r = self.raster
        return f"<Library {self.path!r}: {len(self)} sprites at {r['width']}x{r['height']}>"


def _fail(path, what):
    raise VideoSpritesError(f"sprite library {path}: {what}")


def load_library(path, mmap=True):
    """Open a sprite library, checking format, version and array shapes.

    Parameters
    ----------
    path : str or os.PathLike
        Library directory.
    mmap : bool
        Memory-map the arrays (default) instead of reading them into memory.

    Returns
    -------
    Library

    Raises
    ------
    VideoSpritesError
        When the folder, manifest or an array is missing, unreadable, of another
        format version, or of the wrong shape.
    """
    path = os.path.abspath(os.fspath(path))
    if not os.path.isdir(path):
        _fail(path, "no such folder")
    mpath = os.path.join(path, "manifest.json")
    if not os.path.isfile(mpath):
        _fail(path, "manifest.json is missing (not a sprite library, or extraction did not finish)")
    manifest = read_json(mpath, "sprite library manifest")
    if manifest.get("format") != FORMAT:
        _fail(path, f"manifest.json is not a {FORMAT} manifest")
    version = manifest.get("version")
    if version != FORMAT_VERSION:
        _fail(path, f"format version {version} is not supported (this add-on reads version {FORMAT_VERSION}); "
                    "extract the footage again")
    try:
        n = int(manifest["count"])
        h, w = int(manifest["raster"]["height"]), int(manifest["raster"]["width"])
        float(manifest["raster"]["metres_per_pixel"])
        int(manifest["raster"]["ground_row"])
        float(manifest["fps"])
    except (KeyError, TypeError, ValueError) as err:
        _fail(path, f"manifest.json lacks a valid field ({err})")
    arrays = {}
    for name, (dtype, trailing) in ARRAYS.items():
        apath = os.path.join(path, name + ".npy")
        try:
            arr = np.load(apath, mmap_mode="r" if mmap else None, allow_pickle=False)
        except FileNotFoundError:
            _fail(path, f"{name}.npy is missing")
        except (OSError, ValueError) as err:
            _fail(path, f"{name}.npy is unreadable: {err}")
        want = (n,) + tuple(trailing(h, w))
        if arr.shape != want or arr.dtype != np.dtype(dtype):
            _fail(path, f"{name}.npy has shape {arr.shape} and type {arr.dtype}, expected {want} and {dtype}")
        arrays[name] = arr
    succ = arrays["successor"]
    if n and (succ.min() < -1 or succ.max() >= n):
        _fail(path, "successor.npy points outside the library")
    tags = {}
    tpath = os.path.join(path, "tags.json")
    if os.path.exists(tpath):
        raw = read_json(tpath, "sprite library tags")
        try:
            tags = {str(k): np.asarray(v, dtype=np.int64) for k, v in raw.items()}
        except (OSError, ValueError, TypeError, AttributeError) as err:
            _fail(path, f"tags.json is unreadable: {err}")
        for k, v in tags.items():
            if v.size and (v.min() < 0 or v.max() >= n):
                _fail(path, f"tag {k!r} names sprites outside 0..{n - 1}")
    return Library(path, manifest, arrays, tags)


def predecessors(successor):
    """Natural predecessor of every sprite (-1 at the start of a run), from ``successor``."""
    successor = np.asarray(successor, np.int64)
    pred = np.full(len(successor), -1, np.int64)
    has = successor >= 0
    pred[successor[has]] = np.nonzero(has)[0]
    return pred


def save_tags(library_path, tags):
    """Write the pose-group tags of a library atomically.

    Parameters
    ----------
    library_path : str
        Library directory.
    tags : dict of str to sequence of int
        Sprite indices per tag.
    """
    clean = {str(k): sorted(int(i) for i in v) for k, v in tags.items()}
    atomic_write_json(os.path.join(library_path, "tags.json"), clean)
