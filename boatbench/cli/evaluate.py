"""``boatbench evaluate`` and ``boatbench validate``: score or check submissions."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

EVALUATE_EPILOG = """examples:
  boatbench evaluate runs/yaw/hyperposepdf.json
  boatbench evaluate sub.json --split val --format json -o results.json
  boatbench evaluate runs/yaw/*.json --format latex          # one row per submission
  boatbench evaluate tracks.zip --dataset synth-usv --split val --per-video --plots figs/
  boatbench evaluate sub.json --gt instances_val.json --engine trackeval
  boatbench evaluate tracker.zip --gt MOT17/train --benchmark MOT17 --per-video   # TrackEval's MOTChallenge protocol
  boatbench evaluate sub.json --ci --resamples 10000 --seed 0  # 95 % bootstrap intervals over videos

exit status: 0 scored, 2 bad submission or usage (error lines name file and JSON pointer), 1 internal fault
"""

VALIDATE_EPILOG = """examples:
  boatbench validate sub.json
  boatbench validate tracks.zip --dataset synth-usv --split val

prints "ok: ..." and any warnings; exit status 2 with up to 20 "error:" lines if the submission is wrong
"""


def add_ground_truth_options(p: argparse.ArgumentParser) -> None:
    """The flags that name the ground truth and how it is read (evaluate, validate, compare)."""
    p.add_argument("--dataset", help="dataset id (default: the submission's; must agree)")
    p.add_argument("--split", help="split (default: the submission's; must agree)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--data-root", metavar="DIR", help="data root (default: $BOATBENCH_DATA, else the user cache)")
    g.add_argument("--gt", metavar="FILE", help="ground-truth file or folder instead of the data root")
    p.add_argument("--strict", action="store_true",
                   help="make the tolerated quirks of the ground-truth file (warnings) errors")
    p.add_argument("--categories", choices=("boats", "all"), default="boats",
                   help="which ground-truth annotations count: boats (default, the SeaDronesSee-3D protocol) or "
                        "all objects (SeaDronesSee's MOT submissions)")
    p.add_argument("--max-bytes", type=int, default=1 << 30, metavar="N",
                   help="refuse submissions larger than N bytes (default 1 GiB)")


#: ``--benchmark`` of SeaDronesSee-MOT: boatbench's rule with every category of the ground truth counted.
SEADRONESSEE_MOT = "seadronessee-mot"


def _protocol_of(args) -> None:
    """``--benchmark seadronessee-mot`` is boatbench's own scoring with ``--categories all``."""
    if args.benchmark == SEADRONESSEE_MOT:
        args.benchmark, args.categories = None, "all"


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("submission", nargs="+", metavar="SUB", help="submission .json (or MOTChallenge .zip for tracking)")
    add_ground_truth_options(p)
    p.add_argument("--benchmark", choices=("MOT15", "MOT16", "MOT17", "MOT20", SEADRONESSEE_MOT),
                   help="MOTChallenge tracker files (zip or folder of <seq>.txt) against --gt SPLIT_DIR "
                        "(<seq>/gt/gt.txt, <seq>/seqinfo.ini) by that benchmark's protocol, as TrackEval's "
                        "MotChallenge2DBox; seadronessee-mot: a zip of <video_id>.txt against a COCO-video --gt "
                        "FILE, every object scored, as the SeaDronesSee server does (default: boatbench's rule "
                        "for boat data)")


def register(subparsers) -> None:
    fmt_cls = argparse.RawDescriptionHelpFormatter
    p = subparsers.add_parser("evaluate", help="score a submission", description="Score submissions against the "
                              "ground truth of their dataset and split.", epilog=EVALUATE_EPILOG, formatter_class=fmt_cls)
    _common(p)
    p.add_argument("--format", default="table", choices=("table", "json", "csv", "markdown", "latex"))
    p.add_argument("-o", "--output", metavar="FILE", help="write there (atomically) instead of stdout")
    p.add_argument("--per-video", action="store_true", help="also one row per video")
    p.add_argument("--plots", metavar="DIR", help="write PNG plots (error histogram, accuracy curve, ...) there")
    p.add_argument("--engine", default="fast", choices=("fast", "trackeval"),
                   help="tracking metrics engine (same numbers; trackeval is the reference)")
    add_interval_flags(p, ci=True)
    p.set_defaults(func=run_evaluate)
    v = subparsers.add_parser("validate", help="check a submission without scoring",
                              description="All checks of evaluate, no scoring.", epilog=VALIDATE_EPILOG,
                              formatter_class=fmt_cls)
    _common(v)
    v.set_defaults(func=run_validate)


#: Defaults of ``--resamples``/``--seed`` (boatbench.scoring.intervals' own; not imported here, so
#: that building the parser stays light).
DEFAULT_RESAMPLES, DEFAULT_SEED = 10_000, 0


def add_interval_flags(p: argparse.ArgumentParser, *, ci: bool) -> None:
    """``--resamples``/``--seed`` (and for evaluate ``--ci``): the bootstrap over videos."""
    if ci:
        p.add_argument("--ci", action="store_true",
                       help="add 95%% bootstrap intervals over videos (docs/metrics.md, 'Intervals and paired tests')")
    p.add_argument("--resamples", type=int, default=DEFAULT_RESAMPLES, metavar="N",
                   help=f"bootstrap resamples over videos (default {DEFAULT_RESAMPLES})")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, metavar="S",
                   help=f"seed of the resampling (default {DEFAULT_SEED}); same seed, same intervals")


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=str(target.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)       # mkstemp makes 0600; a result file is an ordinary file
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def ground_truth_kwargs(args) -> dict:
    return dict(dataset=args.dataset, split=args.split, data_root=args.data_root, gt_file=args.gt,
                max_bytes=args.max_bytes, strict=getattr(args, "strict", False),
                categories=getattr(args, "categories", "boats"))


def run_evaluate(args) -> int:
    from boatbench.errors import InputError
    from boatbench.scoring.scorer import evaluate
    from boatbench.scoring.report import format_results

    _protocol_of(args)
    if args.benchmark:
        return _run_benchmark(args)
    results, details = [], []
    if args.ci:
        from boatbench.scoring.intervals import check_settings, evaluate_with_intervals

        check_settings(args.resamples, 0.95, args.seed)
    for sub in args.submission:
        try:
            details.append({} if args.plots else None)      # the per-box statistics the plots draw from
            if args.ci:
                results.append(evaluate_with_intervals(sub, resamples=args.resamples, seed=args.seed,
                                                       engine=args.engine, progress=True, details=details[-1],
                                                       **ground_truth_kwargs(args)))
            else:
                results.append(evaluate(sub, engine=args.engine, progress=True, details=details[-1],
                                        **ground_truth_kwargs(args)))
        except InputError as exc:
            _name_the_file(exc, sub, len(args.submission) > 1)
            raise
    text = format_results(results[0] if len(results) == 1 else results, args.format, per_video=args.per_video)
    if args.plots:
        from boatbench.scoring.plots import write_plots

        from boatbench.safe_names import join_inside, unique_safe_names

        folders = unique_safe_names(Path(sub).stem for sub in args.submission)
        for r, d, sub in zip(results, details, args.submission):
            out = Path(args.plots) if len(results) == 1 else join_inside(Path(args.plots), folders[Path(sub).stem])
            write_plots(r, out, stats=d.get("yaw_stats"), count_missing=d.get("count_missing"))
    return emit_text(args, text)


def emit_text(args, text: str) -> int:
    """Write the formatted results to ``-o FILE`` (atomically) or stdout."""
    if args.output:
        write_atomic(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


def _name_the_file(exc, sub, several: bool) -> None:
    """With several submissions, an error without a file names the submission it came from."""
    if several:
        for p in exc.problems:
            if p.file is None:
                p.file = sub


def _check_benchmark_flags(args) -> None:
    from boatbench.errors import InputError

    if not args.gt:
        raise InputError("--benchmark needs --gt SPLIT_DIR (the folder of <seq>/gt/gt.txt and <seq>/seqinfo.ini)",
                         pointer="--benchmark")
    flags = (("--dataset", args.dataset), ("--split", args.split), ("--plots", getattr(args, "plots", None)))
    for flag, value in flags:
        if value:
            raise InputError("not available with --benchmark (the benchmark and --gt name the ground truth)",
                             pointer=flag)


def _run_benchmark(args) -> int:
    """``evaluate --benchmark``: MOTChallenge tracker files by TrackEval's MotChallenge2DBox protocol."""
    from boatbench.errors import InputError
    from boatbench.scoring.mot_benchmark import evaluate_benchmark
    from boatbench.scoring.report import format_results

    _check_benchmark_flags(args)
    results = []
    for sub in args.submission:
        try:
            results.append(evaluate_benchmark(sub, args.gt, args.benchmark, engine=args.engine,
                                              max_bytes=args.max_bytes))
        except InputError as exc:
            _name_the_file(exc, sub, len(args.submission) > 1)
            raise
    text = format_results(results[0] if len(results) == 1 else results, args.format, per_video=args.per_video)
    return emit_text(args, text)


def run_validate(args) -> int:
    from boatbench.scoring.scorer import validate

    _protocol_of(args)
    if args.benchmark:
        from boatbench.scoring.mot_benchmark import validate_benchmark

        _check_benchmark_flags(args)
    for sub in args.submission:
        if args.benchmark:
            warnings = validate_benchmark(sub, args.gt, args.benchmark, max_bytes=args.max_bytes)
        else:
            warnings = validate(sub, **ground_truth_kwargs(args))
        for w in warnings:
            sys.stderr.write(f"warning: {w}\n")
        sys.stdout.write(f"ok: {sub}\n")
    return 0
