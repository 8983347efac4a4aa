"""Benchmark: the anti-collision term, for many actors and for two.

Scene (f)'s 64 actors on random walks through a procedural library; one actor's
batch of candidate rows is scored against the other 63. Prints milliseconds per
call of :meth:`core.costs.collision.CollisionTerm.frame_costs` (a spatial hash on
frame and cell) and of the all-pairs sum it replaced (every other actor at every
step, as a dense numpy array), and their ratio; checks that both agree.

Then scene (c)'s two actors, started 0.4 m apart so that they crowd: the
per-frame lookup the term uses for a few others against the spatial hash it
used before for any number, same rows, with their ratio and agreement.

Usage::

    .venv/bin/python bench/bench_collision.py [--side 8] [--rows 100] [--length 120]
"""

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "core"))

import numpy as np  # noqa: E402

import core.costs.model as cc  # noqa: E402
from core.costs.model import CostModel  # noqa: E402
from core.costs.state import Batch  # noqa: E402
from core.search.moves import random_sequence  # noqa: E402
from core.search.shortest_paths import TransitionGraph  # noqa: E402
from core.spec.parse import parse_spec  # noqa: E402
from core.io.transition_store import load_transitions  # noqa: E402
from motion_library import make_motion_library, scene_c, scene_f  # noqa: E402


def all_pairs(term, a, batch, world):
    """The plain sum over every other member and step (the reference)."""
    others = term.members[term.members != a]
    gi = world.index(batch.frames)
    ok = batch.mask & (gi >= 0) & (gi < world.span)
    gi = np.clip(gi, 0, world.span - 1)
    op, pres = world.p[others][:, gi], world.present[others][:, gi] & ok[None]
    dist = np.linalg.norm(op - batch.p[None], axis=-1)
    return term.spec.strength * np.where(pres, np.maximum(term.spec.d_min - dist, 0.0), 0.0).sum(axis=0)


def timed(fn, repeat):
    fn()
    t = time.perf_counter()
    for _ in range(repeat):
        out = fn()
    return (time.perf_counter() - t) / repeat * 1e3, out


def collision_setup(spec_dict, lib, rows, length):
    """A cost model on random walks, one actor's batch of random rows, and its collision term."""
    spec = parse_spec(spec_dict, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=0)
    costs, _ = load_transitions(lib)
    model = CostModel(spec, [lib], [TransitionGraph(costs)])
    rng = np.random.default_rng(0)
    for a, m in enumerate(model.models):
        model.set_sequence(a, random_sequence(m, length, rng))
    m0 = model.models[0]
    seqs = np.stack([random_sequence(m0, length, rng) for _ in range(rows)])
    batch = Batch(m0, seqs, np.full(rows, length, np.int64))
    return model, batch, [t for t in model.terms if t.kind == "collision"][0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=int, default=8)
    ap.add_argument("--rows", type=int, default=100, help="candidate rows per batch")
    ap.add_argument("--length", type=int, default=120, help="steps per row")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    path = os.path.join(tempfile.gettempdir(), "video_sprites_bench", "collision_lib")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    lib = make_motion_library(path, 3000, seed=2)
    model, batch, term = collision_setup(scene_f(side=args.side, frames=args.length - 20), lib, args.rows,
                                         args.length)
    t_hash, (_, got) = timed(lambda: term.frame_costs(0, batch, model.world), args.repeat)
    t_all, want = timed(lambda: all_pairs(term, 0, batch, model.world), args.repeat)
    err = float(np.abs(got - want).max())
    print(f"{args.side ** 2} actors, {args.rows} rows x {args.length} steps against {args.side ** 2 - 1} others: "
          f"hash {t_hash:.2f} ms, all pairs {t_all:.2f} ms, ratio {t_all / t_hash:.1f}x; "
          f"penalised steps {int((want > 0).sum())}, largest difference {err:.2e}")

    model, batch, term = collision_setup(scene_c(half=0.2), lib, args.rows, args.length)
    t_direct, (_, got) = timed(lambda: term.frame_costs(0, batch, model.world), args.repeat)
    keep, cc._DIRECT_MEMBERS = cc._DIRECT_MEMBERS, 0  # the hash, as for any number of members
    try:
        t_hash, (_, want) = timed(lambda: term.frame_costs(0, batch, model.world), args.repeat)
    finally:
        cc._DIRECT_MEMBERS = keep
    err = float(np.abs(got - want).max())
    print(f"2 actors, {args.rows} rows x {args.length} steps against 1 other: per-frame lookup {t_direct:.2f} ms, "
          f"hash {t_hash:.2f} ms, ratio {t_hash / t_direct:.1f}x; penalised steps {int((want > 0).sum())}, "
          f"largest difference {err:.2e}")


if __name__ == "__main__":
    main()
