"""`boatbench leaderboard` commands: host a challenge (serve, worker, admin ...).

Examples::

  boatbench leaderboard serve --demo
  boatbench leaderboard admin create-challenge boats24 --title "Boat yaw 2024"
  boatbench leaderboard admin add-phase boats24 dev --dataset synth-uav --split val --task yaw
  boatbench leaderboard admin add-team "Team A"
  boatbench leaderboard admin token --team "Team A"
  boatbench leaderboard serve --port 8000 --workers 2
"""

from __future__ import annotations

import argparse
import os
import sys

from boatbench.errors import InputError
from boatbench.records import TASKS

EPILOG = """examples:
  boatbench leaderboard serve --demo                      # a demo challenge on the synthetic data
  boatbench leaderboard admin create-challenge boats --title "Boat yaw challenge"
  boatbench leaderboard admin add-phase boats dev --dataset synth-uav --split val --task yaw
  boatbench leaderboard admin add-phase boats test --dataset synth-uav --split test --task yaw --private
  boatbench leaderboard admin add-team "Team A"
  boatbench leaderboard admin token --team "Team A"       # prints the team's API token once
  boatbench leaderboard serve --port 8000 --workers 2
  boatbench leaderboard worker --db postgresql+psycopg://user:pw@dbhost/boats --storage /shared/boats
"""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", metavar="URL", default=None,
                   help="database URL: sqlite:///FILE (default: $BOATBENCH_LEADERBOARD_HOME or "
                        "~/.local/share/boatbench/leaderboard/leaderboard.db) or postgresql+psycopg://USER:PW@HOST/DB "
                        "(also $BOATBENCH_LEADERBOARD_DB)")
    p.add_argument("--storage", metavar="DIR", default=None,
                   help="folder for uploaded files and plots (shared by all machines; default beside the "
                        "default database, also $BOATBENCH_LEADERBOARD_STORAGE)")


def _opt_int(text: str) -> int | None:
    if text.lower() in ("none", "unlimited", "-1"):
        return None
    return _count(text, "an integer or 'none'")


# The service's hard upload limit (boatbench.leaderboard.service.HARD_MAX_BYTES), in MiB; kept
# here too so that `--help` needs no web dependencies.
HARD_MAX_MB = 200


def _max_mb(text: str) -> float:
    """``--max-mb``: a positive size in MiB, at most the service's hard limit (never capped silently)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size in MiB, got {text!r}") from None
    if not v > 0 or v != v:
        raise argparse.ArgumentTypeError(f"expected a positive size in MiB, got {text}")
    if v > HARD_MAX_MB:
        raise argparse.ArgumentTypeError(f"{text} MiB is above the service's hard limit of {HARD_MAX_MB} MiB")
    return v


def _utc_time(text: str) -> float:
    """An ISO 8601 time (``2025-03-01T12:00:00Z``; no offset means UTC; a date alone is 00:00 UTC)
    as seconds since the epoch; ``now`` is now."""
    import datetime as dt
    import time

    if text.strip().lower() == "now":
        return time.time()
    try:
        t = dt.datetime.fromisoformat(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an ISO 8601 time like 2025-03-01T12:00:00Z, got {text!r}") from None
    if t.tzinfo is None:
        t = t.replace(tzinfo=dt.timezone.utc)
    return t.timestamp()


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return v


def _percent(text: str) -> float:
    """``--min-coverage``: a percentage from 0 to 100, returned as a share (0..1)."""
    try:
        v = float(text.rstrip("%"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a percentage from 0 to 100, got {text!r}") from None
    if not 0.0 <= v <= 100.0:
        raise argparse.ArgumentTypeError(f"expected a percentage from 0 to 100, got {text}")
    return v / 100.0


def _decimals(text: str) -> int:
    v = _count(text, "a whole number of decimals")
    if v > 6:
        raise argparse.ArgumentTypeError(f"expected 0 to 6 decimals, got {v}")
    return v


def _mib_or_none(text: str) -> float | None:
    """``--team-storage-mb``: a positive size in MiB, or ``none`` for no quota."""
    if text.strip().lower() in ("none", "unlimited"):
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size in MiB or 'none', got {text!r}") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive size in MiB or 'none', got {text}")
    return v


def _count(text: str, what: str = "a whole number") -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected >= 0, got {v}")
    return v


def _limits(p: argparse.ArgumentParser) -> None:
    """Per-job limits, plot backlog and file retention of scoring workers."""
    from_worker = "(default %(default)s)"
    p.add_argument("--job-timeout", type=_positive, default=600.0, metavar="S",
                   help=f"longest scoring of one submission, seconds; longer ones fail with a message {from_worker}")
    p.add_argument("--job-memory-mb", type=_positive, default=1024.0, metavar="MB",
                   help="most memory the scoring of one submission may take (MiB); more fails with a message "
                        f"{from_worker}")
    p.add_argument("--retention-days", type=_positive, default=7.0, metavar="D",
                   help=f"stored files of failed submissions are deleted this long after they failed {from_worker}")
    p.add_argument("--max-pending-plots", type=_count, default=8, metavar="N",
                   help="a worker draws result plots when its queue is empty or when more than N results "
                        "wait for theirs; larger N empties a long queue sooner, smaller N shows plots sooner "
                        f"(0: after each result) {from_worker}")


def _limit_kwargs(args) -> dict:
    return {"job_timeout_s": args.job_timeout, "job_memory_mb": int(args.job_memory_mb),
            "retention_days": args.retention_days, "max_pending_plots": args.max_pending_plots}


def register(subparsers) -> None:
    lb = subparsers.add_parser("leaderboard", help="host a challenge: web service, scoring workers, admin",
                               description="Host a MaCVi-style challenge: phases, teams, uploads, "
                                           "scoring workers and leaderboards.",
                               epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = lb.add_subparsers(dest="lb_command", metavar="COMMAND")
    lb.set_defaults(func=lambda a: (lb.print_help(sys.stderr), 2)[1])

    s = sub.add_parser("serve", help="run the web service and local scoring workers")
    _common(s)
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=8000, help="port (0 = any free one; default 8000)")
    s.add_argument("--workers", type=int, default=None,
                   help="local scoring worker processes (default: min(2, CPUs); 0 = none, run them elsewhere)")
    s.add_argument("--demo", action="store_true",
                   help="set up a demo challenge on the synthetic benchmark first (idempotent)")
    s.add_argument("--lease", type=float, default=60.0, help="job lease of the local workers, seconds")
    s.add_argument("--upload-rate", type=int, default=30, help="uploads per token per minute (default 30)")
    s.add_argument("--anonymous-rate", type=int, default=300,
                   help="requests without a token per client address per minute (default 300; 0: no limit)")
    s.add_argument("--no-plots", action="store_true", help="local workers draw no plots")
    s.add_argument("--secure-cookies", action="store_true", help="mark the sign-in cookie Secure (behind HTTPS)")
    s.add_argument("--smtp-host", default=None, help="mail server for token recovery by e-mail (needs --public-url)")
    s.add_argument("--smtp-port", type=int, default=25)
    s.add_argument("--smtp-from", default="boatbench@localhost", help="sender address of recovery mails")
    s.add_argument("--smtp-starttls", action="store_true",
                   help="STARTTLS on the mail connection (login from $BOATBENCH_SMTP_USER/_PASSWORD)")
    s.add_argument("--public-url", default=None, help="the site's address as teams reach it (links in e-mails)")
    s.add_argument("--registration", action="store_true",
                   help="teams may register themselves at /register; the hosts approve them ('admin approve')")
    s.add_argument("--team-storage-mb", type=_mib_or_none, default=1024.0, metavar="MB",
                   help="most MiB of files one team may have stored, over all phases (failed submissions' "
                        "files count until deleted; 'none': no quota; default %(default)s)")
    _limits(s)
    s.set_defaults(func=_serve)

    w = sub.add_parser("worker", help="score queued submissions (run one or more, on any machine)")
    _common(w)
    w.add_argument("--lease", type=float, default=60.0, help="lease seconds; the heartbeat renews it (default 60)")
    w.add_argument("--poll", type=float, default=0.5, help="seconds between looks at an empty queue")
    w.add_argument("--name", default=None, help="worker name shown to the hosts (default host:pid)")
    w.add_argument("--once", action="store_true", help="score what is queued, then exit")
    w.add_argument("--no-plots", action="store_true", help="draw no plots for the result pages")
    w.add_argument("--hold", type=float, default=0.0, help=argparse.SUPPRESS)   # tests: a slow scorer
    _limits(w)
    w.set_defaults(func=_worker)

    a = sub.add_parser("admin", help="hosts' commands (work on the database directly)")
    asub = a.add_subparsers(dest="admin_command", metavar="ACTION")
    a.set_defaults(func=lambda args: (a.print_help(sys.stderr), 2)[1])

    p = asub.add_parser("create-challenge", help="create a challenge")
    _common(p)
    p.add_argument("slug")
    p.add_argument("--title", default=None)
    p.add_argument("--description", default="")
    p.set_defaults(func=_create_challenge)

    p = asub.add_parser("add-phase", help="add a phase (dataset, split, task) to a challenge")
    _common(p)
    p.add_argument("challenge")
    p.add_argument("slug")
    p.add_argument("--title", default=None)
    p.add_argument("--description", default="")
    p.add_argument("--dataset", required=True)
    p.add_argument("--split", required=True)
    p.add_argument("--task", required=True, choices=TASKS)
    p.add_argument("--data-root", default=None, help="the ground truth's data root (default: boatbench's)")
    p.add_argument("--gt", dest="gt_file", default=None, help="ground-truth file (instead of the data root's)")
    p.add_argument("--private", action="store_true", help="leaderboard hidden until 'admin reveal'")
    p.add_argument("--public-gt", action="store_true",
                   help="the ground truth is published (then result pages also draw it: yaw along the tracks)")
    p.add_argument("--rule", choices=("best", "latest"), default="best",
                   help="which submission of a team is ranked (default best)")
    p.add_argument("--max-per-day", type=_opt_int, default=5, help="per team and UTC day, failed ones excluded (default 5)")
    p.add_argument("--max-total", type=_opt_int, default=...,
                   help="per team, failed ones excluded (default: 10 with hidden ground truth, else none)")
    p.add_argument("--max-attempts", type=_opt_int, default=...,
                   help="per team, failed ones included (default: 20 with hidden ground truth, else none)")
    p.add_argument("--min-coverage", type=_percent, default=None, metavar="PCT",
                   help="yaw files predicting fewer than PCT %% of the split's boxes are refused "
                        "(default: 90 with hidden ground truth, else 0)")
    p.add_argument("--decimals", dest="shown_decimals", type=_decimals, default=1,
                   help="decimals of the ranking metrics teams see of hidden ground truth before "
                        "'admin reveal --final' (default 1)")
    p.add_argument("--max-failed-per-day", type=_opt_int, default=5,
                   help="failed uploads per team and UTC day (default 5)")
    p.add_argument("--max-mb", type=_max_mb, default=50.0,
                   help=f"largest upload in MiB, more than 0 and at most {HARD_MAX_MB} (default 50)")
    p.add_argument("--opens", type=_utc_time, default=None, metavar="TIME",
                   help="uploads accepted from this ISO 8601 time on (UTC unless an offset is given)")
    p.add_argument("--private-videos", default=None, metavar="V1,V2",
                   help="split the test set: these videos are the private part (scored, kept hidden until "
                        "'admin reveal --final'); the leaderboard ranks the rest until then")
    p.add_argument("--reveal", choices=("results", "board"), default="results",
                   help="what 'admin reveal' makes public: result pages too (results), or the ranking only (board)")
    p.add_argument("--closes", type=_utc_time, default=None, metavar="TIME",
                   help="uploads refused from this ISO 8601 time on")
    p.add_argument("--show-per-video", action="store_true",
                   help="teams see per-video scores even while the ground truth is hidden (default: aggregates "
                        "only until the results are revealed)")
    p.set_defaults(func=_add_phase)

    p = asub.add_parser("edit-phase", help="change a phase's texts, limits, window, visibility or freeze")
    _common(p)
    p.add_argument("phase", help="phase id or CHALLENGE/PHASE")
    p.add_argument("--title")
    p.add_argument("--description")
    p.add_argument("--rule", choices=("best", "latest"))
    p.add_argument("--max-per-day", type=_opt_int, default=argparse.SUPPRESS)
    p.add_argument("--max-total", type=_opt_int, default=argparse.SUPPRESS)
    p.add_argument("--max-attempts", type=_opt_int, default=argparse.SUPPRESS)
    p.add_argument("--max-failed-per-day", type=_opt_int, default=argparse.SUPPRESS)
    p.add_argument("--min-coverage", type=_percent, default=argparse.SUPPRESS, metavar="PCT")
    p.add_argument("--decimals", dest="shown_decimals", type=_decimals, default=argparse.SUPPRESS)
    p.add_argument("--max-mb", type=_max_mb)
    p.add_argument("--opens", type=_utc_time, metavar="TIME", help="ISO 8601 time, or 'now'")
    p.add_argument("--closes", type=_utc_time, metavar="TIME", help="ISO 8601 time, or 'now' (closes the phase)")
    p.add_argument("--no-window", action="store_true", help="remove the opening and closing times")
    p.add_argument("--freeze", type=_utc_time, metavar="TIME",
                   help="the leaderboard shows only submissions made before TIME ('now': from now on)")
    p.add_argument("--unfreeze", action="store_true")
    p.add_argument("--reveal", choices=("results", "board"), help="what 'admin reveal' makes public")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--public-gt", dest="gt_public", action="store_true", default=None)
    g.add_argument("--hidden-gt", dest="gt_public", action="store_false")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--show-per-video", dest="show_per_video", action="store_true", default=None,
                   help="teams see per-video scores of hidden ground truth")
    g.add_argument("--hide-per-video", dest="show_per_video", action="store_false",
                   help="teams see aggregates only until the results are revealed (the default)")
    p.set_defaults(func=_edit_phase)

    p = asub.add_parser("add-team", help="add a team")
    _common(p)
    p.add_argument("name")
    p.add_argument("--baseline", action="store_true", help="its entries are marked as baselines")
    p.add_argument("--contact", default=None, help="the owner's e-mail address (for token recovery)")
    p.add_argument("--owner", default=None, help="the owner's name (default: the team's name)")
    p.set_defaults(func=_add_team)

    p = asub.add_parser("add-member", help="add a member to a team (prints the member's own token once)")
    _common(p)
    p.add_argument("--team", required=True)
    p.add_argument("--name", required=True)
    p.add_argument("--email", required=True)
    p.set_defaults(func=_add_member)

    p = asub.add_parser("remove-member", help="remove a team member (their tokens stop working at once)")
    _common(p)
    p.add_argument("--team", required=True)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--email", help="the member's e-mail")
    g.add_argument("--member-id", type=int, help="the id 'admin members' shows")
    p.set_defaults(func=_remove_member)

    p = asub.add_parser("members", help="list a team's members")
    _common(p)
    p.add_argument("--team", required=True)
    p.set_defaults(func=_members)

    p = asub.add_parser("approve", help="approve a team that registered itself")
    _common(p)
    p.add_argument("--team", required=True)
    p.set_defaults(func=_approve)

    p = asub.add_parser("token", help="issue a token (printed once; only its hash is stored)")
    _common(p)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--team", help="team name")
    g.add_argument("--admin", action="store_true", help="an admin token (for the HTTP admin API)")
    p.add_argument("--label", default="")
    p.set_defaults(func=_token)

    p = asub.add_parser("revoke", help="withdraw tokens: all of a team's, admin tokens, or one by id")
    _common(p)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--team", help="all tokens of this team")
    g.add_argument("--admin", action="store_true", help="admin tokens (all, or those with --label)")
    g.add_argument("--token-id", type=int, help="one token, by the id 'admin tokens' shows")
    p.add_argument("--label", default=None, help="with --admin: only admin tokens with this label")
    p.set_defaults(func=_revoke)

    p = asub.add_parser("tokens", help="list tokens (ids, roles, labels; never the tokens themselves)")
    _common(p)
    p.set_defaults(func=_tokens)

    p = asub.add_parser("purge", help="delete stored files of submissions that failed long ago")
    _common(p)
    p.add_argument("--retention-days", type=_positive, default=7.0, metavar="D", help="(default 7)")
    p.set_defaults(func=_purge)

    p = asub.add_parser("audit", help="the log of host actions")
    _common(p)
    p.add_argument("--limit", type=int, default=50)
    p.set_defaults(func=_audit)

    p = asub.add_parser("reveal", help="make a phase's leaderboard public (or --hide it again)")
    _common(p)
    p.add_argument("phase", help="phase id or CHALLENGE/PHASE")
    p.add_argument("--hide", action="store_true")
    p.add_argument("--final", action="store_true",
                   help="also rank on the private part of a split test set (the end of the challenge)")
    p.set_defaults(func=_reveal)

    p = asub.add_parser("rescore", help="queue every submission of a phase again (after a ground-truth fix)")
    _common(p)
    p.add_argument("phase", help="phase id or CHALLENGE/PHASE")
    p.set_defaults(func=_rescore)

    p = asub.add_parser("submit", help="add a submission for a team without limits (baselines)")
    _common(p)
    p.add_argument("phase", help="phase id or CHALLENGE/PHASE")
    p.add_argument("--team", required=True)
    p.add_argument("file")
    p.set_defaults(func=_admin_submit)

    p = asub.add_parser("list", help="challenges, phases, teams and the queue")
    _common(p)
    p.set_defaults(func=_list)

    p = asub.add_parser("migrate", help="bring the database schema up to date (serve and worker do it too)")
    _common(p)
    p.set_defaults(func=_migrate)


# ---- plumbing --------------------------------------------------------------------------------

def _locations(args) -> tuple[str, str]:
    from boatbench.leaderboard import db

    url = args.db or os.environ.get("BOATBENCH_LEADERBOARD_DB") or db.default_url()
    storage = args.storage or os.environ.get("BOATBENCH_LEADERBOARD_STORAGE")
    if storage is None:
        if url.startswith("sqlite:///") and args.db:
            storage = os.path.join(os.path.dirname(os.path.abspath(url[len("sqlite:///"):])) or ".", "files")
        else:
            storage = str(db.default_home() / "files")
    return url, storage


def _board(args):
    from boatbench.leaderboard.service import Board

    url, storage = _locations(args)
    try:
        return Board(url, storage)
    except Exception as exc:  # noqa: BLE001 - a wrong URL or an unreachable server is the user's input
        if exc.__class__.__module__.startswith(("sqlalchemy", "psycopg")):
            raise InputError(f"cannot open the database: {str(exc).splitlines()[0]}", pointer="--db") from None
        raise


def _guard(fn):
    """Turn the service's refusals into input errors (the service is imported only when called)."""

    def wrapper(args):
        from boatbench.leaderboard.service import ServiceError

        try:
            return fn(args)
        except ServiceError as exc:
            raise InputError(str(exc)) from None
    return wrapper


@_guard
def _create_challenge(args) -> int:
    b = _board(args)
    cid = b.create_challenge(args.slug, args.title or args.slug, args.description)
    b.record("cli", "create-challenge", challenge=args.slug, title=args.title or args.slug)
    print(f"challenge {args.slug} (id {cid})")
    return 0


@_guard
def _add_phase(args) -> int:
    b = _board(args)
    pid = b.add_phase(args.challenge, args.slug, dataset=args.dataset, split=args.split, task=args.task,
                      title=args.title, description=args.description, public=not args.private, rule=args.rule,
                      max_per_day=args.max_per_day, max_total=args.max_total, max_attempts=args.max_attempts,
                      max_failed_per_day=args.max_failed_per_day, max_bytes=int(args.max_mb * (1 << 20)),
                      data_root=args.data_root, gt_file=args.gt_file, opens_at=args.opens, closes_at=args.closes,
                      gt_public=args.public_gt, check_gt=True, reveal=args.reveal,
                      show_per_video=args.show_per_video, min_coverage=args.min_coverage,
                      shown_decimals=args.shown_decimals,
                      private_videos=[v for v in (args.private_videos or "").split(",") if v.strip()] or None)
    b.record("cli", "add-phase", phase=pid, challenge=args.challenge, slug=args.slug)
    print(f"phase {args.challenge}/{args.slug} (id {pid})")
    return 0


@_guard
def _edit_phase(args) -> int:
    b = _board(args)
    ph = b.find_phase(args.phase)
    changes = {k: getattr(args, k) for k in ("title", "description", "rule", "reveal") if getattr(args, k) is not None}
    for k in ("max_per_day", "max_total", "max_attempts", "max_failed_per_day", "min_coverage", "shown_decimals"):
        if hasattr(args, k):
            changes[k] = getattr(args, k)
    if args.max_mb is not None:
        changes["max_bytes"] = int(args.max_mb * (1 << 20))
    if args.no_window:
        changes.update(opens_at=None, closes_at=None)
    if args.opens is not None:
        changes["opens_at"] = args.opens
    if args.closes is not None:
        changes["closes_at"] = args.closes
    if args.freeze is not None:
        changes["frozen_at"] = args.freeze
    if args.unfreeze:
        changes["frozen_at"] = None
    if args.gt_public is not None:
        changes["gt_public"] = args.gt_public
    if args.show_per_video is not None:
        changes["show_per_video"] = args.show_per_video
    if not changes:
        raise InputError("nothing to change (give at least one option; see --help)")
    from boatbench.leaderboard.times import readable

    new = b.edit_phase(ph.id, **changes)
    b.record("cli", "edit-phase", phase=ph.id, **changes)
    shown = readable({k: getattr(new, k) for k in sorted(changes)})
    print(f"phase {ph.id} changed: " + ", ".join(f"{k} {'none' if v is None else v}" for k, v in shown.items()))
    return 0


@_guard
def _add_team(args) -> int:
    b = _board(args)
    tid = b.add_team(args.name, baseline=args.baseline, contact=args.contact, owner=args.owner)
    b.record("cli", "add-team", team=args.name, baseline=args.baseline)
    print(f"team {args.name} (id {tid})")
    return 0


@_guard
def _add_member(args) -> int:
    b = _board(args)
    mid, tok = b.add_member(args.team, args.name, args.email)
    b.record("cli", "add-member", team=args.team, member=args.name, email=args.email, member_id=mid)
    print(f"member {args.name} of {args.team} (id {mid}); their token, shown once:")
    print(tok)
    return 0


@_guard
def _remove_member(args) -> int:
    b = _board(args)
    m = b.remove_member(args.team, args.member_id if args.member_id is not None else args.email)
    b.record("cli", "remove-member", team=args.team, member=m.name, email=m.email, member_id=m.id)
    print(f"member {m.name} ({m.email}) removed from {args.team}; their tokens are revoked")
    return 0


@_guard
def _members(args) -> int:
    b = _board(args)
    for m in b.members(b.team(args.team).id, removed=True):
        state = "removed" if m.removed_at is not None else ("owner" if m.owner else "member")
        print(f"member {m.id} {m.name} <{m.email}>: {state}")
    return 0


@_guard
def _approve(args) -> int:
    b = _board(args)
    b.approve_team(args.team)
    b.record("cli", "approve", team=args.team)
    print(f"team {args.team} approved")
    return 0


@_guard
def _token(args) -> int:
    b = _board(args)
    tok = b.issue_token(None if args.admin else args.team, admin=args.admin, label=args.label)
    b.record("cli", "token", team=args.team, admin=args.admin, label=args.label)
    print(tok)
    return 0


@_guard
def _revoke(args) -> int:
    b = _board(args)
    if args.label is not None and not args.admin:
        raise InputError("--label goes with --admin", pointer="--label")
    if args.team is not None:
        n, what = b.revoke_tokens(args.team), f"tokens of {args.team}"
    elif args.admin:
        n, what = b.revoke_admin_tokens(args.label), "admin tokens" + (f" labelled {args.label!r}" if args.label else "")
    else:
        b.revoke_token_id(args.token_id)
        n, what = 1, f"token (id {args.token_id})"
    b.record("cli", "revoke", team=args.team, admin=args.admin, label=args.label, token_id=args.token_id, count=n)
    print(f"{n} {what} revoked")
    return 0


@_guard
def _tokens(args) -> int:
    import time

    for t in _board(args).token_list():
        state = "revoked " + time.strftime("%Y-%m-%d", time.gmtime(t.revoked_at)) if t.revoked_at else "active"
        print(f"token {t.id} {t.role}{' ' + t.team if t.team else ''}{' (' + t.member + ')' if t.member else ''}"
              f"{' label ' + repr(t.label) if t.label else ''}: {state}")
    return 0


@_guard
def _purge(args) -> int:
    b = _board(args)
    n = b.purge_failed_files(args.retention_days * 86400.0)
    b.record("cli", "purge", retention_days=args.retention_days, count=n)
    print(f"deleted the stored files of {n} failed submissions")
    return 0


@_guard
def _audit(args) -> int:
    import time

    from boatbench.leaderboard.times import readable_detail

    for r in _board(args).audit_log(args.limit):
        print(f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime(r.at))} {r.actor} {r.action}: {readable_detail(r.detail)}")
    return 0


@_guard
def _reveal(args) -> int:
    b = _board(args)
    ph = b.find_phase(args.phase)
    if args.final and args.hide:
        raise InputError("--final reveals; it cannot go with --hide", pointer="--final")
    b.set_public(ph.id, not args.hide)
    if args.final or args.hide:
        b.edit_phase(ph.id, final=bool(args.final))
    b.record("cli", "hide" if args.hide else "reveal", phase=ph.id, final=args.final)
    print(f"phase {ph.id} leaderboard {'hidden' if args.hide else 'public'}"
          f"{', ranked on the private part' if args.final else ''}")
    return 0


@_guard
def _rescore(args) -> int:
    b = _board(args)
    ph = b.find_phase(args.phase)
    n = b.rescore(ph.id)
    b.record("cli", "rescore", phase=ph.id, queued=n)
    print(f"phase {ph.id}: {n} submissions queued again")
    return 0


@_guard
def _admin_submit(args) -> int:
    from pathlib import Path

    b = _board(args)
    ph = b.find_phase(args.phase)
    p = Path(args.file)
    if not p.is_file():
        raise InputError("no such file", file=args.file)
    with open(p, "rb") as fh:
        sid = b.submit(ph.id, b.team(args.team).id, p.name, fh, by_host=True)
    b.record("cli", "submit", phase=ph.id, team=args.team, submission=sid)
    print(f"submission {sid} queued")
    return 0


@_guard
def _list(args) -> int:
    from boatbench.leaderboard.service import fmt_utc

    b = _board(args)
    for ch in b.challenges():
        print(f"challenge {ch.slug}: {ch.title}")
        for ph in b.phases(ch.id):
            window = "".join(f" {w} {fmt_utc(t)}" for w, t in (("opens", ph.opens_at), ("closes", ph.closes_at),
                                                               ("frozen", ph.frozen_at)) if t is not None)
            limits = ", ".join(f"{name} {'none' if v is None else v}" for name, v in (
                ("per day", ph.max_per_day), ("total", ph.max_total), ("attempts", ph.max_attempts),
                ("failed per day", ph.max_failed_per_day)))
            split = ""
            if ph.private_videos:
                split = (f"; split test set, private part {', '.join(ph.private_videos)}, "
                         f"{'final (ranked on the private part)' if ph.final else 'not final (ranked on the public part)'}")
            print(f"  phase {ph.id} {ch.slug}/{ph.slug}: {ph.dataset}/{ph.split} task {ph.task} "
                  f"{'public' if ph.public else 'private'} rule {ph.rule}, reveal {ph.reveal},"
                  f"{' ground-truth public' if ph.gt_public else ' ground-truth hidden'}"
                  f"{' per-video shown' if ph.show_per_video else ''}{window}; limits {limits}, "
                  f"files up to {ph.max_bytes / (1 << 20):g} MiB; scoring version {ph.score_version}{split}")
    for t in b.teams():
        print(f"team {t.id} {t.name}{' (baseline)' if t.baseline else ''}"
              f"{'' if t.approved else ' (awaiting approval, ' + (t.contact or '') + ')'}"
              f"{' contact ' + t.contact if t.contact and t.approved else ''}, {len(b.members(t.id))} member(s)")
    print("queue: " + ", ".join(f"{k} {v}" for k, v in sorted(b.counts().items())) if b.counts() else "queue: empty")
    return 0


def _migrate(args) -> int:
    from boatbench.leaderboard import db

    b = _board(args)
    print(f"schema at revision {db.current_revision(b.engine)}")
    return 0


def _worker(args) -> int:
    from boatbench.leaderboard.worker import run_worker

    _board(args).close()              # a clear error line when the database cannot be opened
    url, storage = _locations(args)
    name = args.name or os.environ.get("BOATBENCH_WORKER_NAME")
    run_worker(url, storage, name=name, lease_s=args.lease, poll_s=args.poll, hold_s=args.hold,
               exit_when_idle=args.once, make_plots=not args.no_plots, **_limit_kwargs(args))
    return 0


def _serve(args) -> int:
    from boatbench.leaderboard.app import Settings
    from boatbench.leaderboard.server import serve

    from pathlib import Path

    from boatbench.leaderboard import db

    if args.demo and not (args.db or os.environ.get("BOATBENCH_LEADERBOARD_DB")):
        # The demo keeps its own database, beside (not inside) a real challenge's.
        home = db.default_home() / "demo"
        args.db = db.default_url(home)
        args.storage = args.storage or str(home / "files")
    url, storage = _locations(args)
    workers = args.workers if args.workers is not None else min(2, os.cpu_count() or 1)
    board = _board(args)
    if args.demo:
        from boatbench.leaderboard.demo import setup_demo

        home = Path(storage).parent
        info = setup_demo(board, home, notice=lambda m: print(m, file=sys.stderr, flush=True))
        for line in info["lines"]:
            print(line, flush=True)
    smtp = None
    if args.smtp_host:
        from boatbench.leaderboard.mail import SmtpSettings

        if not args.public_url:
            raise InputError("--smtp-host needs --public-url (the address the mailed links point to)",
                             pointer="--public-url")
        smtp = SmtpSettings(args.smtp_host, args.smtp_port, args.smtp_from, args.smtp_starttls)
    quota = None if args.team_storage_mb is None else int(args.team_storage_mb * (1 << 20))
    settings = Settings(url=url, storage=storage, upload_rate=args.upload_rate, anonymous_rate=args.anonymous_rate,
                        secure_cookies=args.secure_cookies,
                        registration=args.registration, smtp=smtp, public_url=args.public_url,
                        team_storage_bytes=quota)
    try:
        serve(settings, host=args.host, port=args.port, workers=workers,
              worker_args=["--lease", str(args.lease), "--job-timeout", str(args.job_timeout),
                           "--job-memory-mb", str(args.job_memory_mb), "--retention-days", str(args.retention_days),
                           "--max-pending-plots", str(args.max_pending_plots)]
                          + (["--no-plots"] if args.no_plots else []), board=board,
              announce=lambda m: print(m, flush=True))
    except OSError as exc:
        raise InputError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}", pointer="--port") from None
    return 0
