"""``transitions LIBRARY [--labels FILE] [--strictness X]``: find which frame may follow which."""

import json
import os

from ...core.errors import VideoSpritesError
from ...core.progress import TextProgress
from ...core.transitions.find import find_transitions, labels_path

HELP = "find the transitions of a sprite library (two-stage classifier, equation 1) and save them into it"


def add_arguments(parser):
    parser.add_argument("library", help="sprite library folder")
    parser.add_argument("--labels", metavar="FILE",
                        help="labelled pairs, CSV 'i,j,acceptable' (default: LIBRARY/labels.csv when it exists; "
                             "otherwise a classifier learned from the footage)")
    parser.add_argument("--default-classifier", action="store_true",
                        help="ignore LIBRARY/labels.csv and learn from the footage")
    parser.add_argument("--strictness", type=float, default=1.0, metavar="X",
                        help="higher keeps fewer transitions; 1 is the learned boundary (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed for the training pairs (default 0)")
    parser.add_argument("--max-candidates", type=int, default=200, metavar="K",
                        help="stage-1 candidates examined per sprite; bounds memory at N*K (default 200)")
    parser.add_argument("--raster", type=int, default=16, metavar="PX",
                        help="longest side of the stage-2 comparison raster in pixels (default 16)")
    parser.add_argument("--dry-run", action="store_true", help="compute and report, write nothing")
    parser.add_argument("--json", action="store_true", help="print the statistics as JSON on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args):
    if args.labels and args.default_classifier:
        raise VideoSpritesError("give either --labels or --default-classifier, not both")
    labels, found = args.labels, False
    if labels is None and not args.default_classifier:
        saved = labels_path(args.library)
        labels = saved if os.path.isfile(saved) else None
        found = labels is not None
    if args.raster < 4:
        raise VideoSpritesError(f"--raster must be at least 4 pixels, got {args.raster}")
    res = find_transitions(args.library, labels=labels, strictness=args.strictness, seed=args.seed,
                           small=args.raster, max_candidates=args.max_candidates, write=not args.dry_run,
                           labels_optional=found, progress=None if args.quiet else TextProgress())
    clf = res.classifier
    if args.json:
        print(json.dumps({"stats": res.stats, "classifier": clf.to_json(), "written": res.written}, indent=2))
        return 0
    ignored = res.info["params"]["labels_ignored"]
    if ignored:
        print(f"note: {ignored}")
    src = f"labels {labels}" if labels and not ignored else "learned from the footage (no labels)"
    print(f"classifier: {src}; strictness {args.strictness:g}")
    cv = clf.info.get("cv_accuracy")
    if cv is not None:
        print(f"cross-validated accuracy: {cv * 100:.1f}% (stage 2), "
              f"{clf.info.get('cv_accuracy_stage1', 0) * 100:.1f}% (stage 1)")
    for line in res.summary_lines():
        print(line)
    if res.written:
        print(f"saved: {os.path.join(os.path.abspath(args.library), 'transitions')} (structure.png shows them)")
    else:
        print("dry run: nothing written")
    return 0
