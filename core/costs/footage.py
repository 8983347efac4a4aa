"""What an actor's footage can do: its fastest natural runs and tightest turns.

The control terms use these to say why a constraint cannot be met (a path too
tight or too long for the footage's runs) in the footage's own figures.
"""

import numpy as np

from .state import wrap_angle

__all__ = ["FOOTAGE_WINDOW_S", "footage_motion", "run_motion"]


FOOTAGE_WINDOW_S = 0.5


def footage_motion(model):
    """What the footage's natural runs can do: their fastest speed and tightest turn.

    Over every window of :data:`FOOTAGE_WINDOW_S` seconds of a natural run
    (mirrors included): ``fast_speed``, the 95th percentile of the mean
    speed (m/s), ``usual_speed``, the median speed of the windows that move
    at least half the median speed (the subject's usual walk, m/s), and
    ``tight_radius``, the 5th percentile of the turning radius (arc length
    over the change of direction, m) of those windows. Cached on the model.

    Parameters
    ----------
    model : ActorModel

    Returns
    -------
    dict
    """
    cached = getattr(model, "_footage_motion", None)
    if cached is None:
        cached = model._footage_motion = run_motion(model.library.successor, model.displacement, model.fps)
    return cached


def run_motion(successor, displacement, fps):
    """:func:`footage_motion` of a library's runs: ``successor`` and ``displacement`` (m a frame) arrays.

    Parameters
    ----------
    successor : array_like of int (N,)
        Each sprite's natural successor, -1 at a run's end.
    displacement : array_like (N, 2)
        Ground motion to the successor, metres.
    fps : float

    Returns
    -------
    dict
        ``fast_speed``, ``usual_speed`` (m/s) and ``tight_radius`` (m).
    """
    succ = np.asarray(successor, np.int64)
    d = np.asarray(displacement, np.float64).reshape(-1, 2)
    w = max(2, int(round(FOOTAGE_WINDOW_S * fps)))
    cur = np.arange(len(d))
    ok = np.ones(len(d), bool)
    chain = [cur]
    for _ in range(w - 1):
        nxt = succ[cur]
        ok &= nxt >= 0
        cur = np.where(nxt >= 0, nxt, cur)
        chain.append(cur)
    idx = np.stack(chain, 1)[ok]
    out = {"fast_speed": 0.0, "usual_speed": 0.0, "tight_radius": float("inf")}
    if len(idx):
        steps = d[idx]                                     # (K, w, 2)
        arc = np.linalg.norm(steps, axis=-1).sum(axis=1)
        speed = arc / w * fps
        half = w // 2
        h1 = steps[:, :half].sum(axis=1)
        h2 = steps[:, half:].sum(axis=1)
        turn = np.abs(wrap_angle(np.arctan2(h2[:, 1], h2[:, 0]) - np.arctan2(h1[:, 1], h1[:, 0])))
        moving = speed >= 0.5 * np.median(speed)
        radius = arc / np.maximum(2 * turn, 1e-9)          # two halves: the turn between their mean directions
        out["fast_speed"] = float(np.quantile(speed, 0.95))
        if moving.any():
            out["usual_speed"] = float(np.median(speed[moving]))
            out["tight_radius"] = float(np.quantile(radius[moving], 0.05))
    return out
