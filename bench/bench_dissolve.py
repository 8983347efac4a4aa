"""Benchmark: does a cross-dissolve at a jump lower the frame-to-frame pixel change there? (issue 13)

On the real mouse library (``openfield_mouse.mp4``, mirrored, with its default
transitions; extracted once into ``--cache``, default ``/tmp/vs13s/mouse``, as
``bench_mouse_scenes.py`` does), it takes seeded random walks over the kept
transitions that play like a solve: natural steps, and now and then (at least
``--gap`` frames apart) a jump ``i -> j`` (``j != successor[i]``, not a
repeat) picked with probability ``exp(-cost / median jump cost)`` among the
jumps ``i`` keeps. Each output frame is what the bake writes
(:func:`core.playback.bake.composite_sprite`: sprite over its contact shadow, straight
alpha, uint8).

The change between two frames is the mean absolute difference of their
premultiplied RGB and of their alpha (0..255) over the union of the two
frames' bounding boxes (alpha > 0) on the billboard raster. It prints:

- the change at natural steps (mean, median, 90th percentile);
- at jumps without a dissolve, and with each dissolve variant: a symmetric
  cross-fade of ``L`` frames across the jump (``L`` = 1, 2, 3; the frames
  before the jump fade out along ``i``'s natural continuation while ``j``
  fades in from its natural predecessors, in premultiplied space), and
  "1 fr, hold i" (frame ``t + 1`` is the even blend of ``i`` itself and
  ``j``), measured over the 7 steps around jumps with 3 natural steps each
  side: the largest step change (the peak is what one sees), the sum over
  those steps (a dissolve spreads the change; it cannot remove it), the share
  of jumps whose peak is above the natural steps' 90th percentile, with
  ratios to no dissolve and to a natural stretch of 7 steps;
- ghosting: in the blended frames, the part of the subject's cover (sprite
  alpha > 0.1, shadow left out) that is half transparent (alpha below 0.9),
  against the same for plain frames, and the blended cover's area against
  the mean of its two sources (a double image is wider than either);
- whole sequences with every jump dissolved over one frame (dense jumps
  too): the larger change of the jump step and the step after, the share of
  all steps above the natural 90th percentile, the 99th percentile step;
- with ``--scenes abc``, the same for the solved sequences of the paper's
  scenes (``tests/core/mouse_scenes.py``), ``--time-limit`` seconds a solve;
- when ``core/playback/dissolve.py`` exists, that its ``dissolve_jumps`` gives this
  bench's 1-frame blend (largest difference, of 255).

Needs ``../shared/footage``; without it it says so and exits 0.

Run: ``nice -n 10 .venv/bin/python bench/bench_dissolve.py [--walks 20] [--length 300] [--seed 13] [--scenes abc]``
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests", "core"))

import numpy as np  # noqa: E402

from core.playback.bake import composite_sprite  # noqa: E402
from core.io.library import predecessors  # noqa: E402
from core.io.transition_store import load_transitions  # noqa: E402

#: the dissolves tried: a symmetric cross-fade of 1, 2 or 3 frames; "1h" the 1-frame one that blends
#: with the frame before the jump instead of its natural successor
VARIANTS = (1, "1h", 2, 3)


def variant_name(v):
    return "1 fr, hold i" if v == "1h" else f"cross-fade {v} fr"


#: subject cover and "fully opaque" thresholds of the ghosting measure (alpha in 0..1)
COVER, OPAQUE = 0.1, 0.9


def walks(lib, costs, n_walks, length, gap, p_jump, rng):
    """Seeded walks that play like a solve: natural runs, a jump at least ``gap`` frames after the last."""
    succ = np.asarray(lib.successor, np.int64)
    c = costs.tocsr()
    coo = c.tocoo()
    keep = (succ[coo.row] != coo.col) & (coo.row != coo.col)
    jc = coo.data[keep]
    typical = float(np.median(jc))
    j = sp_csr(coo.row[keep], coo.col[keep], jc, c.shape)
    out = []
    for _ in range(n_walks):
        s = [int(rng.integers(len(lib)))]
        last = 0
        while len(s) < length:
            i = s[-1]
            lo, hi = j.indptr[i], j.indptr[i + 1]
            want = (len(s) - last >= gap and rng.random() < p_jump) or succ[i] < 0
            if want and hi > lo:
                w = np.exp(-j.data[lo:hi] / typical)
                s.append(int(j.indices[lo:hi][rng.choice(hi - lo, p=w / w.sum())]))
                last = len(s) - 1
            elif succ[i] >= 0:
                s.append(int(succ[i]))
            else:
                break  # a dead end with no jump: end the walk
        out.append(np.array(s, np.int64))
    return out, typical


def sp_csr(rows, cols, data, shape):
    import scipy.sparse as sp
    m = sp.csr_matrix((data, (rows, cols)), shape=shape)
    m.sort_indices()
    return m


class Frames:
    """Baked frames per sprite, premultiplied float32, cached."""

    def __init__(self, lib):
        self.lib = lib
        self.cache = {}

    def premult(self, k):
        p = self.cache.get(k)
        if p is None:
            out = composite_sprite(self.lib.rgba[k], self.lib.shadow[k])
            p = straight_to_premult(out)
            self.cache[k] = p
        return p


def straight_to_premult(img):
    a = img[..., 3:4].astype(np.float32) / 255.0
    return np.concatenate([img[..., :3].astype(np.float32) * a, img[..., 3:4].astype(np.float32)], axis=2)


def premult_to_straight_u8(p):
    a = p[..., 3:4]
    rgb = np.divide(p[..., :3] * 255.0, a, out=np.zeros_like(p[..., :3]), where=a > 0)
    out = np.concatenate([rgb, a], axis=2)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def bbox(p):
    ys, xs = np.nonzero(p[..., 3] > 0)
    if ys.size == 0:
        return None
    return ys.min(), ys.max() + 1, xs.min(), xs.max() + 1


def change(p, q):
    """(premultiplied-RGB MAD, alpha MAD) over the union of the two frames' boxes."""
    a, b = bbox(p), bbox(q)
    if a is None and b is None:
        return 0.0, 0.0
    boxes = [x for x in (a, b) if x is not None]
    y0, y1 = min(x[0] for x in boxes), max(x[1] for x in boxes)
    x0, x1 = min(x[2] for x in boxes), max(x[3] for x in boxes)
    d = np.abs(p[y0:y1, x0:x1] - q[y0:y1, x0:x1])
    return float(d[..., :3].mean()), float(d[..., 3].mean())


def quantize(p):
    """What the bake would write and read back: uint8 straight alpha, premultiplied again."""
    return straight_to_premult(premult_to_straight_u8(p))


def crossfade_plan(seq, t, length, succ, pred, hold=False):
    """Frames of a symmetric ``length``-frame cross-fade across the jump ``seq[t] -> seq[t + 1]``.

    Returns a list of ``(frame, a_sprite, b_sprite, w_b)``: the frame shows
    ``(1 - w_b) a + w_b b`` in premultiplied space; ``a`` continues
    ``seq[t]`` naturally past the jump (or holds it, ``hold``: the frame
    before the jump) and ``b`` leads into ``seq[t + 1]`` along its natural
    predecessors (a run's end or start is held).
    """
    start = t + 1 - length // 2
    plan = []
    for k in range(length):
        f = start + k
        w = (k + 1) / (length + 1)
        if f <= t:
            a = int(seq[f])
            b = int(seq[t + 1])
            for _ in range(t + 1 - f):
                b = int(pred[b]) if pred[b] >= 0 else b
        else:
            b = int(seq[f])
            a = int(seq[t])
            for _ in range(0 if hold else f - t):
                a = int(succ[a]) if succ[a] >= 0 else a
        plan.append((f, a, b, w))
    return plan


def ghost(lib, a, b, w):
    """(half-transparent share of the blended subject's cover, its cover / mean of the sources' covers)."""
    aa = lib.rgba[a][..., 3].astype(np.float32) / 255.0
    ab = lib.rgba[b][..., 3].astype(np.float32) / 255.0
    m = (1 - w) * aa + w * ab
    cover = m > COVER
    half = cover & (m < OPAQUE)
    src = 0.5 * ((aa > COVER).sum() + (ab > COVER).sum())
    return half.sum() / max(cover.sum(), 1), cover.sum() / max(src, 1)


def plain_ghost(lib, k):
    a = lib.rgba[k][..., 3].astype(np.float32) / 255.0
    cover = a > COVER
    return (cover & (a < OPAQUE)).sum() / max(cover.sum(), 1)


def stats(x):
    x = np.asarray(x, np.float64)
    return f"mean {x.mean():6.2f}  median {np.median(x):6.2f}  p90 {np.percentile(x, 90):6.2f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default="/tmp/vs13s/mouse", help="folder of the mouse library")
    ap.add_argument("--walks", type=int, default=20)
    ap.add_argument("--length", type=int, default=300, help="frames per walk")
    ap.add_argument("--gap", type=int, default=6, help="fewest frames between two jumps")
    ap.add_argument("--p-jump", type=float, default=0.25, help="chance of a jump per frame once the gap is over")
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--scenes", default="", help="also measure the solved sequences of these scenes (a, b, c)")
    ap.add_argument("--time-limit", type=float, default=20.0, help="seconds per solve with --scenes")
    args = ap.parse_args()
    from mouse_scenes import FOOTAGE
    if not os.path.isdir(FOOTAGE):
        print(f"footage not found at {FOOTAGE}: nothing to measure")
        return
    from bench_mouse_scenes import mouse_library
    t0 = time.perf_counter()
    lib = mouse_library(args.cache)
    costs, _ = load_transitions(lib)
    rng = np.random.default_rng(args.seed)
    seqs, typical = walks(lib, costs, args.walks, args.length, args.gap, args.p_jump, rng)
    print(f"== openfield mouse: {len(lib)} sprites on a {lib.raster['width']}x{lib.raster['height']} raster; "
          f"median kept jump cost {typical:.3g} ==")
    print(f"\n-- {len(seqs)} seeded walks of {args.length} frames (a jump at most every {args.gap} frames, "
          f"chance {args.p_jump:g} a frame after that) --")
    measure(lib, seqs)
    if args.scenes:
        from core.search.solve import solution_dict, solve_animation
        from core.spec.parse import parse_spec
        import mouse_scenes
        solved = []
        for name in args.scenes:
            data, _ = getattr(mouse_scenes, f"mouse_scene_{name}")(lib)
            data["optimizer"] = dict(data.get("optimizer", {}), time_limit=args.time_limit)
            spec = parse_spec(data, fps=lib.fps, library_count=1, library_tags=[set(lib.tags)], seed=args.seed)
            sol = solution_dict(solve_animation(spec, [lib]))
            solved += [np.array([f["sprite"] for f in a["frames"]], np.int64) for a in sol["actors"]]
        print(f"\n-- the solved sequences of the paper's scenes ({args.scenes}) on the mouse, "
              f"{args.time_limit:g} s per solve --")
        measure(lib, solved)
    succ = np.asarray(lib.successor, np.int64)
    check_core(lib, seqs, succ)
    print(f"\n{time.perf_counter() - t0:.1f} s")


def whole_sequence(lib, s, fr):
    """Premultiplied frames of ``s`` with the 1-frame cross-fade at every jump (frames never overlap)."""
    succ = np.asarray(lib.successor, np.int64)
    out = [fr.premult(int(k)) for k in s]
    for t in range(len(s) - 1):
        i, j = int(s[t]), int(s[t + 1])
        if succ[i] != j and i != j:
            a = int(succ[i]) if succ[i] >= 0 else i
            out[t + 1] = quantize(0.5 * fr.premult(a) + 0.5 * fr.premult(j))
    return out


def measure_whole(lib, seqs, nat_p90):
    """Every step of whole sequences, every jump dissolved (dense jumps too): the 1-frame cross-fade."""
    succ = np.asarray(lib.successor, np.int64)
    fr = Frames(lib)
    peaks0, peaks1, all0, all1 = [], [], [], []
    for s in seqs:
        if len(s) < 3:
            continue
        plain = [fr.premult(int(k)) for k in s]
        dis = whole_sequence(lib, s, fr)
        c0 = np.array([change(plain[k], plain[k + 1])[0] for k in range(len(s) - 1)])
        c1 = np.array([change(dis[k], dis[k + 1])[0] for k in range(len(s) - 1)])
        all0.append(c0)
        all1.append(c1)
        is_jump = (succ[s[:-1]] != s[1:]) & (s[:-1] != s[1:])
        for t in np.nonzero(is_jump)[0]:  # the steps a jump's dissolve touches: t -> t+1 and t+1 -> t+2
            peaks0.append(c0[t:t + 2].max())
            peaks1.append(c1[t:t + 2].max())
    all0, all1 = np.concatenate(all0), np.concatenate(all1)
    peaks0, peaks1 = np.array(peaks0), np.array(peaks1)
    print(f"whole sequences, every jump dissolved over 1 frame ({peaks0.size} jumps, {all0.size} steps), premult RGB:")
    print(f"  larger change of the jump step and the step after: {peaks0.mean():.2f} -> {peaks1.mean():.2f} "
          f"({peaks1.mean() / peaks0.mean():.2f} x)")
    print(f"  steps above the natural steps' 90th percentile ({nat_p90:.2f}): {np.mean(all0 > nat_p90) * 100:.1f}% -> "
          f"{np.mean(all1 > nat_p90) * 100:.1f}%; 99th percentile step {np.percentile(all0, 99):.2f} -> "
          f"{np.percentile(all1, 99):.2f}; all steps summed {all0.sum():.0f} -> {all1.sum():.0f}")


def measure(lib, seqs):
    """Print the change at natural steps, at jumps with and without each dissolve, and the ghosting."""
    succ = np.asarray(lib.successor, np.int64)
    pred = predecessors(succ)
    fr = Frames(lib)
    lengths = VARIANTS
    margin = 3  # steps this far from a jump are not "natural" baseline steps
    steps = 2 * margin + 1
    nat_rgb, nat_a, nat_ghost, nat_peak = [], [], [], []
    jumps = []  # per jump: {variant: (peak rgb, peak a, sum rgb, sum a, jump-step rgb, jump-step a)}
    ghosts = {L: [] for L in lengths}
    njump_steps = repeats = 0
    for s in seqs:
        n = len(s)
        if n < 2:
            continue
        is_jump = (succ[s[:-1]] != s[1:]) & (s[:-1] != s[1:])
        repeats += int((s[:-1] == s[1:]).sum())
        njump_steps += int(is_jump.sum())
        near = np.zeros(n - 1, bool)
        for t in np.nonzero(is_jump)[0]:
            near[max(0, t - margin):t + margin + 1] = True
        nat_here = np.full(n - 1, np.nan)
        for t in np.nonzero(~near & (s[:-1] != s[1:]))[0]:
            r, a = change(fr.premult(s[t]), fr.premult(s[t + 1]))
            nat_rgb.append(r)
            nat_a.append(a)
            nat_here[t] = r
        for t0 in range(0, n - 1 - steps + 1, steps):  # disjoint natural stretches as long as a jump's window
            w = nat_here[t0:t0 + steps]
            if not np.isnan(w).any():
                nat_peak.append(w.max())
        for k in s[::7]:
            nat_ghost.append(plain_ghost(lib, int(k)))
        for t in np.nonzero(is_jump)[0]:
            lo, hi = t - margin, t + margin + 1  # frames lo..hi, steps between them
            if lo < 0 or hi >= n or is_jump[lo:t].any() or is_jump[t + 1:hi].any():
                continue  # keep jumps whose neighbourhood is natural, so each variant is measured alone
            base = [fr.premult(int(s[f])) for f in range(lo, hi + 1)]
            row = {}
            for L in (0,) + lengths:
                frames = list(base)
                if L:
                    for f, a, b, w in crossfade_plan(s, t, int(str(L)[0]), succ, pred, hold=str(L).endswith("h")):
                        frames[f - lo] = quantize((1 - w) * fr.premult(a) + w * fr.premult(b))
                        ghosts[L].append(ghost(lib, a, b, w))
                ch = np.array([change(frames[k], frames[k + 1]) for k in range(len(frames) - 1)])
                row[L] = (ch[:, 0].max(), ch[:, 1].max(), ch[:, 0].sum(), ch[:, 1].sum(), ch[margin, 0],
                          ch[margin, 1])
            jumps.append(row)
    frames_total = sum(len(s) for s in seqs)
    print(f"{frames_total} frames, {njump_steps} jumps (one every {frames_total / max(njump_steps, 1):.1f} frames), "
          f"{repeats} repeats (left out), {len(jumps)} jumps measured (those with {margin} natural steps each side)")
    if not jumps or not nat_rgb:
        print("too few jumps or natural steps to measure")
        return
    nat_rgb, nat_a, nat_peak = np.array(nat_rgb), np.array(nat_a), np.array(nat_peak)
    print("change per step = mean |difference| over the union of the two frames' boxes, 0..255")
    print(f"natural steps ({nat_rgb.size}):       premult RGB {stats(nat_rgb)}")
    print(f"                               alpha       {stats(nat_a)}")
    j0 = np.array([r[0] for r in jumps])
    print(f"jump step, no dissolve ({len(jumps)}):  premult RGB {stats(j0[:, 4])}   "
          f"= {j0[:, 4].mean() / nat_rgb.mean():.2f} x natural")
    print(f"                               alpha       {stats(j0[:, 5])}   "
          f"= {j0[:, 5].mean() / nat_a.mean():.2f} x natural")
    p90 = np.percentile(nat_rgb, 90)
    print(f"\nover the {steps} steps around each jump (frames t-{margin} .. t+{margin + 1}; the jump is t -> t+1); "
          f"a natural stretch of {steps} steps ({nat_peak.size}) peaks at RGB {nat_peak.mean():.2f} on average "
          f"and sums to about {steps * nat_rgb.mean():.2f} RGB, {steps * nat_a.mean():.2f} alpha")
    print("variant          peak RGB (x none, x natural stretch)  peak alpha (x none)  sum RGB (x none)  "
          "sum alpha (x none)  jumps peaking above natural p90")
    for L in (0,) + lengths:
        v = np.array([r[L] for r in jumps])
        name = "no dissolve" if L == 0 else variant_name(L)
        print(f"{name:16s} {v[:, 0].mean():7.2f} ({v[:, 0].mean() / j0[:, 0].mean():.2f}, "
              f"{v[:, 0].mean() / nat_peak.mean():.2f})                 "
              f"{v[:, 1].mean():6.2f} ({v[:, 1].mean() / j0[:, 1].mean():.2f})        "
              f"{v[:, 2].mean():6.2f} ({v[:, 2].mean() / j0[:, 2].mean():.2f})     "
              f"{v[:, 3].mean():6.2f} ({v[:, 3].mean() / j0[:, 3].mean():.2f})       "
              f"{np.mean(v[:, 0] > p90) * 100:.0f}%"
              + ("" if L == 0 else f"   (peak lower than without at {np.mean(v[:, 0] < j0[:, 0] - 1e-6) * 100:.0f}%)"))
    ng = float(np.mean(nat_ghost))
    print(f"ghosting: subject cover (sprite alpha > {COVER}) that is half transparent (< {OPAQUE}); plain frames "
          f"{ng * 100:.1f}%")
    for L in lengths:
        g = np.array(ghosts[L])
        nb = int(str(L)[0])
        print(f"  {variant_name(L)}: blended frames {g[:, 0].mean() * 100:.1f}% half transparent "
              f"(p90 {np.percentile(g[:, 0], 90) * 100:.1f}%), cover {g[:, 1].mean():.2f} x the sources' mean "
              f"(p90 {np.percentile(g[:, 1], 90):.2f}); {nb} blended frame(s) per jump")
    measure_whole(lib, seqs, p90)


def check_core(lib, seqs, succ):
    """When core/playback/dissolve.py exists, its frames on one walk match this bench's 1-frame cross-fade."""
    try:
        from core.playback.dissolve import DISSOLVE_FRAMES, dissolve_jumps
    except ImportError:
        print("\n(core/playback/dissolve.py not present: nothing to check against)")
        return
    s = seqs[0][:150]
    render = lambda k: composite_sprite(lib.rgba[k], lib.shadow[k])  # noqa: E731
    frames = [render(k) for k in s]
    t = time.perf_counter()
    out = dissolve_jumps(frames, s, succ, render)
    dt = time.perf_counter() - t
    want = whole_sequence(lib, s, Frames(lib))
    worst = max(int(np.abs(premult_to_straight_u8(w).astype(int) - o.astype(int)).max()) for w, o in zip(want, out))
    same = sum(o is f for o, f in zip(out, frames))
    jumps = int(((succ[s[:-1]] != s[1:]) & (s[:-1] != s[1:])).sum())
    print(f"\ncore.dissolve.dissolve_jumps ({DISSOLVE_FRAMES}-frame cross-fade) on {len(s)} frames with {jumps} jumps "
          f"in {dt:.2f} s: {len(s) - same} frames replaced, largest difference from this bench's blend {worst} "
          "(of 255)")


if __name__ == "__main__":
    main()
