"""A synthetic *motion library* for optimizer tests and benchmarks.

The optimizer never looks at pixels, so sprites are 4 x 4 blanks; what matters
is motion. Runs of a walking creature drift and turn, stop, walk and run, with
a gait phase; the library is mirrored. A few long stops are tagged
``"standing"`` (rare, like the paper's hamster standing up). Transitions follow
eq. 1 on a feature distance of (gait phase, heading, speed), found with
:class:`scipy.spatial.cKDTree`; natural successors cost zero.
"""


import cv2
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from core.io.library import load_library
from core.io.library_writer import LibraryWriter
from core.io.transition_store import save_transitions

__all__ = ["make_tiny_library", "make_motion_library", "WALK_SPEED", "RUN_SPEED", "circle", "scene_a", "scene_b", "scene_c", "scene_d",
           "scene_e", "scene_f", "solve_scene"]

WALK_SPEED = 0.3   # m/s
RUN_SPEED = 0.75   # m/s
_RASTER = {"width": 4, "height": 4, "metres_per_pixel": 0.02, "ground_row": 3}


def make_tiny_library(path, extra_transitions, tags=None):
    """A 25-sprite library of three runs, for costs worked out by hand.

    Run 0: 10 sprites going +x at 1 cm/frame; run 1: 10 going +y at 2 cm/frame;
    run 2: 5 standing. Transitions: every natural successor at cost 0, plus
    ``extra_transitions`` ``(i, j, cost)``.
    """
    raster = {"width": 4, "height": 4, "metres_per_pixel": 0.02, "ground_row": 3}
    blank, shadow = np.zeros((4, 4, 4), np.uint8), np.zeros((4, 4), np.uint8)
    grounds = [(0.01 * k, 0.0) for k in range(10)] + [(0.0, 0.02 * k) for k in range(10)] + [(0.0, 0.0)] * 5
    with LibraryWriter(path, raster, 30.0, {"path": "tiny"}, {}) as w:
        for i, g in enumerate(grounds):
            w.add(blank, shadow, g, (0.05, 0.05), i + 100 * (i // 10), new_run=i in (10, 20))
        w.finish(mirror=False, tags=tags)
    lib = load_library(path)
    rows, cols, vals = [], [], []
    for i in range(25):
        if lib.successor[i] >= 0:
            rows.append(i), cols.append(int(lib.successor[i])), vals.append(0.0)
    for i, j, c in extra_transitions:
        rows.append(i), cols.append(j), vals.append(c)
    save_transitions(path, sp.csr_matrix((vals, (rows, cols)), shape=(25, 25)), {"test": True})
    return load_library(path)


def _run_motion(rng, n, fps, stand_tagged):
    """Heading, speed and gait phase of one run of ``n`` frames."""
    # Piecewise speed targets: walks, runs, short stops; a tagged run holds a long stand.
    speed_t = np.empty(n)
    standing = np.zeros(n, bool)
    t = 0
    while t < n:
        mode = rng.choice(3, p=[0.6, 0.3, 0.1])
        dur = int(rng.integers(int(0.7 * fps), int(2.5 * fps)))
        target = (WALK_SPEED * rng.uniform(0.6, 1.3), RUN_SPEED * rng.uniform(0.8, 1.2), 0.0)[mode]
        speed_t[t:t + dur] = target
        t += dur
    if stand_tagged:
        a = int(rng.integers(int(0.5 * fps), max(int(0.5 * fps) + 1, n - int(3.5 * fps))))
        b = min(n, a + int(rng.uniform(2.2, 3.0) * fps))
        speed_t[a:b] = 0.0
        standing[a + int(0.3 * fps):b] = True
    # First-order lag towards the targets: creatures speed up and slow down smoothly.
    speed = np.empty(n)
    s = speed_t[0]
    for i in range(n):
        s += (speed_t[i] - s) * 0.15
        speed[i] = s
    speed[standing] = 0.0
    # Turn rate: a random walk with occasional sustained turns; no turning while still.
    omega = np.cumsum(rng.normal(0, 0.25, n)) * 0.3
    turns = rng.uniform(-1.4, 1.4, size=n // int(fps) + 1).repeat(int(fps))[:n]
    omega = np.clip(omega + turns, -2.0, 2.0) * np.minimum(speed / WALK_SPEED, 1.0)
    heading = rng.uniform(-np.pi, np.pi) + np.cumsum(omega) / fps
    freq = np.where(speed > 0.02, 1.5 + 3.0 * speed, 0.0)
    phase = rng.uniform(0, 2 * np.pi) + np.cumsum(2 * np.pi * freq / fps)
    return heading, speed, phase, standing


def _features(heading, speed, phase):
    # Scales: a gait-phase gap of 0.5 rad, a heading gap of 0.15 rad or a speed gap
    # of 0.1 m/s each make a distance of 1, the largest acceptable.
    return np.column_stack([2.0 * np.cos(phase), 2.0 * np.sin(phase),
                            6.7 * np.cos(heading), 6.7 * np.sin(heading), 10.0 * speed])


def _transition_costs(feat, succ, radius=1.0, base=0.05, per_sprite=24):
    """Eq. 1, ``C(i -> j) = D(i+1, j) + D(i, j-1) + base``, on feature distances.

    At most ``per_sprite`` transitions (the cheapest) leave each sprite, as a
    classifier threshold would keep the graph sparse.
    """
    m = len(feat)
    tree = cKDTree(feat)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    a = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(m)])
    b = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(m)])
    d = np.linalg.norm(feat[a] - feat[b], axis=1)
    key = a.astype(np.int64) * m + b
    order = np.argsort(key)
    key, d = key[order], d[order]
    pred = np.full(m, -1, np.int64)
    has = succ >= 0
    pred[succ[has]] = np.nonzero(has)[0]
    # (x, j) with x = i + 1: i = pred(x) and j - 1 = pred(j) must exist.
    x, j = key // m, key % m
    ok = (pred[x] >= 0) & (pred[j] >= 0)
    i, j, d1 = pred[x[ok]], j[ok], d[ok]
    k2 = i * m + pred[j]
    pos = np.minimum(np.searchsorted(key, k2), len(key) - 1)
    hit = key[pos] == k2
    i, j, c = i[hit], j[hit], d1[hit] + d[pos[hit]] + base
    keep = (j != i) & (j != succ[i])
    i, j, c = i[keep], j[keep], c[keep]
    order = np.lexsort((j, c, i))
    i, j, c = i[order], j[order], c[order]
    counts = np.bincount(i, minlength=m)
    rank = np.arange(len(i)) - np.repeat(np.cumsum(counts) - counts, counts)
    keep = rank < per_sprite
    i, j, c = i[keep], j[keep], c[keep]
    nat = np.nonzero(has)[0]
    rows = np.concatenate([i, nat])
    cols = np.concatenate([j, succ[nat]])
    vals = np.concatenate([c, np.zeros(len(nat))])
    return sp.csr_matrix((vals.astype(np.float32), (rows, cols)), shape=(m, m))


def make_motion_library(dest, n_sprites=3000, fps=30.0, seed=0, tagged_runs=0.08, overwrite=True,
                        transitions=True):
    """Write a synthetic motion library with transitions, and return it loaded.

    Parameters
    ----------
    dest : str
        Library directory.
    n_sprites : int
        Sprites after mirroring (half are recorded, half mirrored).
    fps : float
        Frame rate.
    seed : int
        Seed.
    tagged_runs : float
        Fraction of runs holding a long, ``"standing"``-tagged stop.
    overwrite : bool
        Replace an existing library.
    transitions : bool
        Also find and save transitions.

    Returns
    -------
    core.io.library.Library
    """
    rng = np.random.default_rng(seed)
    n0 = n_sprites // 2
    headings, speeds, phases, tags = [], [], [], []
    lengths = []
    total = 0
    every = max(int(round(1.0 / tagged_runs)), 1) if tagged_runs > 0 else 0
    while total < n0:
        tagged = every > 0 and len(lengths) % every == 1
        lo, hi = (int(4.5 * fps), int(6 * fps)) if tagged else (int(2 * fps), int(6 * fps))
        n = int(min(rng.integers(lo, hi), n0 - total))
        n = max(n, min(2, n0 - total))
        h, s, p, st = _run_motion(rng, n, fps, tagged and n > 4 * fps)
        headings.append(h)
        speeds.append(s)
        phases.append(p)
        tags.append(np.nonzero(st)[0] + total)
        lengths.append(n)
        total += n
    heading = np.concatenate(headings)
    speed = np.concatenate(speeds)
    phase = np.concatenate(phases)
    with LibraryWriter(dest, _RASTER, fps, {"path": "synthetic", "sha256": ""},
                       {"generator": "tests/core/motion_library.py", "seed": int(seed)},
                       overwrite=overwrite) as w:
        blank = np.zeros((4, 4, 4), np.uint8)
        shadow = np.zeros((4, 4), np.uint8)
        frame = 0
        idx = 0
        for n in lengths:
            g = rng.uniform(-2.5, 2.5, 2)
            for k in range(n):
                w.add(blank, shadow, g, (0.05, 0.05), frame, new_run=(k == 0))
                step = speed[idx] / fps
                g = g + step * np.array([np.cos(heading[idx]), np.sin(heading[idx])])
                frame += 1
                idx += 1
            frame += 10
        w.finish(mirror=True, camera_right=(1.0, 0.0), tags={"standing": np.concatenate(tags).tolist()})
    lib = load_library(dest)
    if transitions:
        # Mirroring across the image horizontal flips the heading's x component.
        feat = _features(np.concatenate([heading, np.pi - heading]), np.concatenate([speed, speed]),
                         np.concatenate([phase, phase]))
        # A smaller library gets a wider radius, so that each sprite still has about
        # as many transitions as in a 30,000-sprite one.
        radius = float(min(2.0, (30000.0 / max(n_sprites, 1)) ** (1.0 / 3.0)))
        costs = _transition_costs(feat, lib.successor.astype(np.int64), radius=radius)
        save_transitions(dest, costs, {"generator": "synthetic motion library", "radius": radius})
    return lib


# --------------------------------------------------------------------------- scenes after Figure 7


def circle(radius, segments=40, centre=(0.0, 0.0)):
    """A closed circular polyline starting at angle 0, counter-clockwise."""
    th = np.linspace(0.0, 2 * np.pi, segments + 1)
    return np.column_stack([centre[0] + radius * np.cos(th), centre[1] + radius * np.sin(th)])


def scene_a(frames=300, fps=30.0, speed=0.9 * WALK_SPEED):
    """(a) Walk a circle: a path constraint; the circle is walkable in ``frames`` at ``speed``."""
    radius = 0.8 * frames / fps * speed / (2 * np.pi)
    pts = circle(radius)
    spec = {"actors": [{"name": "hamster", "start": pts[0].tolist(), "length": frames,
                        "min_length": frames // 2, "max_length": frames}],
            "constraints": [{"type": "path", "actor": "hamster", "points": pts.tolist(), "angle_strength": 1.0,
                             "distance_strength": 1000.0, "remaining_strength": 300.0, "tolerance": 0.05}]}
    return spec, radius


def scene_b(seconds=5.0, corner=(1.1, 1.1)):
    """(b) Loiter near the centre, then be at the far corner at t = 4 s."""
    return {"time_unit": "seconds",
            "actors": [{"name": "hamster", "start": [0.0, 0.0], "length": seconds}],
            "constraints": [
                {"type": "location", "actor": "hamster", "target": [0.0, 0.0], "window": [0, 4], "strength": 0.5,
                 "tolerance": 1.0},
                {"type": "location", "actor": "hamster", "target": list(corner), "window": [4, seconds],
                 "strength": 50.0, "tolerance": 0.2}]}


def scene_c(seconds=5.0, half=0.9, d_min=0.3):
    """(c) Two actors cross each other's path, with anti-collision."""
    return {"time_unit": "seconds",
            "actors": [{"name": "left", "start": [-half, 0.0], "length": seconds},
                       {"name": "right", "start": [half, 0.0], "length": seconds}],
            "constraints": [
                {"type": "location", "actor": "left", "target": [half, 0.0], "window": [seconds - 1, seconds],
                 "strength": 20.0, "tolerance": 0.2},
                {"type": "location", "actor": "right", "target": [-half, 0.0], "window": [seconds - 1, seconds],
                 "strength": 20.0, "tolerance": 0.2},
                {"type": "collision", "actors": ["left", "right"], "d_min": d_min, "strength": 200.0}]}


def scene_d(path_seconds=4.0, stand_seconds=2.0):
    """(d) Follow a curved path, then stand (tagged sprites) for ``stand_seconds``."""
    end = path_seconds + stand_seconds
    pts = [[0.0, 0.0], [0.35, 0.1], [0.6, 0.35], [0.7, 0.7]]
    return {"time_unit": "seconds",
            "actors": [{"name": "hamster", "start": pts[0], "length": end}],
            "constraints": [
                {"type": "path", "actor": "hamster", "points": pts, "window": [0, path_seconds],
                 "distance_strength": 1000.0, "remaining_strength": 1000.0, "tolerance": 0.1},
                {"type": "frame", "actor": "hamster", "tag": "standing", "window": [path_seconds, end],
                 "strength": 5.0}]}


def scene_e(seconds=4.0, offset=(0.0, 0.4)):
    """(e) A second actor keeps a formation offset to the first, which walks a path."""
    pts = [[0.0, 0.0], [0.7, 0.15], [1.2, 0.6]]
    return {"time_unit": "seconds",
            "actors": [{"name": "leader", "start": pts[0], "length": seconds, "min_length": seconds / 2},
                       {"name": "follower", "start": [pts[0][0] + offset[0], pts[0][1] + offset[1]],
                        "length": seconds}],
            "constraints": [
                {"type": "path", "actor": "leader", "points": pts, "distance_strength": 1000.0,
                 "remaining_strength": 1000.0},
                {"type": "location", "actor": "follower", "relative_to": "leader", "offset": list(offset),
                 "strength": 2000.0, "tolerance": 0.1 * float(np.hypot(*offset))}]}


def scene_f(side=8, spacing=0.5, frames=100, d_min=0.2):
    """(f) ``side * side`` actors assembling on a grid: fixed end positions, a minimum
    length, pairwise anti-collision, and a preference for fast sprites."""
    actors, cons = [], []
    for r in range(side):
        for c in range(side):
            name = f"fly{r}_{c}"
            end = [(c - (side - 1) / 2) * spacing, (r - (side - 1) / 2) * spacing]
            actors.append({"name": name, "end": end, "end_frame": frames + 20, "length": frames,
                           "min_length": frames // 2, "max_length": frames + 20})
            cons.append({"type": "length", "actor": name, "min_length": frames, "strength": 2.0})
            cons.append({"type": "speed", "actor": name, "strength": 0.05})
    cons.append({"type": "collision", "group": "all", "d_min": d_min, "strength": 100.0})
    return {"actors": actors, "constraints": cons}


def solve_scene(spec_dict, library, seed=0, **optimizer):
    """Parse a scene spec against one library and solve it; returns (result, solution dict)."""
    from core.search.solve import solution_dict, solve_animation
    from core.spec.parse import parse_spec

    d = dict(spec_dict)
    d["optimizer"] = dict(d.get("optimizer", {}), **{k: v for k, v in optimizer.items() if k != "method"})
    spec = parse_spec(d, fps=library.fps, library_count=1, library_tags=[set(library.tags)], seed=seed)
    result = solve_animation(spec, [library], method=optimizer.get("method"))
    return result, solution_dict(result)


def solution_positions(sol, i):
    """Positions of actor ``i`` in a solution dict, (n, 2)."""
    return np.array([f["position"] for f in sol["actors"][i]["frames"]])


def solution_cost(sol, kind, n=0):
    """The ``n``-th cost entry of type ``kind`` in a solution dict."""
    return [c for c in sol["costs"] if c["type"] == kind][n]


def write_tiny_library(dest, n=40, seed=0, overwrite=False):
    """A small procedural library: a blob whose shape cycles with period 10."""
    rng = np.random.default_rng(seed)
    raster = {"width": 32, "height": 32, "metres_per_pixel": 0.01, "ground_row": 30}
    with LibraryWriter(dest, raster, 30.0, {"path": "tiny"}, {}, overwrite=overwrite) as w:
        for t in range(n):
            img = np.zeros((32, 32, 4), np.uint8)
            ph = 2 * np.pi * t / 10
            cv2.ellipse(img, (16, 18), (int(6 + 4 * np.cos(ph)), int(6 + 4 * np.sin(ph) ** 2)), 0, 0, 360,
                        (200, 120, 60, 255), -1)
            img[..., :3] = np.clip(img[..., :3] + rng.normal(0, 1, (32, 32, 3)), 0, 255).astype(np.uint8)
            w.add(img, np.zeros((32, 32), np.uint8), (0.01 * t, 0.0), (0.1, 0.1), t)
        w.finish(mirror=True)
    return dest
