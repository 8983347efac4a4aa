"""Benchmark: the Figure 7 scenes on a 30,000-sprite library, procedural or extracted from synthetic footage.

Prints time and costs per scene:

- (a) a circle path, 300 output frames: time until the path is walked with a mean
  distance under 5% of the radius, and until the cost is within 1% of its final value;
  then one run per seed (``--seeds``) to its own convergence: time to within 1% of its final cost;
- (b) replacement vs beam search given the same time;
- (c) crossing with anti-collision, (d) path then frame constraint, (e) formation;
- (f) 64 actors assembling on an 8 x 8 grid (long; ``--scenes f``), within 15 minutes.

Usage::

    .venv/bin/python bench/bench_scenes.py [--scenes abcdef] [--sprites 30000]
    .venv/bin/python bench/bench_scenes.py --footage 17000 [--scenes abcdef]

The library and its shortest-path cache are kept in the temp folder between runs;
the first run also reports the time to compute the ``F``/``B`` sets.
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

from core.costs.path import polyline_distance  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.costs.motion import positions  # noqa: E402
from core.search.solve import solution_dict, solve_animation  # noqa: E402
from core.spec.parse import parse_spec  # noqa: E402
from footage_library import footage_library, footage_scene_a  # noqa: E402
from motion_library import (make_motion_library, scene_a, scene_b, scene_c, scene_d, scene_e,  # noqa: E402
                            scene_f)


def library(n, tagged):
    path = os.path.join(tempfile.gettempdir(), "video_sprites_bench", f"motion{n}_t{tagged}")
    if os.path.isdir(path):
        return load_library(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    t = time.perf_counter()
    lib = make_motion_library(path, n, seed=1, tagged_runs=tagged)
    print(f"built a {n}-sprite library in {time.perf_counter() - t:.1f} s")
    return lib


def spec_of(data, lib, seed=1, **opt):
    d = dict(data)
    d["optimizer"] = dict(d.get("optimizer", {}), **opt)
    return parse_spec(d, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=seed)


def show(name, sol, wall):
    st = sol["stats"]
    print(f"({name}) total {sol['total_cost']:.4g} in {wall:.1f} s "
          f"[paths {st.get('paths_s', 0):.1f} s, optimize {st.get('optimize_s', 0):.1f} s, "
          f"{st.get('iterations', 0)} tries, {st.get('accepted', 0)} kept, stopped by {st.get('stopped', '-')}]")
    for c in sol["costs"]:
        if c["type"] in ("smoothness", "length", "speed") and len(sol["actors"]) > 2:
            continue
        m = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in c["measures"].items() if k != "pairs"}
        print(f"    {c['type']:<10} {','.join(c['actors'][:2]):<18} cost {c['cost']:10.4g}  {m}"
              f"{'  UNMET' if c['unmet'] else ''}")


def bench_a(lib, data, radius):
    pts = np.asarray(data["constraints"][0]["points"])
    spec = spec_of(data, lib, patience=600, time_limit=60.0)
    marks = {}
    disp = np.asarray(lib.displacement, np.float64)
    total_len = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    t0 = time.perf_counter()

    def watch(actor, seq, total):
        if "met" in marks:
            return
        p, _ = positions(seq[None], np.array([len(seq)]), disp, pts[0], "start")
        d = polyline_distance(p[0], pts).mean()
        # Walked: the last position is near the path's end and the track went all the way round.
        arc = np.sum(np.linalg.norm(np.diff(p[0], axis=0), axis=1))
        if d <= 0.05 * radius and np.linalg.norm(p[0, -1] - pts[-1]) <= 0.05 and arc >= 0.9 * total_len:
            marks["met"] = time.perf_counter() - t0

    res = solve_animation(spec, [lib], on_improvement=watch)
    wall = time.perf_counter() - t0
    sol = solution_dict(res)
    hist = np.array(sol["history"])
    final = hist[-1, 2]
    within = hist[np.argmax(hist[:, 2] <= final * 1.01), 0]
    st = sol["stats"]
    show("a", sol, wall)
    d = polyline_distance(np.array([f["position"] for f in sol["actors"][0]["frames"]]), pts)
    print(f"    circle radius {radius:.3f} m, {sol['actors'][0]['length']} frames, mean distance "
          f"{d.mean():.4f} m = {d.mean() / radius:.1%} of the radius; paths {st['paths_s']:.1f} s")
    met = marks.get("met")
    print(f"    path walked with mean distance <= 5% radius after {met:.1f} s" if met is not None
          else "    path criteria not met")
    first = st["runs"][0]
    print(f"    first run ({first['init']} start, {first['init_s']:.1f}-{first['start_s']:.1f} s) converged "
          f"({first['stopped']}) at {first['end_s']:.1f} s, total {first['total']:.4g} = "
          f"{first['total'] / final:.3f} x the best of {len(st['runs'])} runs")
    print(f"    cost within 1% of the best after {within:.1f} s (times from the solve's start)")


def bench_a_seeds(lib, data, seeds):
    """One run per seed from the beam-search start, to its own convergence (patience 600, no time limit)."""
    print(f"  (a) convergence, {len(seeds)} seeds, one run each (beam start, patience 600):")
    within, finals = [], []
    for seed in seeds:
        res = solve_animation(spec_of(data, lib, seed=seed, patience=600, init="beam"), [lib])
        hist = np.array(res.history)
        final = hist[-1, 2]
        w = hist[np.argmax(hist[:, 2] <= final * 1.01), 0]
        run = res.stats["runs"][0]
        within.append(w)
        finals.append(final)
        print(f"    seed {seed}: total {final:.4g}, within 1% of it after {w:.1f} s, converged ({run['stopped']}) "
              f"at {run['end_s']:.1f} s, {res.stats['iterations']} tries "
              f"({(run['end_s'] - run['start_s']) / res.stats['iterations'] * 1e3:.2f} ms each)")
    within = np.array(within)
    print(f"    within 1% of the final cost after: median {np.median(within):.1f} s, max {within.max():.1f} s; "
          f"<= 10 s for {int(np.sum(within <= 10.0))} of {len(seeds)} seeds; totals mean {np.mean(finals):.4g}")


def _seeds(text):
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def bench_b(lib, seconds=10.0):
    data = scene_b()
    t = time.perf_counter()
    rep = solution_dict(solve_animation(spec_of(data, lib, init="random", patience=10 ** 9, time_limit=seconds),
                                        [lib]))
    show("b replace", rep, time.perf_counter() - t)
    t = time.perf_counter()
    beam = solution_dict(solve_animation(spec_of(data, lib, beam_width=16, time_limit=seconds), [lib],
                                         method="beam"))
    show("b beam", beam, time.perf_counter() - t)
    print(f"    at {seconds:g} s each: replacement {rep['total_cost']:.4g} vs beam {beam['total_cost']:.4g} "
          f"(widths {beam['stats']['widths']}), ratio beam/replace {beam['total_cost'] / rep['total_cost']:.1f}")


def bench_scene(name, data, lib, **opt):
    t = time.perf_counter()
    sol = solution_dict(solve_animation(spec_of(data, lib, **opt), [lib]))
    show(name, sol, time.perf_counter() - t)
    return sol


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="abcde")
    ap.add_argument("--sprites", type=int, default=30000)
    ap.add_argument("--side", type=int, default=8, help="grid side for (f)")
    ap.add_argument("--footage", type=int, metavar="FRAMES",
                    help="use a library extracted from FRAMES frames of synthetic footage instead of the "
                         "procedural one (17000 frames give about 30,000 sprites; built once, kept)")
    ap.add_argument("--library", help="use this library (with transitions and a 'standing' tag) instead")
    ap.add_argument("--seeds", default="1-5", help="seeds of the convergence runs of (a), e.g. 1-10 ('0' for none)")
    args = ap.parse_args()
    if args.library:
        lib = load_library(args.library)
    elif args.footage:
        folder = os.path.join(tempfile.gettempdir(), "video_sprites_bench", f"footage{args.footage}_s7")
        lib = footage_library(folder, args.footage, seed=7, log=lambda line: print("  built: " + line))
    else:
        lib = library(args.sprites, 0.25)
    print(f"library: {lib.path}, {len(lib.displacement)} sprites, tags {sorted(lib.tags)}")
    extracted = bool(args.library or args.footage)
    if "a" in args.scenes:
        bench_a(lib, *(footage_scene_a() if extracted else scene_a(300)))
        if args.seeds != "0":
            bench_a_seeds(lib, (footage_scene_a() if extracted else scene_a(300))[0], _seeds(args.seeds))
    if "b" in args.scenes:
        bench_b(lib)
    if "c" in args.scenes:
        sol = bench_scene("c", scene_c(), lib, patience=300)
        p0 = np.array([f["position"] for f in sol["actors"][0]["frames"]])
        p1 = np.array([f["position"] for f in sol["actors"][1]["frames"]])
        print(f"    closest approach {np.linalg.norm(p0 - p1, axis=1).min():.3f} m (d_min 0.3)")
    if "d" in args.scenes:
        bench_scene("d", scene_d(), lib, patience=400)
    if "e" in args.scenes:
        data = scene_e()
        sol = bench_scene("e", data, lib, patience=300)
        off = np.asarray(data["constraints"][1]["offset"])
        lead = np.array([f["position"] for f in sol["actors"][0]["frames"]])
        fol = np.array([f["position"] for f in sol["actors"][1]["frames"]])
        lead = np.concatenate([lead, np.repeat(lead[-1:], max(len(fol) - len(lead), 0), 0)])[:len(fol)]
        err = np.linalg.norm(fol - lead - off, axis=1)
        print(f"    formation error mean {err.mean():.4f} m = {err.mean() / np.linalg.norm(off):.1%} of the offset")
    if "f" in args.scenes:
        data = scene_f(side=args.side, frames=100)
        sol = bench_scene("f", data, lib, patience=60, time_limit=900.0)
        col = [c for c in sol["costs"] if c["type"] == "collision"][0]
        short = sum(c["unmet"] for c in sol["costs"] if c["type"] == "length")
        print(f"    {args.side ** 2} actors: {col['measures']['violated_pairs']} violated pairs, "
              f"{short} shorter than 100 frames")
        st = sol["stats"]
        best = min(st["runs"], key=lambda r: r["total"])
        print(f"    kept the {best['init']} start's run ({best['init_s']:.1f}-{best['start_s']:.1f} s start), "
              f"converged ({best['stopped']}) at {best['end_s']:.1f} s of {st['elapsed_s']:.1f} s; "
              f"{len(st['runs'])} runs, totals {st['init_totals']}")


if __name__ == "__main__":
    main()
