"""The scoring queue: submissions are the jobs, claimed with a lease.

A worker claims the oldest job that is ``queued`` or ``running`` with an expired lease, in one
transaction (``SELECT ... FOR UPDATE SKIP LOCKED`` on PostgreSQL, ``BEGIN IMMEDIATE`` on SQLite),
and gets a fresh random lease token. Heartbeats and the final result write are conditional on
that token, so a worker whose lease was taken over can neither extend it nor write a result:
every submission is scored exactly once per scoring version.
"""

from __future__ import annotations

import secrets
import time
from dataclasses import dataclass

from sqlalchemy import and_, or_, select, update

from boatbench.leaderboard import db
from boatbench.leaderboard.tables import phases, submissions

DEFAULT_LEASE_S = 60.0
MAX_TRIES = 3


@dataclass(frozen=True)
class Job:
    submission_id: int
    lease_token: str
    sha256: str
    filename: str
    kind: str
    attempt: int
    dataset: str
    split: str
    task: str
    data_root: str | None
    gt_file: str | None
    score_version: int = 1
    gt_public: bool = False
    private_videos: tuple = ()
    min_coverage: float = 0.0       # the phase's coverage rule (share of the split's boxes)


def _claimable(now: float):
    s = submissions.c
    return or_(s.status == "queued", and_(s.status == "running", s.lease_expires < now))


def claim(engine, worker: str, lease_s: float = DEFAULT_LEASE_S, max_tries: int = MAX_TRIES) -> Job | None:
    """Take the next job, or None when there is none."""
    s = submissions.c
    with db.write(engine) as c:
        now = time.time()
        # A job whose lease ran out max_tries times is given up (the scorer keeps crashing or hanging).
        c.execute(update(submissions)
                  .where(s.status == "running", s.lease_expires < now, s.attempts >= max_tries)
                  .values(status="failed", lease_token=None, lease_expires=None, finished_at=now,
                          error=[f"scoring did not finish in {max_tries} tries (the scorer "
                                 "crashed or ran out of time); the hosts can re-score it"],
                          internal_error=f"internal error: {max_tries} leases ran out without a result "
                                         "(the workers that took it died or stalled; see their logs)"))
        row = c.execute(select(s.id).where(_claimable(now)).order_by(s.id).limit(1)
                        .with_for_update(skip_locked=True)).first()
        if row is None:
            return None
        token = secrets.token_hex(16)
        done = c.execute(update(submissions).where(s.id == row.id, _claimable(now)).values(
            status="running", lease_token=token, lease_expires=now + lease_s, worker=worker[:100],
            attempts=s.attempts + 1, started_at=now)).rowcount
        if done != 1:
            return None
        r = c.execute(select(submissions, phases.c.dataset, phases.c.split, phases.c.task,
                             phases.c.data_root, phases.c.gt_file, phases.c.gt_public,
                             phases.c.private_videos, phases.c.min_coverage)
                      .join(phases, phases.c.id == s.phase_id).where(s.id == row.id)).first()
    return Job(r.id, token, r.sha256, r.filename, r.kind, r.attempts, r.dataset, r.split, r.task,
               r.data_root, r.gt_file, r.score_version, bool(r.gt_public),
               tuple(r.private_videos or ()), float(r.min_coverage or 0.0))


def _mine(job: Job):
    s = submissions.c
    return and_(s.id == job.submission_id, s.lease_token == job.lease_token, s.status == "running")


def heartbeat(engine, job: Job, lease_s: float = DEFAULT_LEASE_S) -> bool:
    """Extend the lease; False when the job is no longer this worker's."""
    with db.write(engine) as c:
        return c.execute(update(submissions).where(_mine(job))
                         .values(lease_expires=time.time() + lease_s)).rowcount == 1


def finish(engine, job: Job, results: dict, metrics: dict, plots: dict, method: str = "",
           private: tuple[dict, dict] | None = None, scores_files: tuple = (None, None)) -> bool:
    """Write the result if the lease is still ours; True when written. ``private``: the private
    part's ``(results, metrics)`` of a split phase (``results``/``metrics`` are the public part's).
    ``scores_files``: the file-store names of the (public, private) per-video scores."""
    s = submissions.c
    with db.write(engine) as c:
        return c.execute(update(submissions).where(_mine(job)).values(
            private_results=private[0] if private else None,
            private_metrics=private[1] if private else None,
            scores_file=scores_files[0], private_scores_file=scores_files[1],
            status="finished", results=results, metrics=metrics,
            plots=plots, method=method[:200], error=None, internal_error=None,
            lease_token=None, lease_expires=None, finished_at=time.time(),
            scored_count=s.scored_count + 1)).rowcount == 1


def fail(engine, job: Job, lines: list[str], internal: str | None = None) -> bool:
    """Mark the job failed with the lines the team sees; True when written."""
    with db.write(engine) as c:
        return c.execute(update(submissions).where(_mine(job)).values(
            status="failed", error=list(lines), internal_error=internal, lease_token=None,
            lease_expires=None, finished_at=time.time())).rowcount == 1


def attach_plots(engine, job: Job, plots: dict) -> bool:
    """Add plots drawn after the result was written (only to that same scoring of the job)."""
    s = submissions.c
    with db.write(engine) as c:
        return c.execute(update(submissions).where(
            s.id == job.submission_id, s.score_version == job.score_version, s.status == "finished")
            .values(plots=plots)).rowcount == 1
