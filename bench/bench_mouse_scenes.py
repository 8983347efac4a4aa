"""Benchmark: the paper's Figure 7a-c on real, slow footage (issue 13).

``openfield_mouse.mp4`` (all 2,330 frames, mirrored: 4,660 sprites, 1 mm per
pixel, a top-down open field about 0.51 x 0.37 m) with its default
transitions; ``--turns 4`` adds quarter-turned copies (18,640 sprites). The scenes are placed in the arena the footage shows (the box of
its ground positions):

- (a) a circle about the arena's centre, radius 0.3 of its smaller extent,
  started at 5 s with ``max_length`` 30 s: the sequence must grow until the
  circle is walked;
- (b) loiter near the centre, then be at a far corner from 4 s on (get out of
  the way in time);
- (c) two mice crossing each other's path with a minimum distance.

Per scene it prints: unmet constraints, the circle's mean distance against
its radius and the part left, non-natural transitions per output frame
(target: at most 1 in 5), moving repeats (target: at most 2% of frames), the
mean cost of the jumps used against the library's typical jump, and the time.

Needs ``../shared/footage``. The library is extracted once into ``--cache``
(default ``/tmp/vs13s/mouse``) and reused; ``--library`` uses one made before.

Run: ``nice -n 10 .venv/bin/python bench/bench_mouse_scenes.py [--scenes abc] [--time-limit 60]
[--distance-scale 1] [--turns 4] [--init reach] [--fraction 0.3]``
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "core"))

import numpy as np  # noqa: E402

from core.costs.path import polyline_distance  # noqa: E402
from core.io.library import load_library  # noqa: E402
from core.search.solve import solution_dict, solve_animation  # noqa: E402
from core.spec.parse import parse_spec  # noqa: E402
from core.io.transition_store import load_transitions  # noqa: E402
from mouse_scenes import FOOTAGE, arena, mouse_scene_a, mouse_scene_b, mouse_scene_c  # noqa: E402


def mouse_library(folder, turns=1):
    """The mouse library in ``folder`` (extracted and given transitions once)."""
    from core.extraction.extract import ExtractOptions, extract
    from core.transitions.find import find_transitions
    if not os.path.isfile(os.path.join(folder, "manifest.json")):
        t = time.perf_counter()
        extract(os.path.join(FOOTAGE, "openfield_mouse.mp4"), folder,
                options=ExtractOptions(mirror=True, turns=turns))
        print(f"extracted the mouse in {time.perf_counter() - t:.1f} s")
    lib = load_library(folder)
    if lib.manifest.get("turns", 1) != turns:
        sys.exit(f"{folder} holds a library with {lib.manifest.get('turns', 1)} turns, not {turns}: "
                 "give another --cache")
    if not os.path.isfile(os.path.join(lib.transitions_dir, "transitions.json")):
        t = time.perf_counter()
        find_transitions(lib)
        print(f"found transitions in {time.perf_counter() - t:.1f} s")
        lib = load_library(folder)
    return lib


def jump_figures(lib, sol):
    """Per actor: (jumps per frame, moving repeats per frame, mean jump cost, frames)."""
    costs, _ = load_transitions(lib)
    c = costs.tocsr()
    succ = np.asarray(lib.successor, np.int64)
    disp = np.linalg.norm(np.asarray(lib.displacement, np.float64), axis=1)
    out = []
    for a in sol["actors"]:
        s = np.array([f["sprite"] for f in a["frames"]], np.int64)
        jump = succ[s[:-1]] != s[1:]
        moving_repeat = (s[:-1] == s[1:]) & (disp[s[:-1]] >= 1e-4)
        jc = np.asarray(c[s[:-1][jump], s[1:][jump]]).ravel() if jump.any() else np.zeros(0)
        out.append((jump.sum() / len(s), moving_repeat.sum() / len(s), float(jc.mean()) if jc.size else 0.0,
                    len(s)))
    return out


def report(name, lib, sol, wall, typical):
    print(f"({name}) total {sol['total_cost']:.4g} in {wall:.1f} s, {sol['stats'].get('iterations', 0)} tries; "
          f"unmet: {len(sol['unmet'])}")
    for u in sol["unmet"]:
        print(f"    unmet: {u}")
    print("    runs: " + "; ".join(f"from the {r['init']} start ({r['start_s']:.0f}-{r['end_s']:.0f} s) {r['total']:.4g}"
                                    for r in sol["stats"].get("runs", [])))
    ok = not sol["unmet"]
    for a, (jr, mr, jc, n) in zip(sol["actors"], jump_figures(lib, sol)):
        print(f"    {a['name']}: {n} frames ({n / lib.fps:.1f} s), non-natural transitions {jr:.3f} per frame "
              f"(one every {1 / max(jr, 1e-9):.1f} frames; target >= 5), moving repeats {mr * 100:.1f}% "
              f"(target <= 2%), mean jump cost {jc:.3g} = {jc / typical:.2f} x the library's median jump")
        ok &= jr <= 0.2 and mr <= 0.02
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", help="folder of the mouse library (default /tmp/vs13s/mouse, "
                                    "/tmp/vs13s/mouse_turns4 with --turns 4)")
    ap.add_argument("--turns", type=int, choices=(1, 2, 4), default=1,
                    help="turned copies of every sprite (4: quarter turns, as ExtractOptions.turns)")
    ap.add_argument("--scenes", default="abc")
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per solve")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--init", choices=("both", "beam", "random", "reach"),
                    help="the solves' start (default: the spec's, 'both'); 'reach' walks (a)'s circle first "
                         "(and leaves (b) and (c) at the default)")
    ap.add_argument("--fraction", type=float, default=0.3,
                    help="(a)'s radius as a fraction of the arena's smaller extent (the paper's figure: 0.3 or more)")
    ap.add_argument("--distance-scale", type=float, default=1.0,
                    help="scales (a)'s path distance strength (1: the scene's own)")
    args = ap.parse_args()
    if not os.path.isdir(FOOTAGE):
        sys.exit(f"footage not found at {FOOTAGE}")
    cache = args.cache or "/tmp/vs13s/mouse" + ("" if args.turns == 1 else f"_turns{args.turns}")
    lib = mouse_library(cache, args.turns)
    costs, _ = load_transitions(lib)
    coo = costs.tocoo()
    nat = np.asarray(lib.successor)[coo.row] == coo.col
    typical = float(np.median(coo.data[~nat]))
    lo, hi = arena(lib)
    print(f"== openfield mouse: {len(lib)} sprites, arena {hi[0] - lo[0]:.3f} x {hi[1] - lo[1]:.3f} m, "
          f"median jump cost {typical:.3g}; {args.time_limit:g} s per solve ==")
    met = {}
    for name in args.scenes:
        if name == "a":
            data, extra = mouse_scene_a(lib, fraction=args.fraction)
        else:
            data, extra = {"b": mouse_scene_b, "c": mouse_scene_c}[name](lib)
        if name == "a" and args.distance_scale != 1.0:
            data["constraints"][0]["distance_strength"] *= args.distance_scale
            print(f"(a) path distance strength x {args.distance_scale:g}: "
                  f"{data['constraints'][0]['distance_strength']:.4g} per square metre")
        data["optimizer"] = dict(data.get("optimizer", {}), time_limit=args.time_limit)
        if args.init and (args.init != "reach" or name == "a"):  # (b) and (c) have no path to reach
            data["optimizer"]["init"] = args.init
        spec = parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=args.seed)
        t = time.perf_counter()
        sol = solution_dict(solve_animation(spec, [lib]))
        ok = report(name, lib, sol, time.perf_counter() - t, typical)
        if name == "a":
            pts = np.asarray(data["constraints"][0]["points"])
            p = np.array([f["position"] for f in sol["actors"][0]["frames"]])
            d = polyline_distance(p, pts)
            path = [c for c in sol["costs"] if c["type"] == "path"][0]["measures"]
            r = extra["radius"]
            print(f"    circle radius {r:.3f} m: mean distance {d.mean():.4f} m = {d.mean() / r * 100:.1f}% of the "
                  f"radius (target <= 5%), left {path['remaining']:.3f} m of {path['path_length']:.3f} m "
                  f"({path['remaining'] / path['path_length'] * 100:.1f}%)")
            ok &= d.mean() <= 0.05 * r and path["remaining"] <= 0.05 * r
        if name == "c":
            p0 = np.array([f["position"] for f in sol["actors"][0]["frames"]])
            p1 = np.array([f["position"] for f in sol["actors"][1]["frames"]])
            k = min(len(p0), len(p1))
            print(f"    closest approach {np.linalg.norm(p0[:k] - p1[:k], axis=1).min():.3f} m "
                  f"(d_min {extra['d_min']:g} m); ends x {p0[-1, 0]:+.3f}, {p1[-1, 0]:+.3f}")
        met[name] = ok
    print("\nall targets: " + ", ".join(f"({k}) {'met' if v else 'MISSED'}" for k, v in met.items()))


if __name__ == "__main__":
    main()
