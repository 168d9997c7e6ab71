"""`boatbench challenge export`: a Codabench competition bundle or an EvalAI challenge config zip."""

from __future__ import annotations

import argparse
import json

from boatbench.cli.groups import command_group

EPILOG = """examples:
  boatbench challenge export --to codabench --out bundle --dataset synth-uav --split test \\
      --start 2027-01-01T00:00:00Z --end 2027-03-31T23:59:59Z --title "Boat yaw challenge"
  boatbench challenge export --to evalai --out evalai --phases phases.json --title "Boat yaw" \\
      --description-md overview.md --terms-md terms.md
  boatbench challenge export --to codabench --out bundle --from-leaderboard boats25   # the leaderboard's phases

phases.json: a list of {"name", "dataset", "split", "task", "start", "end", "max_submissions_per_day",
"max_submissions", "rank_by", "gt", "description"}; start/end ISO 8601 UTC; gt relative to the file.

exit status: 0 written, 2 bad input (one error line), 1 internal fault
"""


def register(subparsers) -> None:
    p, sub = command_group(subparsers, "challenge", dest="challenge_command",
                           help="challenge: export to Codabench or EvalAI",
                           description="Move a boatbench challenge to another platform.")

    e = sub.add_parser("export", help="write a Codabench bundle or an EvalAI challenge zip",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Write a Codabench competition bundle (competition.yaml v2) or an EvalAI "
                                   "challenge configuration (challenge_config.yaml) whose scoring program "
                                   "runs boatbench.")
    e.add_argument("--to", required=True, choices=("codabench", "evalai"))
    e.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty)")
    g = e.add_argument_group("one phase from flags (or --phases)")
    g.add_argument("--phases", metavar="JSON", help="phases file (a JSON list), instead of the flags below")
    g.add_argument("--from-leaderboard", metavar="SLUG",
                   help="the phases, windows, limits, ground truth and texts of this challenge of boatbench's "
                        "leaderboard (its database: --db, as for 'boatbench leaderboard admin')")
    g.add_argument("--db", metavar="URL", default=None, help="with --from-leaderboard: the leaderboard's database")
    g.add_argument("--storage", metavar="DIR", default=None, help=argparse.SUPPRESS)
    g.add_argument("--dataset")
    g.add_argument("--split")
    g.add_argument("--task", default="yaw", choices=("yaw", "tracking"))
    g.add_argument("--phase-name", default="Test")
    g.add_argument("--start", metavar="ISO", help="opens, ISO 8601 UTC (2027-01-01T00:00:00Z)")
    g.add_argument("--end", metavar="ISO", help="closes, ISO 8601 UTC")
    g.add_argument("--per-day", type=int, default=5, metavar="N", help="submissions per day (default 5)")
    g.add_argument("--total", type=int, default=100, metavar="N", help="submissions in all (default 100)")
    g.add_argument("--rank-by", metavar="KEY", help="ranking metric key (default: the task's, acc30 or HOTA)")
    g.add_argument("--gt", metavar="PATH", help="ground-truth file/folder (default: from the data root)")
    e.add_argument("--data-root", metavar="DIR")
    t = e.add_argument_group("texts (Markdown files)")
    t.add_argument("--title", help="the challenge's title (required, except with --from-leaderboard)")
    t.add_argument("--description-md", metavar="FILE")
    t.add_argument("--evaluation-md", metavar="FILE")
    t.add_argument("--terms-md", metavar="FILE")
    t.add_argument("--submission-md", metavar="FILE")
    e.add_argument("--docker-image", default=None,
                   help="Codabench: image that runs the scoring program (default python:3.11-slim; the program "
                        "installs the requirements it lacks)")
    e.add_argument("--engine", default="fast", choices=("fast", "trackeval"))
    e.set_defaults(func=cmd_export)


def cmd_export(args) -> int:
    from boatbench.scoring.adapters import bundle as cx
    from boatbench.errors import InputError

    texts = None
    if sum(bool(x) for x in (args.phases, args.from_leaderboard, args.dataset or args.split)) > 1:
        raise InputError("give one of --phases, --from-leaderboard or --dataset/--split", file="challenge export")
    if args.from_leaderboard:
        from boatbench.cli.leaderboard import _board
        from boatbench.leaderboard.export import challenge_for_export

        board = _board(args)
        try:
            texts, phases = challenge_for_export(board, args.from_leaderboard)
        finally:
            board.close()
        if args.title:
            texts.title = args.title
    elif args.phases:
        phases = cx.phases_from_json(args.phases)
    else:
        if not args.dataset or not args.split:
            raise InputError("--dataset and --split (or --phases) are required", file="challenge export")
        phases = [cx.Phase(name=args.phase_name, dataset=args.dataset, split=args.split, task=args.task,
                           start=args.start, end=args.end, max_submissions_per_day=args.per_day,
                           max_submissions=args.total, rank_by=args.rank_by, gt=args.gt)]
    if texts is None:
        if not args.title:
            raise InputError("--title is required (except with --from-leaderboard)", file="challenge export")
        texts = cx.Texts(title=args.title)
    for attr, flag in (("description", "--description-md"), ("evaluation", "--evaluation-md"),
                       ("terms", "--terms-md"), ("submission_guidelines", "--submission-md")):
        value = getattr(args, flag[2:].replace("-", "_"))
        if value:
            setattr(texts, attr, cx.read_text_file(value, flag))
    ch = cx.Challenge(texts=texts, phases=phases, docker_image=args.docker_image or cx.DEFAULT_DOCKER_IMAGE,
                      engine=args.engine)
    export = cx.export_codabench if args.to == "codabench" else cx.export_evalai
    summary = export(ch, args.out, data_root=args.data_root)
    print(json.dumps(summary, indent=2))
    return 0
