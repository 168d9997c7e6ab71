"""``boatbench compare``: paired differences of submissions on the same videos."""

from __future__ import annotations

import argparse

from boatbench.cli.evaluate import emit_text, ground_truth_kwargs, add_ground_truth_options, add_interval_flags

EPILOG = """examples:
  boatbench compare runs/yaw/hyperposepdf.json runs/yaw/distribution-running-mean.json
  boatbench compare a.json b.json c.json --all-pairs --format markdown
  boatbench compare a.zip b.zip --dataset synth-usv --split val --metrics HOTA,acc30 --format json

Each later submission is compared with the first (b minus a); --all-pairs compares every pair.
The interval is a 95% paired bootstrap over videos and the p-value inverts it (p < 0.05 exactly
when the interval excludes 0); with more than one comparison the p-values are adjusted by Holm's
method (--correction holm|bh|none) and "sig" reads the adjusted one. The paired permutation test's
p-value is in --format json as p_permutation. See docs/metrics.md, "Intervals and paired tests".
exit status: 0 compared, 2 bad submission or usage, 1 internal fault
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="paired differences of submissions, with intervals and a test",
                              description="Paired differences (b minus a) of submissions scored on the same "
                              "ground truth, with a 95%% paired bootstrap interval over videos and a paired "
                              "permutation test.", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("submission", nargs="+", metavar="SUB", help="two or more submissions (.json, or .zip for tracking)")
    add_ground_truth_options(p)
    p.add_argument("--engine", default="fast", choices=("fast", "trackeval"), help="tracking metrics engine")
    p.add_argument("--metrics", metavar="KEYS",
                   help="comma-separated metric keys (default: the task's headline rates, e.g. acc30,median_error)")
    p.add_argument("--all-pairs", action="store_true", help="every pair i < j (b = j minus a = i), not only vs the first")
    p.add_argument("--correction", metavar="holm|bh|none",
                   help="multiplicity correction over all comparisons of the call (default: holm when more than "
                        "one comparison, else none); bh = Benjamini-Hochberg")
    p.add_argument("--format", default="table", choices=("table", "json", "csv", "markdown", "latex"))
    p.add_argument("-o", "--output", metavar="FILE", help="write there (atomically) instead of stdout")
    add_interval_flags(p, ci=False)
    p.set_defaults(func=run_compare)


def run_compare(args) -> int:
    from boatbench.errors import InputError
    from boatbench.scoring.comparison_report import format_comparisons
    from boatbench.scoring.intervals import check_settings, compare_submissions

    if len(args.submission) < 2:
        raise InputError("expected at least two submissions", pointer="SUB")
    check_settings(args.resamples, 0.95, args.seed)
    metrics = None
    if args.metrics is not None:
        metrics = [k.strip() for k in args.metrics.split(",") if k.strip()]
        if not metrics:
            raise InputError("expected comma-separated metric keys", pointer="--metrics")
    report = compare_submissions(args.submission, metrics=metrics, all_pairs=args.all_pairs, resamples=args.resamples,
                                 seed=args.seed, engine=args.engine, correction=args.correction,
                                 **ground_truth_kwargs(args))
    return emit_text(args, format_comparisons(report, args.format))
