"""``solve LIBRARY... --spec SPEC.json -o SOLUTION.json``: optimize sprite sequences for a spec."""

import os

from ...core.errors import VideoSpritesError
from ...core.progress import TextProgress
from ...core.io.solution_file import write_solution
from ...core.search.solve import solution_dict, solve_animation
from ...core.spec.parse import load_spec_json
from ...core.spec.resolve import resolve_spec
from ...core.spec.types import INIT_CHOICES

HELP = "optimize the actors' sprite sequences for an animation spec (Sections 4 and 5)"


def add_arguments(parser):
    parser.add_argument("libraries", nargs="*", metavar="LIBRARY",
                        help="sprite libraries; actors name them by index (\"library\": 0) or by path")
    parser.add_argument("--spec", required=True, help="animation spec JSON (see docs/solve.md)")
    parser.add_argument("-o", "--output", required=True, help="solution JSON to write")
    parser.add_argument("--seed", type=int, default=None, help="random seed (overrides the spec's)")
    parser.add_argument("--time-limit", type=float, default=None, metavar="T",
                        help="seconds to optimize (results then depend on machine speed)")
    parser.add_argument("--method", choices=("replace", "beam"), default=None,
                        help="repeated subsequence replacement (default) or beam search")
    parser.add_argument("--init", choices=INIT_CHOICES, default=None,
                        help="where the optimization starts (overrides the spec's optimizer init; default auto: "
                             "the reach start, each path walked to its end, when an actor has a path, else both)")
    parser.add_argument("--iterations", type=int, default=None,
                        help="budget of replacement tries, all actors together")
    parser.add_argument("--no-cache", action="store_true", help="do not read or write the shortest-path cache")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args):
    if args.seed is not None and args.seed < 0:
        raise VideoSpritesError(f"--seed must be non-negative, got {args.seed}")
    if args.time_limit is not None and args.time_limit <= 0:
        raise VideoSpritesError(f"--time-limit must be positive, got {args.time_limit}")
    if args.iterations is not None and args.iterations < 1:
        raise VideoSpritesError(f"--iterations must be at least 1, got {args.iterations}")
    out_dir = os.path.dirname(os.path.abspath(args.output))
    if not os.path.isdir(out_dir):
        raise VideoSpritesError(f"cannot write {args.output}: folder {out_dir} does not exist")
    data = load_spec_json(args.spec)
    resolved = resolve_spec(data, args.libraries, base_dir=os.path.dirname(os.path.abspath(args.spec)),
                            seed=args.seed)
    spec, libraries, paths = resolved.spec, resolved.libraries, resolved.paths
    if args.iterations is not None:
        spec.optimizer["max_iterations"] = args.iterations
    if args.init is not None:
        spec.optimizer["init"] = args.init
    progress = None if args.quiet else TextProgress()
    result = solve_animation(spec, libraries, method=args.method, time_limit=args.time_limit,
                             progress=progress, use_cache=not args.no_cache)
    sol = solution_dict(result, paths)
    write_solution(args.output, sol)
    if not args.quiet:
        print(f"total cost {sol['total_cost']:.6g}; wrote {args.output}")
        for u in sol["unmet"]:
            print(f"unmet: {u}")
    return 0
