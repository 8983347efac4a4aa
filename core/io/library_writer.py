"""Stream sprites into a new library directory, atomically.

Sprites are appended one at a time straight to ``.npy`` files inside a hidden
temp folder; memory use does not depend on how many there are. ``finish()``
derives successors and displacements, optionally appends mirrored copies,
writes the manifest and renames the folder into place. Leaving the ``with``
block by an exception (or cancel) deletes the temp folder and leaves any
existing library untouched.
"""

import os

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d

from .atomic import atomic_directory, atomic_write_json
from .library import BACKGROUND_PNG, FORMAT, FORMAT_VERSION, predecessors, save_tags
from .npystream import NpyStreamWriter

__all__ = ["LibraryWriter", "mirror_displacement"]


def mirror_displacement(d, right):
    """Reflect ground displacements ``d`` (N, 2) across the line perpendicular to ``right``.

    ``right`` (N, 2) or (2,) is the unit ground vector along the image
    horizontal, which a horizontal flip of the sprite reverses.
    """
    d = np.asarray(d, float)
    r = np.broadcast_to(np.asarray(right, float), d.shape)
    return d - 2.0 * np.sum(d * r, axis=-1, keepdims=True) * r


class LibraryWriter:
    """Write a sprite library sprite by sprite.

    Parameters
    ----------
    dest : str
        Library directory to create.
    raster : dict
        ``width``, ``height``, ``metres_per_pixel``, ``ground_row``.
    fps : float
        Frame rate of the footage.
    source : dict
        Source description (``path``, ``sha256``, frame count, size ...).
    params : dict
        Parameters that made the library (recorded in the manifest).
    camera : dict, optional
        Camera JSON (see :mod:`core.extraction.camera`).
    overwrite : bool
        Replace an existing library at ``dest`` once the new one is complete.

    Examples
    --------
    >>> with LibraryWriter(dest, raster, 30.0, source, params) as w:  # doctest: +SKIP
    ...     for frame in frames:
    ...         w.add(rgba, shadow, ground_xy, size_wh, frame_index)
    ...     w.finish(mirror=True, camera_right=(1.0, 0.0))
    """

    def __init__(self, dest, raster, fps, source, params, camera=None, overwrite=False):
        self.dest = os.path.abspath(os.fspath(dest))
        self.raster = {k: raster[k] for k in ("width", "height", "metres_per_pixel", "ground_row")}
        self.fps = float(fps)
        self.source = dict(source)
        self.params = dict(params)
        self.camera = camera
        self._ctx = atomic_directory(self.dest, overwrite=overwrite)
        self.tmp = None
        self._finished = False
        self.stats = {}

    def __enter__(self):
        self.tmp = self._ctx.__enter__()
        h, w = int(self.raster["height"]), int(self.raster["width"])
        self._rgba = NpyStreamWriter(os.path.join(self.tmp, "rgba.npy"), (h, w, 4), np.uint8)
        self._shadow = NpyStreamWriter(os.path.join(self.tmp, "shadow.npy"), (h, w), np.uint8)
        self._ground, self._size, self._frame, self._breaks = [], [], [], []
        return self

    def __exit__(self, exc_type, exc, tb):
        for wr in (self._rgba, self._shadow):
            wr.close()
        if exc_type is None and not self._finished:
            exc_type = RuntimeError
            exc = RuntimeError("LibraryWriter left without finish(); nothing was written")
        if exc_type is not None:
            self._ctx.__exit__(exc_type, exc, tb)
            return False
        return self._ctx.__exit__(None, None, None)

    def __len__(self):
        return len(self._frame)

    @property
    def grounds(self):
        """Ground positions of the sprites added so far, (N, 2)."""
        return np.asarray(self._ground, np.float64).reshape(-1, 2)

    def add(self, rgba, shadow, ground, size, source_frame, new_run=False):
        """Append one sprite.

        Parameters
        ----------
        rgba : ndarray (H, W, 4) uint8
            Billboard image, straight alpha, RGB order.
        shadow : ndarray (H, W) uint8
            Shadow opacity.
        ground : (float, float)
            Ground position in metres.
        size : (float, float)
            Subject width and height on the billboard, metres.
        source_frame : int
            Frame index in the footage.
        new_run : bool
            Start a new run even if ``source_frame`` follows the previous one
            (the previous sprite gets no natural successor).
        """
        self._rgba.append(rgba)
        self._shadow.append(shadow)
        self._ground.append((float(ground[0]), float(ground[1])))
        self._size.append((float(size[0]), float(size[1])))
        self._frame.append(int(source_frame))
        self._breaks.append(bool(new_run))

    def finish(self, mirror=False, camera_right=(1.0, 0.0), tags=None, extra_manifest=None, smooth=0.0,
               background=None, turns=1):
        """Derive successors and displacements, turn, mirror, and write the manifest.

        The library is renamed into place when the ``with`` block ends.

        Parameters
        ----------
        mirror : bool
            Append a horizontally mirrored copy of every sprite (turned copies too).
        turns : {1, 2, 4}
            For a view from above: with 4, append copies of every sprite turned
            by 90, 180 and 270 degrees counter-clockwise about its ground point,
            its displacement and its ground position (about the centre of the
            ground positions' box) turned with it; with 2, the half turn only.
            Quarter turns need a square raster. Sprites are laid out turn by
            turn (``k * n + i`` is sprite ``i`` turned ``k`` times), the
            mirrored copies after all of them.
        camera_right : array_like (2,) or (N, 2)
            Ground direction of the image horizontal (see :func:`mirror_displacement`).
        tags : dict, optional
            Pose groups, tag -> sprite indices (of the unmirrored sprites; mirrored
            copies get the same tags).
        extra_manifest : dict, optional
            More manifest fields (such as extraction statistics).
        smooth : float
            Standard deviation, in frames, of a Gaussian that smooths each run's
            ground track before displacements are taken (0: none). The stored
            ground positions stay as measured. Measured
            ground points jitter by a pixel or two from frame to frame (the
            lowest point moves from foot to foot); unsmoothed, that jitter
            turns every walking sprite's direction by tens of degrees.
        background : ndarray (H, W, 3), optional
            The footage's background plate, BGR (uint8, or float in 0..255 as the
            key's temporal median is), saved as ``background.png`` with the library.
        """
        n = len(self._frame)
        turns = int(turns)
        if turns not in (1, 2, 4):
            raise ValueError(f"turns must be 1, 2 or 4, got {turns}")
        if turns == 4 and self.raster["width"] != self.raster["height"]:
            raise ValueError("quarter turns need a square raster, got "
                             f"{self.raster['width']}x{self.raster['height']}")
        frames = np.asarray(self._frame, np.int64)
        ground = np.asarray(self._ground, np.float64).reshape(n, 2)
        succ, disp = _runs_and_motion(frames, ground, np.asarray(self._breaks, bool), smooth)
        cols = {"ground": ground, "displacement": disp, "size": np.asarray(self._size, np.float32).reshape(n, 2),
                "source_frame": frames, "successor": succ}
        right = np.asarray(camera_right, float)
        right = right if right.ndim == 1 else right.reshape(n, 2)
        if turns > 1 and n:
            self._append_turned(n, turns)
            cols = _turned(cols, turns)
            right = right if right.ndim == 1 else np.tile(right, (turns, 1))
        m = len(cols["source_frame"])
        cols["mirrored"] = np.zeros(m, bool)
        if mirror and m:
            self._append_mirrored(m)
            cols = _mirrored(cols, right)
        self._rgba.close()
        self._shadow.close()
        arrays = {
            "ground": cols["ground"].astype(np.float32), "displacement": cols["displacement"].astype(np.float32),
            "size": cols["size"].astype(np.float32), "mirrored": cols["mirrored"],
            "source_frame": cols["source_frame"].astype(np.int32), "successor": cols["successor"].astype(np.int32),
        }
        for name, arr in arrays.items():
            np.save(os.path.join(self.tmp, name + ".npy"), arr, allow_pickle=False)
        if tags:
            full = {}
            for k, v in tags.items():
                v = [int(i) + j * n for j in range(turns if n else 1) for i in v]
                full[k] = v + ([i + m for i in v] if mirror else [])
            save_tags(self.tmp, full)
        if background is not None:
            _save_plate(self.tmp, background)
        manifest = {
            "format": FORMAT, "version": FORMAT_VERSION, "count": int(len(arrays["successor"])),
            "count_original": int(n), "mirrored": bool(mirror and n), "turns": turns if n else 1,
            "fps": self.fps, "raster": self.raster, "source": self.source,
            "params": self.params, "camera": self.camera,
            "arrays": {name: name + ".npy" for name in ["rgba", "shadow", *arrays]},
            "background": BACKGROUND_PNG if background is not None else None,
        }
        manifest.update(extra_manifest or {})
        atomic_write_json(os.path.join(self.tmp, "manifest.json"), manifest)
        self._finished = True

    def _append_turned(self, n, turns, block=256):
        h, w = int(self.raster["height"]), int(self.raster["width"])
        # np.rot90 turns about the raster's centre; the ground point (column w / 2,
        # row ground_row) lands a pixel or so off it: rolled back onto it.
        mark = np.zeros((h, w), bool)
        mark[int(self.raster["ground_row"]), w // 2] = True
        for k in range(1, turns):
            q = k * 4 // turns
            landed = np.unravel_index(np.argmax(np.rot90(mark, q)), (h, w))
            shift = (int(self.raster["ground_row"]) - landed[0], w // 2 - landed[1])
            for writer in (self._rgba, self._shadow):
                mm = self._rows(writer, n)
                for s in range(0, n, block):
                    turned = np.rot90(mm[s:s + block], q, axes=(1, 2))
                    writer.append(np.ascontiguousarray(np.roll(turned, shift, axis=(1, 2))))
                del mm

    @staticmethod
    def _rows(writer, n):
        """The first ``n`` rows written so far, memory-mapped read-only."""
        writer._fh.flush()
        # The header still says 0 rows until close(): map the rows by hand.
        return np.memmap(writer.path, dtype=writer.dtype, mode="r", offset=128, shape=(n,) + writer.row_shape)

    def _append_mirrored(self, n, block=256):
        for writer in (self._rgba, self._shadow):
            mm = self._rows(writer, n)
            for s in range(0, n, block):
                writer.append(np.ascontiguousarray(mm[s:s + block, :, ::-1]))
            del mm


def _smooth_track(track, sigma):
    """Gaussian smoothing of one run's ground track that keeps both ends in place.

    The run is extended by point reflection about each end before filtering,
    so the smoothed track starts and ends where the measured one does and a
    run's displacements still add up to its measured travel (plain edge
    padding would slow the first and last strides).
    """
    n = len(track)
    pad = min(int(np.ceil(4 * sigma)), n - 1)
    head = 2 * track[0] - track[pad:0:-1]
    tail = 2 * track[-1] - track[-2:-2 - pad:-1]
    out = gaussian_filter1d(np.concatenate([head, track, tail]), sigma, axis=0, mode="nearest")
    return out[pad:pad + n]


def _runs_and_motion(frames, ground, breaks, smooth):
    """``(successor, displacement)`` of sprites that arrived in frame order.

    A sprite's successor is the next one when it is the next frame of the same
    run; its displacement is the step of the (optionally smoothed) ground track
    to it. The last sprite of a run has no successor; it keeps its
    predecessor's motion so that playing it does not stop the actor dead.
    """
    n = len(frames)
    succ = np.full(n, -1, np.int64)
    if n > 1:
        cont = (frames[1:] == frames[:-1] + 1) & ~breaks[1:]
        succ[:-1][cont] = np.arange(1, n)[cont]
    has = succ >= 0
    track = ground.copy()
    if smooth > 0 and n > 1:
        ends = np.nonzero(~has)[0] + 1  # runs are contiguous: sprites arrive in frame order
        for a, b in zip(np.r_[0, ends[:-1]], ends):
            if b - a > 1:
                track[a:b] = _smooth_track(ground[a:b], smooth)
    disp = np.zeros((n, 2))
    disp[has] = track[succ[has]] - track[has]
    pred = predecessors(succ)
    tail = ~has & (pred >= 0)
    disp[tail] = disp[pred[tail]]
    return succ, disp


def _turned(cols, turns):
    """Per-sprite columns for ``turns`` copies, turned about the centre of the ground positions' box."""
    n = len(cols["source_frame"])
    ground, size, succ = cols["ground"], cols["size"], cols["successor"]
    centre = (ground.min(axis=0) + ground.max(axis=0)) / 2
    angles = 2 * np.pi * np.arange(turns) / turns
    rot = np.stack([np.stack([np.cos(angles), -np.sin(angles)], -1),
                    np.stack([np.sin(angles), np.cos(angles)], -1)], -2)   # (turns, 2, 2)
    return {"displacement": np.concatenate([cols["displacement"] @ r.T for r in rot]),
            "ground": np.concatenate([(ground - centre) @ r.T + centre for r in rot]),
            "size": np.concatenate([size if k % 2 == 0 or turns == 2 else size[:, ::-1] for k in range(turns)]),
            "source_frame": np.tile(cols["source_frame"], turns),
            "successor": np.concatenate([np.where(succ >= 0, succ + k * n, -1) for k in range(turns)])}


def _mirrored(cols, right):
    """Per-sprite columns with a mirrored copy of every sprite appended."""
    m = len(cols["source_frame"])
    succ = cols["successor"]
    return {"displacement": np.concatenate([cols["displacement"], mirror_displacement(cols["displacement"], right)]),
            "ground": np.concatenate([cols["ground"], cols["ground"]]),
            "size": np.concatenate([cols["size"], cols["size"]]),
            "source_frame": np.concatenate([cols["source_frame"], cols["source_frame"]]),
            "successor": np.concatenate([succ, np.where(succ >= 0, succ + m, -1)]),
            "mirrored": np.concatenate([cols["mirrored"], np.ones(m, bool)])}


def _save_plate(folder, background):
    """The footage's background plate as ``background.png`` (uint8, or float in 0..255 rounded)."""
    plate = np.clip(np.asarray(background, np.float32) + 0.5, 0, 255).astype(np.uint8) \
        if np.asarray(background).dtype != np.uint8 else np.asarray(background)
    if not cv2.imwrite(os.path.join(folder, BACKGROUND_PNG), plate):
        raise OSError(f"writing {BACKGROUND_PNG} in {folder} failed")
