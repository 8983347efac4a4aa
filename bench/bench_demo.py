"""The main job (``./dev demo``) timed: seconds per stage, render seconds per frame, and the 10-minute budget.

Runs the whole demo (footage, library, transitions, scene, animate: solve,
bake, save, render, movie, contact sheet) into a temporary folder, then prints
one line per stage and the total against the issue's budget of 10 minutes on
a 2-core machine. It takes as long as the demo (a few minutes); it is not a
test.

    ./dev bench demo [demo options, e.g. --samples 4]
"""

import os
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUDGET_S = 600.0


def main(argv=None):
    sys.path.insert(0, os.path.join(REPO, "tools"))
    import demo

    argv = list(sys.argv[1:] if argv is None else argv)
    with tempfile.TemporaryDirectory(prefix="bench-demo-") as tmp:
        t0 = time.perf_counter()
        times, report = demo.main(["--out", os.path.join(tmp, "demo"), *argv])
        total = time.perf_counter() - t0
    print(f"\nbench_demo: {os.cpu_count()} CPUs")
    print(f"{'stage':<24}{'seconds':>9}{'share':>8}")
    for title, dt in times:
        print(f"{title:<24}{dt:9.1f}{dt / total:8.1%}")
        if title == "animate":
            for name, sdt, _ in report.stages:
                print(f"  {name:<22}{sdt:9.1f}{sdt / total:8.1%}")
    n = len(report.frames)
    if n:
        render = report.seconds("render")
        movie = report.seconds("movie")
        print(f"render per frame: {render / n:.3f} s ({n} frames); movie per frame: {movie / n:.3f} s")
    print(f"total: {total:.1f} s = {total / BUDGET_S:.0%} of the {BUDGET_S / 60:.0f}-minute budget "
          f"({'within' if total <= BUDGET_S else 'OVER'})")
    return 0 if total <= BUDGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
