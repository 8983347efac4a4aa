"""Solving an animation spec end to end: the run plan (Sections 4.1 and 4.2).

:func:`solve_animation` loads the libraries' transitions and shortest paths,
initializes every actor (random walk or beam search), and runs the chosen
method; it can show its best-so-far state while it runs (``on_snapshot``) and
keep it when cancelled (``keep_best_on_cancel``). :func:`solution_from_result`
turns the result into the solution file's :class:`~core.io.solution_file.Solution`.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from ..costs.model import CostModel
from ..costs.smoothness import jump_stats
from ..errors import Cancelled, VideoSpritesError
from ..io.solution_file import ActorSolution, Solution, jsonable
from ..io.transition_store import load_transitions
from ..progress import report
from .beam import beam_search_all, patience_for
from .reach import path_term, reach_search
from .replacement import ApproxPaths, formation_stages, optimize, random_sequence
from .shortest_paths import TransitionGraph, load_or_compute_paths

__all__ = ["SolveResult", "snapshot", "solve_animation", "solution_from_result", "solution_dict", "step_cost_for"]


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


def _walk_unmet_paths(model, sequences, width, cancel, deadline, progress):
    """``sequences`` with each unwalked path walked by the reach search, or None if none was.

    The model is left holding ``sequences``. A search cut short by ``deadline``
    (seconds on the monotonic clock) walks nothing; a cancel is raised.
    """
    def stop():
        return (cancel is not None and cancel()) or (deadline is not None and time.monotonic() > deadline)

    out = [np.asarray(s).copy() for s in sequences]
    done = False
    for t in model.terms:
        if t.kind != "path" or path_term(model, t.actors[0]) is not t or not t.report(model.world)["unmet"]:
            continue
        a = t.actors[0]
        try:
            seq = reach_search(model, a, width=width, cancel=stop, progress=progress)
        except Cancelled:
            if cancel is not None and cancel():
                raise
            seq = None  # out of time: what is walked stands
        if seq is not None:
            out[a] = seq
            done = True
    for a, s in enumerate(sequences):
        model.set_sequence(a, s)
    return out if done else None


def _stage(progress, lo, hi):
    if progress is None:
        return None
    return lambda f, msg="": progress(lo + (hi - lo) * f, msg)


class _Snapshots:
    """Hands ``on_snapshot`` the best-so-far tracks, at most every ``interval`` seconds.

    An improvement records the model's batches (World.set replaces them, never
    changes them, so keeping the list is cheap and stays exact); they become
    tracks only when shown. One held back by the interval is shown by a later
    :meth:`tick` or replaced by a newer one; :meth:`final` shows the returned
    solution unless it was the last thing shown.
    """

    def __init__(self, model, on_snapshot, interval, clock=time.monotonic):
        self.model = model
        self.on_snapshot = on_snapshot
        self.interval = float(interval)
        self.clock = clock
        self.last = None  # clock of the last call
        self.pending = None  # (batches, total) not yet shown
        self.shown = None  # sprites of the last call, per actor

    def improved(self, total):
        self.pending = (list(self.model.world.batches), float(total))
        self.tick()

    def tick(self):
        if self.pending is None:
            return
        now = self.clock()
        if self.last is not None and now - self.last < self.interval:
            return
        batches, total = self.pending
        self.pending = None
        self._show(batches, total, now)

    def final(self, total):
        """Show the model's current sequences (the result) unless they were the last shown."""
        batches = list(self.model.world.batches)
        same = self.shown is not None and all(
            np.array_equal(s, b.seqs[0, :int(b.lengths[0])]) for s, b in zip(self.shown, batches))
        self.pending = None
        if not same:
            self._show(batches, float(total), self.clock())

    def _show(self, batches, total, now):
        tracks = _tracks(self.model, batches)
        self.last = now
        self.shown = [t.sprites for t in tracks]
        self.on_snapshot(tracks, total)


def _watch(on_improvement, snaps, bound):
    """The ``on_improvement`` for one run: the caller's and the snapshots', for changes that beat ``bound``."""
    if on_improvement is None and snaps is None:
        return None

    def improved(a, seq, total):
        if bound is not None and not total < bound:
            return
        if on_improvement is not None:
            on_improvement(a, seq, total)
        if snaps is not None:
            snaps.improved(total)
    return improved


def _ticking(progress, snaps):
    """``progress`` that also shows a held-back snapshot once its interval has passed."""
    if snaps is None:
        return progress

    def tick(f, msg=""):
        snaps.tick()
        if progress is not None:
            progress(f, msg)
    return tick


def solve_animation(spec, libraries, method=None, time_limit=None, progress=None, cancel=None, use_cache=True,
                    on_improvement=None, on_snapshot=None, snapshot_interval=0.25, keep_best_on_cancel=False):
    """Optimize every actor's sprite sequence for ``spec``.

    Parameters
    ----------
    spec : core.spec.parse.AnimationSpec
    libraries : list of core.io.library.Library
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
        ``on_improvement(actor, sequence, total)``, passed to
        :func:`core.search.replacement.optimize`; after the first run only for changes
        that beat the best run so far.
    on_snapshot : callable, optional
        ``on_snapshot(tracks, total)`` with ``tracks`` a list of
        :class:`ActorSolution` (every actor, as :func:`solution_dict` would
        write them) and the total cost, for live previews. Called from the
        thread that solves, after improvements that beat the best run so far,
        at most every ``snapshot_interval`` seconds, and once more before
        returning with the returned solution unless that was the last shown
        (so the last improvement is never lost).
    snapshot_interval : float
        Seconds between ``on_snapshot`` calls, at least.
    keep_best_on_cancel : bool
        When ``cancel`` stops the optimization, return the best solution so
        far (the best finished run, or the interrupted run's state if better)
        with ``stats["stopped"] == "cancelled"`` instead of raising. A cancel
        before any sequence exists (shortest paths, the first start, the
        ``"beam"`` method) still raises :class:`~core.errors.Cancelled`.

    Returns
    -------
    SolveResult
    """
    opt = dict(spec.optimizer)
    method = method or opt["method"]
    if method not in ("replace", "beam"):
        raise VideoSpritesError(f"unknown method {method!r}; use 'replace' or 'beam'")
    if isinstance(snapshot_interval, bool) or not isinstance(snapshot_interval, (int, float)) \
            or not snapshot_interval >= 0:
        raise VideoSpritesError(f"snapshot_interval must be a non-negative number of seconds, "
                                f"got {snapshot_interval!r}")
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
            raise VideoSpritesError(f"actor {a.name!r}: {err}", path=err.path, actor=a.name) from None
        graphs[a.library] = TransitionGraph(costs)
    graph_list = [graphs.get(i) for i in range(len(libraries))]
    model = CostModel(spec, libraries, graph_list)
    snaps = None if on_snapshot is None else _Snapshots(model, on_snapshot, snapshot_interval)
    # Leaders before followers: beam search finds them in that order, and the optimizer
    # settles each stage before the next one joins (see core.search.replacement.formation_stages).
    stages = formation_stages(model)
    order = np.concatenate(stages) if stages else None
    rng = np.random.default_rng(spec.seed)
    stats = {"method": method, "seed": spec.seed}
    if method == "beam":
        seqs, total, widths = beam_search_all(model, opt["beam_width"], spec.seed, opt["time_limit"],
                                              _stage(progress, 0.0, 1.0), cancel, order=order)
        elapsed = time.monotonic() - t0
        stats.update(total=total, widths=widths, elapsed_s=elapsed)
        if snaps is not None:
            snaps.final(total)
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
    best_kind = None
    runs = {}
    run_log = []
    hi = 0.2  # where the progress bar's last run ended
    fruitless = 0  # runs in a row that did not beat the best by _RESTART_GAIN
    stopped = None
    walked = None  # the start the reach search made from the best so far
    reach_tried = False
    j = 0
    try:
        while j < len(kinds):
            kind, w = kinds[j]
            t_init = time.monotonic() - t0
            if kind in ("beam", "reach"):
                init, _, _ = beam_search_all(model, w, spec.seed, None, None, cancel,
                                             patience=patience_for(spec.fps), order=order)
                if kind == "reach":
                    # The beam's sequences stand for the actors the reach search cannot walk.
                    for a in range(model.n_actors):
                        # The bar holds still (a run's progress never goes back); the message counts.
                        seq = reach_search(model, a, width=opt["reach_width"], cancel=cancel,
                                           progress=_stage(progress, hi, hi))
                        if seq is not None:
                            init[a] = seq
                            model.set_sequence(a, seq)
            elif kind == "walked":
                init = walked  # the best so far, its unmet paths walked by the reach search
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
            label = "reach" if kind == "walked" else kind if w is None or w == width or kind == "reach" \
                else f"beam{w}"
            report(progress, lo, f"run {j + 1}: optimizing from the {label} start")
            t_run = time.monotonic() - t0  # history times count from the solve's start, after this start's init
            try:
                res = optimize(model, paths, init, patience=opt["patience"], max_iterations=opt["max_iterations"],
                               time_limit=remaining, turn=opt["turn"], seed=spec.seed,
                               progress=_ticking(_stage(progress, lo, hi), snaps), cancel=cancel,
                               on_improvement=_watch(on_improvement, snaps, best.total if best else None),
                               stages=stages, stage_width=opt["follower_width"])
            except Cancelled as err:
                res = getattr(err, "partial", None)
                if not keep_best_on_cancel or res is None:
                    raise
                # The interrupted run competes with the finished ones, as if it had stopped.
                stopped = "cancelled"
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
            if stopped is not None:
                break
            if j < len(kinds) or res.stopped != "patience" or (opt["max_iterations"] is not None):
                continue
            # Every run converged. A path still unwalked gets, once, a start from the best so
            # far with that actor's path walked by the reach search (slow footage whose walks
            # stall partway); a constraint still unmet then gets a wider beam-search start, up
            # to two more, time limit or not; then, with time left, random restarts (hill
            # climbing on real libraries ends in local minima that a new start often avoids).
            tried = max((ww for k, ww in kinds if k == "beam"), default=0)
            left = None if opt["time_limit"] is None else opt["time_limit"] - (time.monotonic() - t0)
            if opt["init"] != "random" and (left is None or left > _MIN_RESTART_S):
                for a, sq in enumerate(best.sequences):
                    model.set_sequence(a, sq)
                if not reach_tried and not any(k == "reach" for k, _ in kinds):
                    reach_tried = True  # once: a search that found no walk would find none again
                    deadline = None if left is None else time.monotonic() + left
                    walked = _walk_unmet_paths(model, best.sequences, opt["reach_width"], cancel, deadline,
                                               _stage(progress, hi, hi))
                    if walked is not None:
                        kinds.append(("walked", None))
                        continue
                if tried and tried < widest and any(c["unmet"] for c in model.breakdown()):
                    kinds.append(("beam", tried * _WIDEN))
                    continue
            if left is not None and left > _MIN_RESTART_S and fruitless < _FRUITLESS_RESTARTS:
                kinds.append(("random", None))
    except Cancelled:
        # Cancelled while a later run's start was searched: the finished runs stand.
        if not keep_best_on_cancel or best is None:
            raise
        stopped = "cancelled"
    for a, s in enumerate(best.sequences):
        model.set_sequence(a, s)
    res = best
    stats.update(total=res.total, iterations=res.iterations, accepted=res.accepted,
                 stopped=stopped or res.stopped, optimize_s=res.elapsed, paths_s=t_paths,
                 elapsed_s=time.monotonic() - t0, n_nearest=n_nearest, init=best_kind, init_totals=runs,
                 runs=run_log)
    if snaps is not None:
        snaps.final(res.total)
    report(progress, 1.0, "cancelled: kept the best so far" if stopped else "solved")
    return SolveResult(model, res.sequences, method, res.history, stats)


# --------------------------------------------------------------------------- the solve as a solution


def _tracks(model, batches, library_paths=None):
    tracks = []
    for m, b in zip(model.models, batches):
        n = int(b.lengths[0])
        seq = np.array(b.seqs[0, :n], np.int64)
        lib = library_paths[m.spec.library] if library_paths else m.library.path
        tracks.append(ActorSolution(m.spec.name, lib, int(m.spec.library), np.array(b.frames[0, :n], np.int64), seq,
                                    np.array(b.p[0, :n], np.float64), np.array(b.v[0, :n], np.float64),
                                    np.asarray(m.library.mirrored)[seq].astype(bool), jump_stats(m, seq)))
    return tracks


def snapshot(model, library_paths=None):
    """The model's current sequences as tracks, exactly as the solution would hold them.

    Parameters
    ----------
    model : core.costs.model.CostModel
        Every actor must have a sequence.
    library_paths : list of str, optional
        How to name each library (default: its folder).

    Returns
    -------
    list of ActorSolution
        Fresh arrays, safe to hand to another thread.
    """
    if any(b is None for b in model.world.batches):
        missing = [m.spec.name for m, b in zip(model.models, model.world.batches) if b is None]
        raise VideoSpritesError(f"actor {missing[0]!r} has no sequence yet", actor=missing[0])
    return _tracks(model, model.world.batches, library_paths)


def _unmet(costs):
    unmet = []
    for c in costs:
        if c["unmet"]:
            where = f"constraint {c['constraint']} ({c['type']})" if c["constraint"] is not None else c["type"]
            unmet.append(f"{where} of {', '.join(repr(x) for x in c['actors'][:4])}"
                         f"{' ...' if len(c['actors']) > 4 else ''}: {c['reason']}")
    return unmet


def solution_from_result(result, library_paths=None):
    """The :class:`~core.io.solution_file.Solution` of a :class:`SolveResult`.

    The result's model must hold the result's sequences.

    Parameters
    ----------
    result : SolveResult
    library_paths : list of str, optional
        How to name each library in the file (default: its folder).
    """
    model = result.model
    costs = model.breakdown()
    return Solution(fps=model.spec.fps, seed=model.spec.seed, method=result.method,
                    total_cost=float(sum(c["cost"] for c in costs)),
                    actors=snapshot(model, library_paths), costs=jsonable(costs), unmet=_unmet(costs),
                    history=[[round(float(t), 4), int(i), float(c)] for t, i, c in result.history],
                    stats=jsonable(result.stats))


def solution_dict(result, library_paths=None):
    """The solution JSON object for a :class:`SolveResult`: ``Solution.from_result(...).to_dict()``.

    Parameters
    ----------
    result : SolveResult
    library_paths : list of str, optional
        How to name each library in the file (default: its folder).
    """
    return solution_from_result(result, library_paths).to_dict()
