"""Solving an animation spec end to end, and the solution JSON.

:func:`solve_animation` loads the libraries' transitions and shortest paths,
initializes every actor (random walk or beam search), and runs the chosen
method. :func:`solution_dict` turns the result into the solution format
(``docs/solve.md``); :func:`write_solution` writes it atomically.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .atomic import atomic_write_json
from .beam import beam_search_all, patience_for
from .control_costs import CostModel
from .errors import VideoSpritesError
from .optimize import ApproxPaths, formation_stages, optimize, random_sequence
from .progress import report
from .shortest_paths import TransitionGraph, load_or_compute_paths
from .transition_store import load_transitions

__all__ = ["SOLUTION_FORMAT", "SOLUTION_VERSION", "SolveResult", "solve_animation", "solution_dict",
           "write_solution", "step_cost_for"]

SOLUTION_FORMAT = "video-sprites-solution"
SOLUTION_VERSION = 1


@dataclass
class SolveResult:
    """Sequences, the cost model holding them, and how the search went."""

    model: CostModel
    sequences: list
    method: str
    history: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)


def step_cost_for(costs):
    """Default per-frame cost added to ``C^`` for the ``F``/``B`` sets.

    Natural successors cost nothing, so without it ``F(i)`` would be little more
    than the rest of ``i``'s run; a sixth of the median transition cost makes
    the sets span nearby alternatives instead.
    """
    nz = costs.data[costs.data > 0]
    return float(np.median(nz) / 6.0) if nz.size else 0.0


_MIN_RESTART_S = 1.0
#: a spec left unmet is tried again from a beam search this many times wider, at most this often
_WIDEN = 4
_MAX_WIDENINGS = 2
#: random restarts end after this many runs in a row that beat the best by less than _RESTART_GAIN
_FRUITLESS_RESTARTS = 3
_RESTART_GAIN = 0.01


def _better_than(on_improvement, bound):
    """``on_improvement`` for a later run: only changes that beat the best run so far."""
    if on_improvement is None or bound is None:
        return on_improvement
    return lambda a, seq, total: on_improvement(a, seq, total) if total < bound else None


def _stage(progress, lo, hi):
    if progress is None:
        return None
    return lambda f, msg="": progress(lo + (hi - lo) * f, msg)


def solve_animation(spec, libraries, method=None, time_limit=None, progress=None, cancel=None, use_cache=True,
                    on_improvement=None):
    """Optimize every actor's sprite sequence for ``spec``.

    Parameters
    ----------
    spec : core.spec.AnimationSpec
    libraries : list of core.library.Library
        The libraries the actors' ``library`` indices refer to.
    method : {"replace", "beam"}, optional
        Overrides ``spec.optimizer["method"]``.
    time_limit : float, optional
        Seconds; overrides ``spec.optimizer["time_limit"]``.
    progress, cancel : callable, optional
        See :mod:`core.progress`.
    use_cache : bool
        Read and write the shortest-path cache inside the libraries.
    on_improvement : callable, optional
        Passed to :func:`core.optimize.optimize`.

    Returns
    -------
    SolveResult
    """
    opt = dict(spec.optimizer)
    method = method or opt["method"]
    if method not in ("replace", "beam"):
        raise VideoSpritesError(f"unknown method {method!r}; use 'replace' or 'beam'")
    if time_limit is not None:
        opt["time_limit"] = float(time_limit)
    t0 = time.monotonic()
    graphs = {}
    for a in spec.actors:
        if a.library in graphs:
            continue
        lib = libraries[a.library]
        try:
            costs, _ = load_transitions(lib)
        except VideoSpritesError as err:
            raise VideoSpritesError(f"actor {a.name!r}: {err}") from None
        graphs[a.library] = TransitionGraph(costs)
    graph_list = [graphs.get(i) for i in range(len(libraries))]
    model = CostModel(spec, libraries, graph_list)
    # Leaders before followers: beam search finds them in that order, and the optimizer
    # settles each stage before the next one joins (see core.optimize.formation_stages).
    stages = formation_stages(model)
    order = np.concatenate(stages) if stages else None
    rng = np.random.default_rng(spec.seed)
    stats = {"method": method, "seed": spec.seed}
    if method == "beam":
        seqs, total, widths = beam_search_all(model, opt["beam_width"], spec.seed, opt["time_limit"],
                                              _stage(progress, 0.0, 1.0), cancel, order=order)
        elapsed = time.monotonic() - t0
        stats.update(total=total, widths=widths, elapsed_s=elapsed)
        return SolveResult(model, seqs, method, [(elapsed, 0, total)], stats)
    n_nearest = opt["n_nearest"]
    plain = {}
    used = sorted(graphs)
    for j, li in enumerate(used):
        g = graphs[li]
        alpha = step_cost_for(g.csr)
        ga = g.with_node_penalty(np.full(g.n, alpha))
        plain[li] = load_or_compute_paths(libraries[li], ga, n_nearest, _stage(progress, 0.2 * j / len(used),
                                                                                0.2 * (j + 1) / len(used)),
                                          cancel, seed=spec.seed, use_cache=use_cache,
                                          variant=f"step_cost={alpha:.9g}")
    t_paths = time.monotonic() - t0
    paths = ApproxPaths(model, plain, n_nearest, seed=spec.seed)
    # "both": optimize from each initializer (sharing the time) and keep the better. Beam
    # search suits paths, a random walk suits look-ahead goals it would walk past greedily.
    width = opt["init_width"]
    kinds = [("beam", width), ("random", None)] if opt["init"] == "both" else [(opt["init"], width)]
    widest = width * _WIDEN ** _MAX_WIDENINGS
    best = None
    runs = {}
    run_log = []
    hi = 0.2  # where the progress bar's last run ended
    fruitless = 0  # runs in a row that did not beat the best by _RESTART_GAIN
    j = 0
    while j < len(kinds):
        kind, w = kinds[j]
        t_init = time.monotonic() - t0
        if kind == "beam":
            init, _, _ = beam_search_all(model, w, spec.seed, None, None, cancel,
                                         patience=patience_for(spec.fps), order=order)
        else:
            init = [random_sequence(m, m.spec.length, rng) for m in model.models]
        remaining = None
        if opt["time_limit"] is not None:
            now = time.monotonic() - t0
            remaining = max(opt["time_limit"] - now, 0.0) / (len(kinds) - j)
            # Progress follows the clock, never backwards (a run may end before its share),
            # and keeps a tenth back: restarts may follow a run that ends early.
            lo = max(0.2 + 0.8 * min(now / opt["time_limit"], 1.0), hi)
            hi = lo + 0.9 * max(0.2 + 0.8 * min((now + remaining) / opt["time_limit"], 1.0) - lo, 0.0)
        else:
            # A share of what is left, keeping one back: runs may be added (wider starts).
            lo = hi
            hi = lo + (1.0 - lo) / (len(kinds) - j + 1)
        label = kind if w is None or w == width else f"beam{w}"
        report(progress, lo, f"run {j + 1}: optimizing from the {label} start")
        t_run = time.monotonic() - t0  # history times count from the solve's start, after this start's init
        res = optimize(model, paths, init, patience=opt["patience"], max_iterations=opt["max_iterations"],
                       time_limit=remaining, turn=opt["turn"], seed=spec.seed,
                       progress=_stage(progress, lo, hi), cancel=cancel,
                       on_improvement=_better_than(on_improvement, best.total if best else None), stages=stages,
                       stage_width=opt["follower_width"])
        res.history = [(t + t_run, i, c) for t, i, c in res.history]
        runs.setdefault(label, []).append(res.total)
        run_log.append({"init": label, "init_s": t_init, "start_s": t_run, "end_s": time.monotonic() - t0,
                        "total": res.total, "stopped": res.stopped, "iterations": res.iterations})
        if best is None or res.total < best.total:
            # A restart counts as fruitful only if it beats the best by a visible margin.
            fruitless = 0 if best is None or res.total < best.total * (1 - _RESTART_GAIN) else fruitless + 1
            best, best_kind = res, label
        else:
            fruitless += 1
        j += 1
        if j < len(kinds) or res.stopped != "patience" or (opt["max_iterations"] is not None):
            continue
        # Every run converged. A constraint still unmet (a path left unwalked, say: the
        # optimizer stands rather than walk off the path) gets a wider beam-search start,
        # up to two more, time limit or not; then, with time left, random restarts (hill
        # climbing on real libraries ends in local minima that a new start often avoids).
        tried = max((ww for k, ww in kinds if k == "beam"), default=0)
        left = None if opt["time_limit"] is None else opt["time_limit"] - (time.monotonic() - t0)
        if opt["init"] != "random" and tried and tried < widest and (left is None or left > _MIN_RESTART_S):
            for a, sq in enumerate(best.sequences):
                model.set_sequence(a, sq)
            if any(c["unmet"] for c in model.breakdown()):
                kinds.append(("beam", tried * _WIDEN))
                continue
        if left is not None and left > _MIN_RESTART_S and fruitless < _FRUITLESS_RESTARTS:
            kinds.append(("random", None))
    for a, s in enumerate(best.sequences):
        model.set_sequence(a, s)
    res = best
    stats.update(total=res.total, iterations=res.iterations, accepted=res.accepted, stopped=res.stopped,
                 optimize_s=res.elapsed, paths_s=t_paths, elapsed_s=time.monotonic() - t0,
                 n_nearest=n_nearest, init=best_kind, init_totals=runs, runs=run_log)
    report(progress, 1.0, "solved")
    return SolveResult(model, res.sequences, method, res.history, stats)


def solution_dict(result, library_paths=None):
    """The solution JSON object for a :class:`SolveResult`.

    Parameters
    ----------
    result : SolveResult
    library_paths : list of str, optional
        How to name each library in the file (default: its folder).
    """
    model = result.model
    actors = []
    for a, m in enumerate(model.models):
        b = model.world.batches[a]
        n = int(b.lengths[0])
        seq = b.seqs[0, :n]
        mirrored = np.asarray(m.library.mirrored)[seq]
        frames = []
        for t in range(n):
            frames.append({"frame": int(b.frames[0, t]), "sprite": int(seq[t]),
                           "position": [float(b.p[0, t, 0]), float(b.p[0, t, 1])],
                           "velocity": [float(b.v[0, t, 0]), float(b.v[0, t, 1])],
                           "mirrored": bool(mirrored[t])})
        lib = library_paths[m.spec.library] if library_paths else m.library.path
        actors.append({"name": m.spec.name, "library": lib, "library_index": m.spec.library,
                       "first_frame": int(b.frames[0, 0]), "length": n, "frames": frames})
    costs = model.breakdown()
    unmet = []
    for c in costs:
        if c["unmet"]:
            where = f"constraint {c['constraint']} ({c['type']})" if c["constraint"] is not None else c["type"]
            unmet.append(f"{where} of {', '.join(repr(x) for x in c['actors'][:4])}"
                         f"{' ...' if len(c['actors']) > 4 else ''}: {c['reason']}")
    total = float(sum(c["cost"] for c in costs))
    return {"format": SOLUTION_FORMAT, "version": SOLUTION_VERSION, "fps": model.spec.fps,
            "seed": model.spec.seed, "method": result.method, "total_cost": total,
            "actors": actors, "costs": _jsonable(costs), "unmet": unmet,
            "history": [[round(float(t), 4), int(i), float(c)] for t, i, c in result.history],
            "stats": _jsonable(result.stats)}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_solution(path, solution):
    """Write a solution dict as JSON, atomically."""
    atomic_write_json(path, solution)
