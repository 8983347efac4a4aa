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

from ..costs.levers import lever
from ..costs.model import CostModel
from ..costs.smoothness import jump_stats
from ..errors import Cancelled, VideoSpritesError
from ..io.solution_file import ActorSolution, Solution, jsonable
from ..io.transition_store import load_transitions
from ..progress import report
from .beam import beam_search_all, patience_for
from .moves import ApproxPaths, random_sequence
from .reach import path_term, reach_search
from .replacement import formation_stages, optimize
from .shortest_paths import TransitionGraph, load_or_compute_paths

__all__ = ["SolveResult", "snapshot", "solve_animation", "solution_from_result", "solution_dict", "step_cost_for",
           "start_for"]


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


def _walk_paths(model, sequences, width, cancel, progress, deadline=None, unmet_only=False):
    """``sequences`` with each actor's path walked by the reach search, or None if none was walked.

    One path for both starts that walk: the explicit ``"reach"`` start (every
    path the search can walk) and the walk of paths left unmet when every run
    has converged (``unmet_only``). Actors are walked in turn, each seeing the
    walks before it; the model is left holding what is returned (or
    ``sequences`` when nothing was walked). A search cut short by ``deadline``
    (seconds on the monotonic clock) walks nothing; a cancel is raised.
    """
    def stop():
        return (cancel is not None and cancel()) or (deadline is not None and time.monotonic() > deadline)

    out = [np.asarray(s).copy() for s in sequences]
    walked = False
    for a in range(model.n_actors):
        t = path_term(model, a)
        if t is None or (unmet_only and not t.report(model.world).unmet):
            continue
        try:
            # The bar holds still (a run's progress never goes back); the message counts.
            seq = reach_search(model, a, width=width, cancel=stop, progress=progress)
        except Cancelled:
            if cancel is not None and cancel():
                raise
            seq = None  # out of time: what is walked stands
        if seq is not None:
            out[a] = seq
            model.set_sequence(a, seq)
            walked = True
    return out if walked else None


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

    def __init__(self, model, on_snapshot, interval, clock=None):
        self.model = model
        self.on_snapshot = on_snapshot
        self.interval = float(interval)
        # read at each call (not bound here), so a test's stand-in for the module's clock is seen
        self.clock = clock or (lambda: time.monotonic())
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
    spec : core.spec.types.AnimationSpec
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
    graphs = _graphs(spec, libraries)
    model = CostModel(spec, libraries, [graphs.get(i) for i in range(len(libraries))])
    snaps = None if on_snapshot is None else _Snapshots(model, on_snapshot, snapshot_interval)
    # Leaders before followers: beam search finds them in that order, and the optimizer
    # settles each stage before the next one joins (see core.search.replacement.formation_stages).
    stages = formation_stages(model)
    order = np.concatenate(stages) if stages else None
    stats = {"method": method, "seed": spec.seed}
    if method == "beam":
        seqs, total, widths = beam_search_all(model, opt["beam_width"], spec.seed, opt["time_limit"],
                                              _stage(progress, 0.0, 1.0), cancel, order=order)
        elapsed = time.monotonic() - t0
        stats.update(total=total, widths=widths, elapsed_s=elapsed)
        if snaps is not None:
            snaps.final(total)
        return SolveResult(model, seqs, method, [(elapsed, 0, total)], stats)
    paths = _approx_paths(model, graphs, libraries, opt["n_nearest"], progress, cancel, use_cache)
    t_paths = time.monotonic() - t0
    plan = _RunPlan(model, paths, opt, stages, order, t0, progress, cancel, on_improvement, snaps,
                    keep_best_on_cancel)
    best = plan.run()
    for a, s in enumerate(best.sequences):
        model.set_sequence(a, s)
    stats.update(total=best.total, iterations=best.iterations, accepted=best.accepted,
                 stopped=plan.stopped or best.stopped, optimize_s=best.elapsed, paths_s=t_paths,
                 elapsed_s=time.monotonic() - t0, n_nearest=opt["n_nearest"], init=plan.best_kind, start=plan.init,
                 init_totals=plan.runs, runs=plan.run_log, formation=list(getattr(best, "formation", [])))
    if snaps is not None:
        snaps.final(best.total)
    report(progress, 1.0, "cancelled: kept the best so far" if plan.stopped else "solved")
    return SolveResult(model, best.sequences, method, best.history, stats)


def _graphs(spec, libraries):
    """Library index -> TransitionGraph, for the libraries the actors use."""
    graphs = {}
    for a in spec.actors:
        if a.library in graphs:
            continue
        try:
            costs, _ = load_transitions(libraries[a.library])
        except VideoSpritesError as err:
            raise VideoSpritesError(f"actor {a.name!r}: {err}", path=err.path, actor=a.name) from None
        graphs[a.library] = TransitionGraph(costs)
    return graphs


def _approx_paths(model, graphs, libraries, n_nearest, progress, cancel, use_cache):
    """The ``F``, ``B`` and ``S*`` of every library used (eq. 5's ``C^``), on the first fifth of the bar."""
    seed = model.spec.seed
    plain = {}
    used = sorted(graphs)
    for j, li in enumerate(used):
        g = graphs[li]
        alpha = step_cost_for(g.csr)
        ga = g.with_node_penalty(np.full(g.n, alpha))
        plain[li] = load_or_compute_paths(libraries[li], ga, n_nearest,
                                          _stage(progress, 0.2 * j / len(used), 0.2 * (j + 1) / len(used)),
                                          cancel, seed=seed, use_cache=use_cache, variant=f"step_cost={alpha:.9g}")
    return ApproxPaths(model, plain, n_nearest, seed=seed)


def start_for(model, init, time_limit=None, max_iterations=None):
    """The start ``init`` names for ``model``'s actors: ``"auto"`` made ``"reach"`` or ``"both"``.

    ``"auto"`` is the reach start under a time limit or a number of tries
    when some actor has a path the reach search can walk (:func:`core.search.reach.path_term`),
    else ``"both"``. A beam start stalls partway along a path that the
    footage follows only by joining short runs (slow or top-down footage).
    A solve left to converge then walks the paths still unmet from its best
    so far (see :class:`_RunPlan`), which costs less than a reach start up
    front (a reach search of a mouse's circle takes minutes); under a budget
    no run may converge, so that walk never comes, and the reach start
    walks each path first (the actors without one start from the beam
    search, as in ``"beam"``). The default's reach search then gets half of
    the limit; one that walks nothing by then leaves the beam start, and the
    solve goes on as ``"both"`` (a random start follows). Other values are
    returned as they are.

    Parameters
    ----------
    model : core.costs.model.CostModel
    init : str
        One of :data:`core.spec.types.INIT_CHOICES`.
    time_limit : float or None
        The solve's time limit, seconds.
    max_iterations : int or None
        The solve's tries in all.

    Returns
    -------
    str
    """
    if init != "auto":
        return init
    if time_limit is None and max_iterations is None:
        return "both"
    return "reach" if any(path_term(model, a) is not None for a in range(model.n_actors)) else "both"


class _RunPlan:
    """The runs of one solve: optimize from each start in turn, then from more while they pay.

    The start is the spec's ``"init"``, with ``"auto"`` resolved by
    :func:`start_for`. ``"both"`` optimizes from each initializer (sharing the time) and keeps the
    better: beam search suits paths, a random walk suits look-ahead goals it
    would walk past greedily. When every run has converged, a path still
    unwalked gets, once, a start from the best so far with that path walked
    by the reach search (slow footage whose walks stall partway); a
    constraint still unmet then gets a wider beam-search start, up to two
    more, time limit or not; then, with time left, random restarts (hill
    climbing on real libraries ends in local minima that a new start often
    avoids).
    """

    def __init__(self, model, paths, opt, stages, order, t0, progress, cancel, on_improvement, snaps,
                 keep_best_on_cancel):
        self.model, self.paths, self.opt, self.stages, self.order, self.t0 = model, paths, opt, stages, order, t0
        self.progress, self.cancel, self.on_improvement, self.snaps = progress, cancel, on_improvement, snaps
        self.keep_best_on_cancel = keep_best_on_cancel
        self.rng = np.random.default_rng(model.spec.seed)
        self.width = opt["init_width"]
        self.init = start_for(model, opt["init"], opt["time_limit"], opt["max_iterations"])
        self.auto = opt["init"] == "auto"
        self.reach_walked = False  # whether the reach start walked some path
        self.kinds = [("beam", self.width), ("random", None)] if self.init == "both" else [(self.init, self.width)]
        self.widest = self.width * _WIDEN ** _MAX_WIDENINGS
        self.best = self.best_kind = None
        self.runs, self.run_log = {}, []
        self.hi = 0.2  # where the progress bar's last run ended
        self.fruitless = 0  # runs in a row that did not beat the best by _RESTART_GAIN
        self.stopped = None
        self.walked = None  # the start the reach search made from the best so far
        self.reach_tried = False

    def run(self):
        """Every planned run; returns the best :class:`~core.search.replacement.OptimizeResult`."""
        j = 0
        try:
            while j < len(self.kinds):
                res = self._run(j)
                j += 1
                if self.stopped is not None:
                    break
                if j < len(self.kinds) or res.stopped != "patience" or self.opt["max_iterations"] is not None:
                    continue
                self._plan_more()
        except Cancelled:
            # Cancelled while a later run's start was searched: the finished runs stand.
            if not self.keep_best_on_cancel or self.best is None:
                raise
            self.stopped = "cancelled"
        return self.best

    def _start(self, kind, w):
        model, spec = self.model, self.model.spec
        if kind in ("beam", "reach"):
            init, _, _ = beam_search_all(model, w, spec.seed, None, None, self.cancel,
                                         patience=patience_for(spec.fps), order=self.order)
            if kind == "reach":
                # The default start keeps at least half a time limit for optimizing: a reach
                # search not done by then walks nothing, and the beam's start stands.
                limit = self.opt["time_limit"]
                deadline = self.t0 + 0.5 * limit if self.auto and limit is not None else None
                # The beam's sequences stand for the actors the reach search cannot walk.
                walked = _walk_paths(model, init, self.opt["reach_width"], self.cancel,
                                     _stage(self.progress, self.hi, self.hi), deadline)
                self.reach_walked = walked is not None
                init = walked if walked is not None else init
            return init
        if kind == "walked":
            return self.walked  # the best so far, its unmet paths walked by the reach search
        return [random_sequence(m, m.spec.length, self.rng) for m in model.models]

    def _shares(self, j):
        """``(remaining seconds, lo, hi)`` of run ``j``: its share of the time and of the bar."""
        opt, limit = self.opt, self.opt["time_limit"]
        left_runs = len(self.kinds) - j
        if limit is None:
            # A share of what is left, keeping one back: runs may be added (wider starts).
            lo = self.hi
            return None, lo, lo + (1.0 - lo) / (left_runs + 1)
        now = time.monotonic() - self.t0
        remaining = max(opt["time_limit"] - now, 0.0) / left_runs
        # Progress follows the clock, never backwards (a run may end before its share),
        # and keeps a tenth back: restarts may follow a run that ends early.
        lo = max(0.2 + 0.8 * min(now / limit, 1.0), self.hi)
        return remaining, lo, lo + 0.9 * max(0.2 + 0.8 * min((now + remaining) / limit, 1.0) - lo, 0.0)

    def _run(self, j):
        """Optimize from the start ``self.kinds[j]``; the run is recorded and returned."""
        opt, model, progress = self.opt, self.model, self.progress
        kind, w = self.kinds[j]
        t_init = time.monotonic() - self.t0
        init = self._start(kind, w)
        if kind == "reach" and not self.reach_walked:
            kind = "beam"  # nothing walked: it is the beam start
            if self.auto and j == 0:
                self.kinds.append(("random", None))  # and the default goes on as "both" would
        remaining, lo, self.hi = self._shares(j)
        label = "reach" if kind == "walked" else kind if w is None or w == self.width or kind == "reach" \
            else f"beam{w}"
        report(progress, lo, f"run {j + 1}: optimizing from the {label} start")
        t_run = time.monotonic() - self.t0  # history times count from the solve's start, after this start's init
        best = self.best
        try:
            res = optimize(model, self.paths, init, patience=opt["patience"], max_iterations=opt["max_iterations"],
                           time_limit=remaining, turn=opt["turn"], seed=model.spec.seed,
                           progress=_ticking(_stage(progress, lo, self.hi), self.snaps), cancel=self.cancel,
                           on_improvement=_watch(self.on_improvement, self.snaps, best.total if best else None),
                           stages=self.stages, stage_width=opt["follower_width"])
        except Cancelled as err:
            res = getattr(err, "partial", None)
            if not self.keep_best_on_cancel or res is None:
                raise
            # The interrupted run competes with the finished ones, as if it had stopped.
            self.stopped = "cancelled"
        res.history = [(t + t_run, i, c) for t, i, c in res.history]
        self.runs.setdefault(label, []).append(res.total)
        self.run_log.append({"init": label, "init_s": t_init, "start_s": t_run, "end_s": time.monotonic() - self.t0,
                             "total": res.total, "stopped": res.stopped, "iterations": res.iterations})
        if best is None or res.total < best.total:
            # A restart counts as fruitful only if it beats the best by a visible margin.
            self.fruitless = 0 if best is None or res.total < best.total * (1 - _RESTART_GAIN) else self.fruitless + 1
            self.best, self.best_kind = res, label
        else:
            self.fruitless += 1
        return res

    def _plan_more(self):
        """Every run converged: plan one more start, or none (see the class docstring)."""
        opt, model = self.opt, self.model
        # A reach start began with a beam search of its width: an unmet spec widens it the same way.
        tried = max((ww for k, ww in self.kinds if k in ("beam", "reach")), default=0)
        left = None if opt["time_limit"] is None else opt["time_limit"] - (time.monotonic() - self.t0)
        if self.init != "random" and (left is None or left > _MIN_RESTART_S):
            for a, sq in enumerate(self.best.sequences):
                model.set_sequence(a, sq)
            if not self.reach_tried and not any(k == "reach" for k, _ in self.kinds):
                self.reach_tried = True  # once: a search that found no walk would find none again
                deadline = None if left is None else time.monotonic() + left
                self.walked = _walk_paths(model, self.best.sequences, opt["reach_width"], self.cancel,
                                          _stage(self.progress, self.hi, self.hi), deadline, unmet_only=True)
                if self.walked is not None:
                    self.kinds.append(("walked", None))
                    return
            if tried and tried < self.widest and any(c["unmet"] for c in model.breakdown()):
                self.kinds.append(("beam", tried * _WIDEN))
                return
        if left is not None and left > _MIN_RESTART_S and self.fruitless < _FRUITLESS_RESTARTS:
            self.kinds.append(("random", None))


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


def _budget_note(stopped):
    """What an unmet constraint's reason adds when the solve ended before it converged, or ''."""
    if stopped == "time":
        return f"the solve stopped at its time limit before it converged: {lever('time_limit')} may meet it"
    if stopped == "iterations":
        return f"the solve stopped after its tries before it converged: {lever('max_iterations')} may meet it"
    if stopped == "cancelled":
        return "the solve was stopped early: a solve left to run until it converges may meet it"
    return ""


def _unmet(costs, note=""):
    unmet = []
    for c in costs:
        if c["unmet"]:
            where = f"constraint {c['constraint']} ({c['type']})" if c["constraint"] is not None else c["type"]
            why = "; ".join(r for r in (c["reason"], note) if r)
            unmet.append(f"{where} of {', '.join(repr(x) for x in c['actors'][:4])}"
                         f"{' ...' if len(c['actors']) > 4 else ''}: {why}")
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
    # The rows stay the model's breakdown; the unmet lines also say when the solve stopped short.
    note = _budget_note((result.stats or {}).get("stopped"))
    return Solution(fps=model.spec.fps, seed=model.spec.seed, method=result.method,
                    total_cost=float(sum(c["cost"] for c in costs)),
                    actors=snapshot(model, library_paths), costs=jsonable(costs), unmet=_unmet(costs, note),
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
