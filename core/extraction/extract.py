"""Footage to sprite library (paper Sections 2 and 2.1), streaming.

Two passes over the clip. The first samples frames spread over it to choose
and fit the key, build the background model and size the billboard raster.
The second keys every frame, finds the subject(s), drops unusable frames
(subject missing, touching the frame border, cut by the raster, merged with
another subject, not moving), corrects perspective and streams each sprite to
disk. Peak memory depends on the frame size and the sample count, never on
the clip's length.

Without a calibrated camera the first pass also picks the uncalibrated model
(top-down, a level side view, or an oblique view whose sizes are unknown) and
its scale (a known length, the subject's height, or an assumed 1 mm per
pixel), the turned copies (``turns`` auto: quarter turns from above), and
finds out whether the camera moves
(registered neighbouring frames); a camera that moves has every frame
registered to the background in the second pass, so that ground positions
are the subject's, not the camera's. What was assumed is in the summary and
the manifest (``camera_model``).
"""

import os
import shutil
import time
from dataclasses import asdict, dataclass, replace

import cv2
import numpy as np

from ..errors import VideoSpritesError
from ..io.library import file_sha256
from ..io.library_writer import LibraryWriter
from ..progress import check_cancel, report
from .billboard import Raster
from .camera import UNCALIBRATED, Camera, FrameRegistrar, load_camera
from .footage import open_footage
from .follow import check_turning
from .keying import choose_key, fit_key, frame_background, load_clean_plate
from .mosaic import BackgroundMosaic
from .options import DROP_REASONS, ExtractOptions, ExtractResult, still_subject
from .sprites import Identities, billboard_sprite, detect, movers, overlap, refine
from .view import camera_motion, choose_turns, fit_raster, uncalibrated_camera

__all__ = ["ExtractOptions", "ExtractResult", "extract", "library_paths", "DROP_REASONS"]

def library_paths(dest, subjects):
    """Library folder(s) written for ``subjects`` subjects: ``dest`` or ``dest_1``, ``dest_2``, ..."""
    dest = os.path.abspath(os.fspath(dest))
    if subjects == 1:
        return [dest]
    return [f"{dest}_{k + 1}" for k in range(subjects)]


def _sample(footage, n, cancel, start=0, stop=None):
    stop = footage.count if stop is None else min(stop, footage.count)
    step = max((stop - start) // n, 1)
    out = []
    for i, frame in footage.frames(start=start, step=step):
        check_cancel(cancel)
        if i >= stop:
            break
        out.append(frame)
        if len(out) >= n:
            break
    return out


_ALPHA_PAD = 8


def _pad(frame, pad):
    return cv2.copyMakeBorder(frame, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)


def _register_clip(clip, opts, pad, small_model, registrar, cancel, progress, keep=60):
    """Register every frame of the range; returns up to ``keep`` (frame, subject mask, offset) spread over it.

    The samples are what :class:`~core.extraction.mosaic.BackgroundMosaic` takes.
    """
    stop = clip.count if opts.stop is None else min(opts.stop, clip.count)
    total = max(stop - opts.start, 1)
    picks = set(np.linspace(opts.start, stop - 1, min(keep, total)).round().astype(int).tolist())
    samples = []
    for n, (index, frame) in enumerate(clip.frames(start=opts.start)):
        if index >= stop:
            break
        check_cancel(cancel)
        if pad:
            frame = _pad(frame, pad)
        moving = movers(small_model, frame)
        off = registrar.update(frame, index, moving)
        if index in picks:
            samples.append((frame, moving, off))
        if n % 8 == 0:
            report(progress, 0.02 + 0.33 * min((n + 1) / total, 1.0), f"registering frame {index}")
    if not samples:
        raise VideoSpritesError(f"{clip.path}: no frame could be decoded in range {opts.start}:{opts.stop}",
                                path=clip.path)
    return samples


def _commit(writers, dests, existed):
    """Rename every finished library into place: all of them, or (new ones) none.

    When one rename fails, the libraries this call already put in place that
    did not exist before are taken away again, so several subjects never leave
    half a result. (A library replaced with ``overwrite`` cannot be brought
    back; its new version stays.)
    """
    done = []
    try:
        for k, w in enumerate(writers):
            w.__exit__(None, None, None)
            done.append(k)
    except BaseException as exc:
        for w in writers[len(done) + 1:]:
            w.__exit__(type(exc), exc, exc.__traceback__)
        for k in done:
            if not existed[k]:
                shutil.rmtree(dests[k], ignore_errors=True)
        raise


@dataclass
class _FirstPass:
    """What the first pass decided from frames sampled over the clip."""

    clip: object
    kind: str
    reason: str
    pad: int
    model: object
    camera: Camera
    cam_info: dict
    registrar: object
    raster: Raster
    areas: list
    min_area: int
    small_model: object = None  # the key at half size, for finding subjects (fitted before any mosaic)
    mosaic: object = None
    base: float = 0.02  # progress fraction where the second pass starts


def _check_targets(dest, opts, overwrite):
    """The library folders to write and whether each existed: refused before any frame is read."""
    dests = library_paths(dest, opts.subjects)
    existed = [os.path.exists(d) for d in dests]
    for d in dests:
        if os.path.exists(d) and not overwrite:
            raise VideoSpritesError(f"{d} already exists; pass --overwrite to replace it")
        if not os.path.isdir(os.path.dirname(d)):
            raise VideoSpritesError(f"cannot write {d}: folder {os.path.dirname(d)} does not exist")
    return dests, existed


def _check_camera(camera, opts, clip):
    """A given camera (or its JSON path) as a Camera that fits the clip, or None."""
    if isinstance(camera, (str, os.PathLike)):
        camera = load_camera(camera)
    if camera is not None and (opts.camera_model != "auto" or opts.known_length is not None or
                               opts.subject_height is not None or opts.scale is not None):
        raise VideoSpritesError("a calibrated camera file sets the model and the scale; leave out "
                                "--camera-model, --scale, --known-length and --subject-height")
    if camera is not None and tuple(camera.image_size) != tuple(clip.size):
        raise VideoSpritesError(f"camera is for {camera.image_size[0]}x{camera.image_size[1]} images but "
                                f"{clip.path} is {clip.size[0]}x{clip.size[1]}")
    return camera


def _fit_key(clip, samples, opts, plate=None):
    """``(kind, reason, pad, model, motion)``: the key fitted to the samples and the background's shift.

    ``plate`` is the clean plate (float32 BGR) when one was given: the
    background instead of the samples' median, and a still camera.
    """
    if opts.key == "auto":
        kind, reason = choose_key(samples, clip.channels)
    else:
        kind, reason = opts.key, "chosen"
    # Frames that are already cut-out sprites often touch their own edges;
    # a transparent margin keeps them from counting as "touching the border".
    pad = _ALPHA_PAD if kind == "alpha" else 0
    if pad:
        samples[:] = [_pad(f, pad) for f in samples]
    model = fit_key(samples, kind, opts.key_colour, opts.shadow_min, opts.softness,
                    background=None if pad else plate)
    motion = None
    if kind == "difference" and not pad and plate is None:
        # Does the background move? Registered neighbouring frames tell (the temporal median's
        # coverage alone misses a slow pan).
        motion = camera_motion(clip, model, opts.start, opts.stop)
        if motion is not None and motion > 1.0 and not model.local:
            model = fit_key(samples, kind, opts.key_colour, opts.shadow_min, opts.softness, moving=True)
    return kind, reason, pad, model, motion


def _fit_camera(camera, clip, opts, samples, model, pad, min_area):
    """``(camera, cam_info)``: the given camera shifted by the pad, or the uncalibrated model that fits."""
    size = (clip.size[0] + 2 * pad, clip.size[1] + 2 * pad)
    if camera is None:
        return uncalibrated_camera(opts, samples, model, size, min_area, clip.path, pad)
    if pad and camera.model == "pinhole":
        K = camera.K.copy()
        K[:2, 2] += pad
        camera = Camera(size, K, camera.dist, camera.R, camera.t)
    return camera, {"model": camera.model, "reason": "a camera file was given",
                    "metres_per_pixel": getattr(camera, "metres_per_pixel", None), "scale_from": "camera file"}


def _first_pass(clip, camera, opts, progress, cancel, plate=None):
    """Sample the clip; choose and fit the key, the camera model, registration and the raster.

    ``plate``: the clean plate (float32 BGR), or None for the samples' temporal median.
    """
    min_area = opts.min_area or max(20, int(2e-4 * clip.size[0] * clip.size[1]))
    report(progress, 0.0, "sampling frames")
    samples = _sample(clip, opts.samples, cancel, opts.start, opts.stop)
    if not samples:
        raise VideoSpritesError(f"{clip.path}: no frame could be decoded in range {opts.start}:{opts.stop}")
    kind, reason, pad, model, motion = _fit_key(clip, samples, opts, plate)
    camera, cam_info = _fit_camera(camera, clip, opts, samples, model, pad, min_area)
    # a camera that turns (a tracker's aligned crop) is refused here, before anything is written
    cam_info["turning"] = check_turning(clip, model, kind, opts.start, opts.stop)
    turns, why = choose_turns(opts, camera, cam_info, clip.path)
    cam_info["turns"] = {"asked": opts.turns, "turns": turns, "reason": why}
    opts = replace(opts, turns=turns)
    cam_info["moving"] = bool(model.local)
    cam_info["background_shift_px_per_4_frames"] = motion
    registrar = None
    if opts.register == "on" or (opts.register == "auto" and model.local):
        if camera.model not in UNCALIBRATED:
            raise VideoSpritesError(f"{clip.path}: the camera moves, but a calibrated camera is fixed to the floor; "
                                    "extract without --camera (top-down or side view), which registers the "
                                    "frames to the background, or pass --register off", path=clip.path)
        registrar = FrameRegistrar(clip.path)
    raster, areas, most = fit_raster(camera, samples, model, opts, min_area)
    if raster is None:
        still = ("; if the subject sits still most of the clip, give a clean plate (--clean-plate IMAGE_OR_FRAME)"
                 if kind == "difference" and plate is None else "")
        raise VideoSpritesError(f"{clip.path}: no subject found (checked {len(samples)} frames spread over "
                                f"the clip with the {kind} key); try another --key{still}")
    if most < opts.subjects:
        # Told before any library is begun: tracking cannot fill a library for a subject never seen.
        raise VideoSpritesError(f"{clip.path}: {opts.subjects} subjects asked for, but no more than {most} "
                                f"{'was' if most == 1 else 'were'} seen apart in the {len(samples)} frames "
                                "checked; ask for fewer subjects")
    return _FirstPass(clip, kind, reason, pad, model, camera, cam_info, registrar, raster, list(areas), min_area,
                      model.downscaled(2))


def _register_background(first, opts, progress, cancel):
    """A moving camera: register every frame and build the background mosaic, before anything is written.

    Footage that cannot be registered leaves nothing behind, and the whole
    clip's frames give the moving background its median.
    """
    samples = _register_clip(first.clip, opts, first.pad, first.small_model, first.registrar, cancel, progress)
    if first.model.local:
        first.mosaic = BackgroundMosaic(samples)
        # the spatial median's noise level counts the floor's texture too
        first.model = replace(first.model, noise=min(first.model.noise, first.mosaic.noise))
        first.cam_info["background"] = {"kind": "mosaic", "frames": len(samples), "size": list(first.mosaic.size),
                                        "coverage": round(first.mosaic.coverage(), 4),
                                        "noise": round(first.mosaic.noise, 3)}
    first.base = 0.35


class _SecondPass:
    """Every frame keyed, its subjects tracked and cut into sprites, streamed to the libraries' writers."""

    def __init__(self, first, opts, writers):
        self.first, self.opts, self.writers = first, opts, writers
        n = len(writers)
        self.dropped = [dict.fromkeys(DROP_REASONS, 0) for _ in range(n)]
        self.max_jump = 0.25 * max(first.clip.size)
        # which blob is which library's subject: one individual per library (see Identities)
        self.identities = Identities(n, self.max_jump, first.clip.fps)
        # subject areas from frames where every subject was found apart (seeded from the
        # samples), to tell two touching subjects from one
        self.areas = first.areas
        self.frames_read = 0

    def _typical_area(self):
        return np.median(self.areas[-200:])

    def frame(self, index, frame):
        """Key one frame and add a sprite (or a drop reason) for each subject."""
        first, n = self.first, len(self.writers)
        self.frames_read += 1
        if first.pad:
            frame = _pad(frame, first.pad)
        if n > 1:
            # two more than the libraries: others in view are tracked too, so none is taken for them
            subs, colours = detect(first.small_model, frame, n + 2, first.min_area, colours=True)
        else:
            subs, colours = detect(first.small_model, frame, n, first.min_area), None
        fcam = first.camera
        if first.registrar is not None:
            if index not in first.registrar.offsets:
                raise VideoSpritesError(f"{first.clip.path}: frame {index} decoded now but not when the frames "
                                        "were registered; the file may be damaged", path=first.clip.path)
            fcam = first.camera.shifted(first.registrar.offsets[index])
        if n > 1 and len(self.areas) >= 3:
            # With several subjects, the next-largest blob may be noise.
            keep = [b for b, s in enumerate(subs) if s.area >= 0.25 * self._typical_area()]
            subs, colours = [subs[b] for b in keep], [colours[b] for b in keep]
        if not subs:
            background = None
        elif first.mosaic is not None:
            background = first.mosaic.background(first.registrar.offsets[index],
                                                 lambda: frame_background(first.model, frame))
        else:
            background = frame_background(first.model, frame)
        if n > 1:
            typical = self._typical_area() if len(self.areas) >= 3 else None
            assigned = self.identities.step(index, subs, colours, typical)
        else:
            assigned = [subs[0] if subs else None]
        taken = []  # subjects already written this frame (by bbox)
        for k, sub in enumerate(assigned):
            # a drop reason from the identities (merged, missing, identity), or the subject
            why = sub if isinstance(sub, str) else self._subject(k, sub, len(subs), index, frame, fcam,
                                                                 background, taken)
            if why:
                self.dropped[k][why] += 1

    def _subject(self, k, sub, found, index, frame, fcam, background, taken):
        """Add subject ``k``'s sprite of this frame; returns the drop reason, or None when it was kept."""
        first, opts, n = self.first, self.opts, len(self.writers)
        if sub is None:
            return "missing"
        tr = self.identities.slots[k]
        if found == n:
            self.areas.append(sub.area)
        if sub.touches_border:
            return "border"
        try:
            fine = refine(first.model, fcam, first.raster, frame, background, sub, first.min_area)
            if fine is None:
                return "missing"
            sub, alpha, shadow, colour, origin, clipped = fine
            if any(overlap(sub.bbox, b) > 0.5 for b in taken):
                # two coarse blobs (one subject split in two at half size) refined to the same subject
                return "merged"
            taken.append(sub.bbox)
            if sub.touches_border:
                return "border"
            made = None if clipped else billboard_sprite(fcam, first.raster, alpha, shadow, colour, origin, sub)
        except VideoSpritesError:
            made = None
        if made is None:
            return "cut"
        rgba, sh, g, size = made
        if opts.min_motion > 0:
            prev_frame, prev_ground = tr.last_frame, tr.last_ground
            tr.last_frame, tr.last_ground = index, g
            if prev_frame == index - 1 and np.hypot(*(g - prev_ground)) * first.clip.fps < opts.min_motion:
                return "still"
        self.writers[k].add(rgba, sh, g, size, index)
        return None

    def run(self, progress, cancel):
        clip, opts = self.first.clip, self.opts
        stop = clip.count if opts.stop is None else min(opts.stop, clip.count)
        total = max(stop - opts.start, 1)
        base = self.first.base
        for index, frame in clip.frames(start=opts.start):
            if opts.stop is not None and index >= opts.stop:
                break
            check_cancel(cancel)
            self.frame(index, frame)
            if self.frames_read % 8 == 0:
                report(progress, base + (0.98 - base) * min(self.frames_read / total, 1.0), f"frame {index}")
        if self.frames_read == 0:
            raise VideoSpritesError(f"{clip.path}: no frame could be decoded")


def _registration_info(registrar):
    if registrar is None:
        return None
    offs = np.array(list(registrar.offsets.values())).reshape(-1, 2)
    return {"motion": "translation", "frames": len(registrar.offsets), "key_frames": registrar.key_frames,
            "extent_px": [float(v) for v in np.ptp(offs, axis=0)],
            "min_correlation": float(min(registrar.correlations)) if registrar.correlations else None,
            "positions": "in the first frame's picture, the camera's motion taken out"}


def _finish_libraries(first, opts, second, dests, progress):
    """Mirror, turn and finish every library's files (still in their temp folders); returns the kept counts."""
    writers = second.writers
    for k, w in enumerate(writers):
        if len(w) == 0:
            why = ", ".join(f"{n} {r}" for r, n in second.dropped[k].items() if n)
            raise VideoSpritesError(f"{first.clip.path}: no usable frames for {dests[k]} ({why})")
    report(progress, 0.98, "turning" if opts.turns > 1 else "mirroring" if opts.mirror else "writing")
    kept = [len(w) for w in writers]
    model = first.model
    # The temporal median is the plate only for a still camera; a moving one has none.
    plate = (model.background if model.background is not None and not model.local and first.registrar is None
             else None)
    first.cam_info["registered"] = _registration_info(first.registrar)
    for k, w in enumerate(writers):
        right = first.camera.right_on_ground(w.grounds)
        w.finish(mirror=opts.mirror, camera_right=right, smooth=opts.smooth, background=plate, turns=opts.turns,
                 extra_manifest={"extraction": {"frames_read": second.frames_read, "kept": kept[k],
                                                "dropped": second.dropped[k]},
                                 "camera_model": first.cam_info})
    return kept


def extract(footage, dest, camera=None, options=None, overwrite=False, progress=None, cancel=None):
    """Turn a clip into sprite libraries.

    Parameters
    ----------
    footage : str
        Video file, image folder or printf pattern.
    dest : str
        Library folder (with several subjects, ``dest_1``, ``dest_2``, ...).
    camera : core.extraction.camera.Camera or str or None
        Ground-calibrated camera, or a camera JSON path; None means an
        uncalibrated view (top-down or side, see ``options.camera_model``) at
        the scale the options give.
    options : ExtractOptions, optional
    overwrite : bool
        Replace existing libraries (only once the new ones are complete).
    progress, cancel : callable, optional
        See :mod:`core.progress`.

    Returns
    -------
    ExtractResult

    Raises
    ------
    VideoSpritesError
        Unreadable footage, bad camera, no subject found, or no usable frame.
        Nothing is written then.
    """
    t0 = time.perf_counter()
    opts = options or ExtractOptions()
    opts.validate()
    dests, existed = _check_targets(dest, opts, overwrite)
    clip = open_footage(footage, fps=opts.fps)
    plate = None if opts.clean_plate is None else load_clean_plate(opts.clean_plate, clip)
    first = _first_pass(clip, _check_camera(camera, opts, clip), opts, progress, cancel, plate)
    opts = replace(opts, turns=first.cam_info["turns"]["turns"])  # "auto" resolved by the first pass
    if first.registrar is not None:
        _register_background(first, opts, progress, cancel)
    source = {"path": os.path.abspath(clip.path), "sha256": file_sha256(clip.path) if os.path.exists(clip.path)
              else None, "kind": clip.kind, "frames": clip.count, "size": list(clip.size)}
    cam_info = first.cam_info
    params = asdict(opts)
    if isinstance(opts.clean_plate, (str, os.PathLike)):
        params["clean_plate"] = os.path.abspath(os.fspath(opts.clean_plate))
    elif opts.clean_plate is not None:
        params["clean_plate"] = int(opts.clean_plate)  # a frame of the clip
    params.update(key_chosen=first.kind, key_reason=first.reason, key_model=first.model.describe(),
                  min_area_px=first.min_area, camera_model_chosen=cam_info["model"],
                  camera_model_reason=cam_info["reason"], metres_per_pixel=cam_info["metres_per_pixel"])
    writers = [LibraryWriter(d, first.raster.as_dict(), clip.fps, source, params, first.camera.to_json(), overwrite)
               for d in dests]
    entered = []
    try:
        for w in writers:
            entered.append(w.__enter__())
        second = _SecondPass(first, opts, writers)
        second.run(progress, cancel)
        still = still_subject(first.kind, bool(first.model.local or first.registrar is not None), opts.clean_plate,
                              second.dropped, second.frames_read)
        for w in writers:
            w.params["still_subject"] = still  # in the manifest's params: null, or what was seen and the remedy
        params["still_subject"] = still
        kept = _finish_libraries(first, opts, second, dests, progress)
    except BaseException as exc:
        for w in reversed(entered):
            w.__exit__(type(exc), exc, exc.__traceback__)
        raise
    _commit(writers, dests, existed)
    report(progress, 1.0, "done")
    registrar = first.registrar
    return ExtractResult(dests, first.kind, first.reason, second.frames_read, kept, second.dropped,
                         first.raster.as_dict(), time.perf_counter() - t0, params, cam_info,
                         dict(registrar.offsets) if registrar is not None else {},
                         notes=[n for n in (cam_info.get("warning"), still and still["note"]) if n])
