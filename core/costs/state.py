"""An actor's state over output steps, for many candidate sequences at once (Section 5).

Every cost is evaluated for many candidate sequences of one actor at once (a
padded :class:`Batch`), the other actors held fixed in a :class:`World`, and
vectorized over steps. :class:`ActorModel` is one actor with its library's
arrays and transition graph. Steps of a window that fall outside an actor's
sequence see the actor hold its first or last state.
"""

import numpy as np

from ..errors import VideoSpritesError
from .motion import held_index, padded_mask, positions, step_frames

__all__ = ["Batch", "World", "ActorModel", "wrap_angle", "STILL", "FAR", "append_rows", "rows_at"]

#: metres per frame below which a sprite has no direction of motion (3 mm/s at 30 fps)
STILL = 1e-4
#: an output frame beyond any timeline
FAR = np.iinfo(np.int64).max // 4


def wrap_angle(a):
    """Angles wrapped to ``[-pi, pi)``."""
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


class Batch:
    """Candidate sequences of one actor: padded sprites, positions, output frames.

    A batch may hold only the *changed part* of the candidates: with a fixed
    start, rows that continue a shared head of the current sequence (``anchor``
    is the position of the rows' first step, ``prev_sprite`` the sprite before
    it); with a fixed end, rows that lead into a shared tail (``anchor`` is the
    position of each row's last step, ``next_sprite`` the sprite after it).
    Costs at output frames outside ``[cut_lo, cut_hi)`` are then the current
    sequence's, cached by :class:`CostModel`.

    Parameters
    ----------
    model : ActorModel
    seqs : ndarray (C, L) int
    lengths : ndarray (C,) int
    anchor : array_like (2,) or (C, 2), optional
        Fixed position of the rows' first (fixed start) or last (fixed end) step.
    anchor_frame : int, optional
        Output frame of that step.
    shared : int
        Steps of the full sequence outside this batch (the shared head or tail).
    prev_sprite, next_sprite : int, optional
        Neighbours of the rows in the full sequence.
    """

    def __init__(self, model, seqs, lengths, anchor=None, anchor_frame=None, shared=0, prev_sprite=None,
                 next_sprite=None):
        spec = model.spec
        self.model = model
        self.seqs = np.asarray(seqs, np.int64)
        self.lengths = np.asarray(lengths, np.int64)
        self.size, self.width = self.seqs.shape
        self.mask = padded_mask(self.lengths, self.width)
        self.fixed = spec.fixed
        anchor = spec.position if anchor is None else anchor
        anchor_frame = spec.anchor_frame if anchor_frame is None else anchor_frame
        self.p, self.v = positions(self.seqs, self.lengths, model.displacement, anchor, self.fixed)
        self.frames = step_frames(self.lengths, self.width, anchor_frame, self.fixed)
        self.first = self.frames[:, 0]
        self.shared = int(shared)
        self.n_total = self.lengths + self.shared
        self.prev_sprite = prev_sprite
        self.next_sprite = next_sprite
        self.cut_lo, self.cut_hi = -FAR, FAR
        if shared and self.fixed == "start":
            self.cut_lo = int(anchor_frame)
        elif shared:
            self.cut_hi = int(anchor_frame) + 1
        # A partial batch (beam search) is scored on the steps it has played so far only
        # (and on the path left so far).
        self.partial = False

    @property
    def is_part(self):
        return self.shared > 0

    @classmethod
    def single(cls, model, seq):
        seq = np.asarray(seq, np.int64)
        return cls(model, seq[None, :], np.array([len(seq)]))

    def at_frames(self, frames):
        """Held positions, velocities, sprites at output ``frames`` (K,) or (C, K)."""
        frames = np.broadcast_to(np.asarray(frames, np.int64), (self.size, np.shape(frames)[-1]))
        idx, inside = held_index(frames, self.first, self.lengths)
        p = np.take_along_axis(self.p, idx[:, :, None], axis=1)
        v = np.take_along_axis(self.v, idx[:, :, None], axis=1)
        f = np.take_along_axis(self.seqs, idx, axis=1)
        return p, v, f, inside


class ActorModel:
    """An actor with its library's arrays and transition graph."""

    def __init__(self, spec, library, graph):
        self.spec = spec
        self.library = library
        self.graph = graph
        self.displacement = np.asarray(library.displacement, np.float64)
        self.count = len(self.displacement)
        self.fps = library.fps
        self.speed = np.linalg.norm(self.displacement, axis=1) * self.fps
        for key in ("start_sprite", "end_sprite"):
            s = getattr(spec, key)
            if s is not None and s >= self.count:
                raise VideoSpritesError(f"actor {spec.name!r}: {key} {s} is outside its library's "
                                        f"{self.count} sprites")

    def tag_member(self, tags):
        member = np.zeros(self.count, bool)
        for t in tags:
            member[np.asarray(self.library.tags.get(t, []), np.int64)] = True
        return member


class World:
    """The current sequences of all actors, also laid out on the output timeline.

    Positions and velocities are held before the first and after the last step;
    ``present`` says where an actor actually plays.
    """

    def __init__(self, models):
        self.models = models
        lo = min(m.spec.frame_range[0] for m in models)
        hi = max(m.spec.frame_range[1] for m in models)
        self.origin, self.span = lo, hi - lo
        a = len(models)
        self.p = np.zeros((a, self.span, 2))
        self.v = np.zeros((a, self.span, 2))
        self.sprite = np.zeros((a, self.span), np.int64)
        self.present = np.zeros((a, self.span), bool)
        self.seqs = [None] * a
        self.batches = [None] * a
        # Bounding box and frames of each actor's steps: cheap culling for collisions.
        self.box_lo = np.full((a, 2), np.inf)
        self.box_hi = np.full((a, 2), -np.inf)
        self.span_lo = np.full(a, FAR)
        self.span_hi = np.full(a, -FAR)

    def set(self, a, seq):
        seq = np.asarray(seq, np.int64)
        b = Batch.single(self.models[a], seq)
        self.seqs[a] = seq
        self.batches[a] = b
        frames = np.arange(self.origin, self.origin + self.span)
        p, v, f, inside = b.at_frames(frames)
        self.p[a], self.v[a], self.sprite[a], self.present[a] = p[0], v[0], f[0], inside[0]
        self.box_lo[a], self.box_hi[a] = b.p[0].min(axis=0), b.p[0].max(axis=0)
        self.span_lo[a], self.span_hi[a] = b.frames[0, 0], b.frames[0, -1]

    def index(self, frames):
        return np.asarray(frames, np.int64) - self.origin


def append_rows(seqs, lengths, tail):
    """Rows (C, W) padded with -1, each continued by ``tail`` right after its own length."""
    c, w = seqs.shape
    t = len(tail)
    out = np.full((c, w + t), -1, np.int64)
    out[:, :w] = np.where(np.arange(w)[None, :] < lengths[:, None], seqs[:, :w], -1)
    rows = np.repeat(np.arange(c), t)
    cols = (lengths[:, None] + np.arange(t)[None, :]).ravel()
    out[rows, cols] = np.tile(tail, c)
    return out, lengths + t


def rows_at(batch, frames):
    """Held state of the single-row ``batch`` at per-row ``frames`` (C, K)."""
    idx, inside = held_index(frames, np.repeat(batch.first, len(frames)), np.repeat(batch.lengths, len(frames)))
    return batch.p[0][idx], batch.v[0][idx], batch.seqs[0][idx], inside
