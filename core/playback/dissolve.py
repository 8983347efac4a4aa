"""A one-frame cross-dissolve at each jump of a baked sprite sequence (issue 13).

The paper leaves smoothing the jumps to future work. At a jump ``i -> j``
(``j`` is not ``i``'s natural successor ``s(i)``; a repeat ``i -> i`` is a
held pose, not a jump), the frame that shows ``j`` is replaced by the even
blend, in premultiplied space, of ``s(i)`` (what would have come next) and
``j``::

    P = (p_s(i) + p_j) / 2,  a = (a_s(i) + a_j) / 2,  rgb = P / a

so the change the jump makes is shared between two steps.
``bench/bench_dissolve.py`` measures it on the real mouse library: around a
jump, the largest frame-to-frame change (mean absolute difference of
premultiplied RGB) falls to 0.83 of what it was on seeded walks (617 jumps)
and to 0.74 on the solved paper scenes (13 isolated jumps; alpha 0.79 and
0.62), the share of jumps peaking above the natural steps' 90th percentile
from 41% to 29%, while the blended frame's half-transparent share of the
subject grows from about 8% to 12% and its cover by 2%: the jumps a solve
keeps join similar poses, so the double image is faint. Two- and
three-frame fades gain a few per cent more but blend more frames and need
room between jumps that a solve's dense jumps do not leave.
"""

import numpy as np

from ..errors import VideoSpritesError

__all__ = ["DISSOLVE_FRAMES", "dissolve_jumps"]

#: frames blended per jump (the bench checks this against its own blend)
DISSOLVE_FRAMES = 1


def _premultiplied(img):
    img = img.astype(np.float64)
    a = img[..., 3:4] / 255.0
    return np.concatenate([img[..., :3] * a, img[..., 3:4]], axis=-1)


def _straight_u8(p):
    a = p[..., 3:4]
    rgb = np.divide(p[..., :3] * 255.0, a, out=np.zeros_like(p[..., :3]), where=a > 0)
    return np.clip(np.concatenate([rgb, a], axis=-1) + 0.5, 0, 255).astype(np.uint8)


def dissolve_jumps(frames, sprites, successor, render=None):
    """The baked frames with each jump cross-dissolved over one frame.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 4) uint8
        One image per output step, straight alpha, as the bake makes them
        (:func:`core.playback.bake.composite_sprite`); all of one shape.
    sprites : sequence of int, (n,)
        The sprite each frame shows (``ActorSolution.sprites``).
    successor : sequence of int
        The library's natural successors (``Library.successor``): a sprite
        index, or -1 at the end of a run.
    render : callable, optional
        ``render(k)`` gives the baked image of sprite ``k`` (for instance
        ``lambda k: composite_sprite(lib.rgba[k], lib.shadow[k])``); it is
        asked for ``s(i)`` at each jump ``i -> j``. Without it, or where
        ``i`` ends its run, the frame before the jump stands in for
        ``s(i)``, which the bench finds leaves a little more ghosting.

    Returns
    -------
    list of ndarray (H, W, 4) uint8
        ``n`` frames: frame ``t + 1`` of each jump ``sprites[t] ->
        sprites[t + 1]`` is a new image, the even premultiplied blend of
        ``s(sprites[t])`` and ``frames[t + 1]`` (colour 0 where alpha is 0);
        every other entry is the input array itself, untouched.

    Raises
    ------
    VideoSpritesError
        When the frames are not of one (H, W, 4) uint8 shape, their number
        is not that of the sprites, a sprite is outside ``successor``,
        ``successor`` points outside itself, or ``render`` gives an image
        of another shape or type.
    """
    frames = list(frames)
    sprites = np.asarray(sprites)
    successor = np.asarray(successor)
    if sprites.ndim != 1 or (sprites.size and not np.issubdtype(sprites.dtype, np.integer)):
        raise VideoSpritesError(f"dissolve_jumps: sprites must be a 1-D sequence of integers, got shape "
                                f"{sprites.shape} of {sprites.dtype}")
    if successor.ndim != 1 or (successor.size and not np.issubdtype(successor.dtype, np.integer)):
        raise VideoSpritesError(f"dissolve_jumps: successor must be a 1-D sequence of integers, got shape "
                                f"{successor.shape} of {successor.dtype}")
    if len(frames) != len(sprites):
        raise VideoSpritesError(f"dissolve_jumps: {len(frames)} frames but {len(sprites)} sprites")
    n_lib = len(successor)
    if sprites.size and (sprites.min() < 0 or sprites.max() >= n_lib):
        bad = int(sprites.min()) if sprites.min() < 0 else int(sprites.max())
        raise VideoSpritesError(f"dissolve_jumps: sprite {bad} is outside the library's {n_lib} sprites")
    if n_lib and (successor.min() < -1 or successor.max() >= n_lib):
        raise VideoSpritesError(f"dissolve_jumps: successor points outside the library's {n_lib} sprites")
    shape = None
    for k, f in enumerate(frames):
        f = np.asarray(f)
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 4 or (shape is not None and f.shape != shape):
            raise VideoSpritesError(f"dissolve_jumps: frame {k} is of shape {f.shape} and type {f.dtype}; every "
                                    f"frame must be (H, W, 4) uint8{'' if shape is None else f' like {shape}'}")
        shape = f.shape
        frames[k] = f
    sprites = sprites.astype(np.int64)
    out = list(frames)
    for t in range(len(sprites) - 1):
        i, j = int(sprites[t]), int(sprites[t + 1])
        nxt = int(successor[i])
        if j == nxt or j == i:
            continue
        if render is not None and nxt >= 0:
            before = np.asarray(render(nxt))
            if before.dtype != np.uint8 or before.shape != shape:
                raise VideoSpritesError(f"dissolve_jumps: render({nxt}) gave shape {before.shape} and type "
                                        f"{before.dtype}, not {shape} uint8")
        else:
            before = frames[t]
        out[t + 1] = _straight_u8(0.5 * (_premultiplied(before) + _premultiplied(frames[t + 1])))
    return out
