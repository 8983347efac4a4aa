"""Pose groups: named sets of sprites that a frame constraint (eq. 10) asks for.

Tags are stored in ``LIBRARY/tags.json`` as sprite indices. People think in
frames of the footage, so tagging takes ranges of source frames and tags every
sprite cut from them, mirrored copies included.
"""

import re

import numpy as np

from ..errors import VideoSpritesError
from .library import load_library, save_tags

__all__ = ["parse_frame_ranges", "sprites_of_frames", "tag_frames", "untag"]

_RANGE = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+))?\s*$")
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_ .-]*$")


def parse_frame_ranges(text):
    """Parse ``"120-180, 300, 310-340"`` (inclusive ranges of source frames).

    Returns
    -------
    list of (int, int)
        ``(first, last)`` pairs, in the order given.
    """
    out = []
    for part in str(text).split(","):
        m = _RANGE.match(part)
        if not m:
            raise VideoSpritesError(f"frame range {part.strip()!r}: expected FIRST-LAST or FRAME, "
                                    "e.g. 120-180,300")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise VideoSpritesError(f"frame range {part.strip()!r}: the last frame comes before the first")
        out.append((a, b))
    if not out:
        raise VideoSpritesError("no frame ranges given")
    return out


def sprites_of_frames(library, ranges):
    """Indices of the sprites cut from any of the inclusive source-frame ``ranges``."""
    frames = np.asarray(library.source_frame, np.int64)
    hit = np.zeros(len(frames), bool)
    for a, b in ranges:
        hit |= (frames >= a) & (frames <= b)
    return np.flatnonzero(hit)


def _check_name(name):
    if not isinstance(name, str) or not _NAME.match(name):
        raise VideoSpritesError(f"tag name {name!r}: use letters, digits, '_', '-', '.' and spaces")


def tag_frames(library_path, name, ranges):
    """Add the sprites of source-frame ``ranges`` to tag ``name``; returns (added, total).

    Raises :class:`~core.errors.VideoSpritesError` naming the library when no
    sprite comes from those frames (the file is then left as it was).
    """
    _check_name(name)
    lib = load_library(library_path)
    new = sprites_of_frames(lib, ranges)
    if new.size == 0:
        shown = ", ".join(f"{a}-{b}" if a != b else str(a) for a, b in ranges)
        raise VideoSpritesError(f"{library_path}: no sprite comes from frames {shown} (frames "
                                f"{int(np.min(lib.source_frame))}-{int(np.max(lib.source_frame))} have sprites)")
    tags = {k: set(v.tolist()) for k, v in lib.tags.items()}
    before = len(tags.get(name, ()))
    tags.setdefault(name, set()).update(new.tolist())
    save_tags(library_path, tags)
    return len(tags[name]) - before, len(tags[name])


def untag(library_path, name, ranges=None):
    """Remove the sprites of ``ranges`` (all, when ``None``) from tag ``name``; returns the count left."""
    lib = load_library(library_path)
    if name not in lib.tags:
        known = ", ".join(sorted(lib.tags)) or "none"
        raise VideoSpritesError(f"{library_path}: no tag {name!r} (tags: {known})")
    tags = {k: set(v.tolist()) for k, v in lib.tags.items()}
    if ranges is None:
        del tags[name]
        left = 0
    else:
        tags[name] -= set(sprites_of_frames(lib, ranges).tolist())
        left = len(tags[name])
    save_tags(library_path, tags)
    return left
