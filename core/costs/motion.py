"""Actor positions from sprite sequences (Section 5, the motion model).

An actor's state at output step ``t`` is ``(p_t, v_t, f_t)``: playing sprite
``f_t`` moves the actor by that sprite's recorded ground displacement,
``p_{t+1} = p_t + d(f_t)`` and ``v_t = d(f_t)``. An actor has either a fixed
start position ``p_0`` or a fixed end position ``p_{n-1}`` (the start is then
free, like the paper's flies).

Many candidate sequences of different lengths are handled at once as a padded
``(C, L)`` array of sprite indices with their lengths; entries past a row's
length are ignored (``-1`` by convention).
"""

import numpy as np

__all__ = ["positions", "padded_mask", "step_frames", "held_index"]


def padded_mask(lengths, width):
    """``(C, width)`` boolean mask of the steps inside each row's length."""
    return np.arange(width)[None, :] < np.asarray(lengths)[:, None]


def positions(seqs, lengths, displacement, anchor, fixed="start"):
    """Ground positions and velocities of padded sprite sequences.

    Parameters
    ----------
    seqs : ndarray (C, L) int
        Sprite indices, row ``c`` valid for its first ``lengths[c]`` entries.
    lengths : ndarray (C,) int
        Sequence lengths (at least 1).
    displacement : ndarray (M, 2)
        Ground displacement of each sprite, metres per frame.
    anchor : array_like (2,) or (C, 2)
        The fixed position: ``p_0`` when ``fixed == "start"``, ``p_{n-1}`` when
        ``fixed == "end"``.
    fixed : {"start", "end"}
        Which end of the sequence is pinned.

    Returns
    -------
    p : ndarray (C, L, 2)
        Positions; past a row's length they hold the last position.
    v : ndarray (C, L, 2)
        Velocities ``d(f_t)``; zero past a row's length.
    """
    seqs = np.asarray(seqs)
    lengths = np.asarray(lengths, np.int64)
    c, width = seqs.shape
    disp = np.asarray(displacement, np.float64)
    mask = padded_mask(lengths, width)
    idx = np.where(mask, seqs, 0)
    # Laid out (C, 2, L) and returned as (C, L, 2) views: the sums run along
    # contiguous memory, and x and y per step are contiguous for the costs.
    v = np.empty((c, 2, width))
    for k in range(2):
        v[:, k] = np.where(mask, np.take(disp[:, k], idx), 0.0)
    # p_t = p_0 + sum_{u < t} v_u (exclusive cumulative sum). Leaving out the last
    # step's velocity too makes every step past the end hold the last position.
    run = np.where(padded_mask(lengths - 1, width)[:, None, :], v, 0.0)
    p = np.empty((c, 2, width))
    p[:, :, 0] = 0.0
    np.cumsum(run[:, :, :-1], axis=2, out=p[:, :, 1:])
    anchor = np.broadcast_to(np.asarray(anchor, np.float64), (c, 2))
    if fixed == "start":
        p += anchor[:, :, None]
    elif fixed == "end":
        last = p[np.arange(c), :, np.maximum(lengths - 1, 0)]
        p += (anchor - last)[:, :, None]
    else:
        raise ValueError(f"fixed must be 'start' or 'end', got {fixed!r}")
    return p.transpose(0, 2, 1), v.transpose(0, 2, 1)


def step_frames(lengths, width, anchor_frame, fixed="start"):
    """Output frame of each step, ``(C, width)`` int64.

    With a fixed start, step 0 plays at ``anchor_frame``; with a fixed end, the
    last step ``n - 1`` does, so the first frame moves as the length changes.
    """
    lengths = np.asarray(lengths, np.int64)
    first = np.full(len(lengths), int(anchor_frame), np.int64)
    if fixed == "end":
        first = first - lengths + 1
    return first[:, None] + np.arange(width)[None, :]


def held_index(frames, first, lengths):
    """Local step index of output ``frames`` for rows starting at ``first``.

    Frames before the first step map to step 0 and frames after the last to
    step ``n - 1`` (the actor holds its first or last state there).

    Parameters
    ----------
    frames : ndarray (..., K) int
        Output frames, broadcast against the rows.
    first : ndarray (C,) int
        Output frame of step 0 of each row.
    lengths : ndarray (C,) int
        Row lengths.

    Returns
    -------
    idx : ndarray (C, K) int64
    inside : ndarray (C, K) bool
        Whether the frame lies inside the row's steps.
    """
    first = np.asarray(first, np.int64)[:, None]
    lengths = np.asarray(lengths, np.int64)[:, None]
    raw = np.asarray(frames, np.int64) - first
    inside = (raw >= 0) & (raw < lengths)
    return np.clip(raw, 0, lengths - 1), inside
