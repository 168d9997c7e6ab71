"""Submissions and their quotas: upload checks, the phase's window and limits, the team's storage
quota, the team's choice of its ranked submission, re-scoring, retention of failed files, and
the listings. Scoring is the workers' (:mod:`~boatbench.leaderboard.worker`)."""

from __future__ import annotations

import calendar
import io
import time
from typing import BinaryIO

from sqlalchemy import and_, func, insert, select, update
from sqlalchemy.engine import Connection, Row

from boatbench.leaderboard.security import UploadRejected, check_json_start, check_zip, display_filename, sniff_kind
from boatbench.leaderboard.services.challenges import fmt_utc, phase_row
from boatbench.leaderboard.services.errors import LimitReached, NotFound, ServiceError
from boatbench.leaderboard.services.store import Store, now as _now
from boatbench.leaderboard.tables import members, phases, submissions, teams

STATUSES = ("queued", "running", "finished", "failed")


def storage_refusal(used: int, quota: int, size: int | None = None) -> str:
    """The line that refuses an upload over the team's storage quota (sizes in bytes, shown in MiB)."""
    mib = 1 << 20
    what = f"this upload ({size / mib:.1f} MiB)" if size is not None else "this upload"
    return (f"storage quota: your team stores {used / mib:.1f} MiB of its {quota / mib:.1f} MiB; {what} would "
            "go over it (failed submissions' files count until the service deletes them after its retention "
            "period; ask the hosts to remove old files)")


def utc_day_start(t: float) -> float:
    """Start (00:00 UTC) of the day holding ``t``: the per-day limit resets then."""
    g = time.gmtime(t)
    return float(calendar.timegm((g.tm_year, g.tm_mon, g.tm_mday, 0, 0, 0)))


class Submissions:
    """Submissions in the shared :class:`~boatbench.leaderboard.services.store.Store` (their files
    in its file store)."""

    def __init__(self, store: Store):
        self.store = store

    def submit(self, phase_id: int, team_id: int, filename: str | None, data: bytes | BinaryIO, *,
               by_host: bool = False, member_id: int | None = None, storage_quota: int | None = None) -> int:
        """Check an upload, store it and queue it; raises :class:`ServiceError` when refused.

        ``data`` is the bytes or a seekable file (read in chunks: a large upload is never whole in
        memory). Everything that can be refused without scoring is refused before the file is
        stored. ``by_host`` ('admin submit'): outside the team's limits, window and storage quota,
        and not counted against them later. ``member_id``: the team member who uploads;
        ``storage_quota``: the most bytes the team may have stored (:meth:`team_storage`)."""
        with self.store.read() as c:
            ph = phase_row(c, phase_id)
        src = io.BytesIO(data) if isinstance(data, (bytes, bytearray)) else data
        src.seek(0, io.SEEK_END)
        size = src.tell()
        src.seek(0)
        if size > ph.max_bytes:
            raise ServiceError(f"file is {size} bytes (expected at most {ph.max_bytes})", 413)
        if not size:
            raise ServiceError("file is empty (expected a submission JSON or a zip of MOT text files)")
        head = src.read(4096)
        src.seek(0)
        kind = sniff_kind(head)
        now = _now()
        if not by_host:
            self._check_window(ph, now)
            with self.store.read() as c:     # refuse early, before storing anything
                self._check_limits(c, ph, team_id, now)
                self._check_storage(c, team_id, storage_quota, size)
        try:
            if kind == "zip":
                check_zip(src, max_uncompressed=max(ph.max_bytes * 20, 1 << 26))
            else:
                check_json_start(head)
        except UploadRejected as exc:
            raise ServiceError(str(exc)) from None
        src.seek(0)
        sha, stored = self.store.files.put_file(src)
        try:
            with self.store.write() as c:
                # Serialises one team's uploads on PostgreSQL (SQLite's BEGIN IMMEDIATE does it anyway).
                c.execute(select(teams.c.id).where(teams.c.id == team_id).with_for_update()).first()
                if not by_host:
                    self._check_limits(c, ph, team_id, now)
                    self._check_storage(c, team_id, storage_quota, size)
                return c.execute(insert(submissions).values(
                    phase_id=phase_id, team_id=team_id, member_id=member_id, created_at=now,
                    filename=display_filename(filename),
                    sha256=sha, size=stored, kind=kind, method="", status="queued", attempts=0,
                    scored_count=0, score_version=ph.score_version, by_host=by_host)).inserted_primary_key[0]
        except ServiceError:
            self._drop_unreferenced(sha)
            raise

    def check_can_submit(self, ph: Row, team_id: int, storage_quota: int | None = None) -> tuple[int, int] | None:
        """Refuse now what :meth:`submit` would refuse for the phase's window and the team's limits;
        with a storage quota, ``(bytes the team stores, largest upload that may still be accepted)``.
        None: no quota."""
        now = _now()
        self._check_window(ph, now)
        with self.store.read() as c:
            self._check_limits(c, ph, team_id, now)
            if storage_quota is None:
                return None
            used = self._team_storage(c, team_id)
            room = storage_quota - used
        if room <= 0:
            raise ServiceError(storage_refusal(used, storage_quota), 413)
        return used, room

    @staticmethod
    def _counted(s):
        """The submissions whose files count against their team's quota."""
        return and_(s.by_host.is_(False), s.file_deleted_at.is_(None))

    @classmethod
    def _team_storage(cls, c: Connection, team_id: int) -> int:
        s = submissions.c
        return int(c.execute(select(func.coalesce(func.sum(s.size), 0))
                             .where(s.team_id == team_id, cls._counted(s))).scalar_one())

    def team_storage(self, team_id: int) -> int:
        """Bytes a team's uploads count against its quota: every upload, the same file uploaded again
        included (each one is a stored submission with its own results); its failed submissions'
        until their files are deleted; not the hosts' submissions for it."""
        with self.store.read() as c:
            return self._team_storage(c, team_id)

    def _check_storage(self, c: Connection, team_id: int, quota: int | None, size: int) -> None:
        """The quota's one rule: an upload is accepted when the team's stored bytes plus its size
        are at most the quota."""
        if quota is None:
            return
        used = self._team_storage(c, team_id)
        if used + size > quota:
            raise ServiceError(storage_refusal(used, quota, size), 413)

    def _drop_unreferenced(self, sha: str) -> None:
        with self.store.read() as c:
            used = c.execute(select(func.count()).where(submissions.c.sha256 == sha,
                                                        submissions.c.file_deleted_at.is_(None))).scalar_one()
        if not used:
            self.store.files.delete(sha)

    @staticmethod
    def _check_window(ph: Row, now: float) -> None:
        if ph.opens_at is not None and now < ph.opens_at:
            raise ServiceError(f"this phase opens at {fmt_utc(ph.opens_at)}", 403)
        if ph.closes_at is not None and now >= ph.closes_at:
            raise ServiceError(f"this phase closed at {fmt_utc(ph.closes_at)}", 403)

    def _check_limits(self, c: Connection, ph: Row, team_id: int, now: float) -> None:
        base = and_(submissions.c.phase_id == ph.id, submissions.c.team_id == team_id,
                    submissions.c.by_host.is_(False))
        counted = and_(base, submissions.c.status != "failed")
        today = submissions.c.created_at >= utc_day_start(now)
        if ph.max_attempts is not None:
            n = c.execute(select(func.count()).where(base)).scalar_one()
            if n >= ph.max_attempts:
                raise LimitReached(f"limit reached: {n} of {ph.max_attempts} uploads in this phase "
                                   "(failed ones included)")
        if ph.max_total is not None:
            n = c.execute(select(func.count()).where(counted)).scalar_one()
            if n >= ph.max_total:
                raise LimitReached(f"limit reached: {n} of {ph.max_total} submissions in this phase")
        if ph.max_per_day is not None:
            n = c.execute(select(func.count()).where(counted, today)).scalar_one()
            if n >= ph.max_per_day:
                raise LimitReached(f"limit reached: {n} of {ph.max_per_day} submissions today "
                                   "(the day ends at 00:00 UTC; failed ones do not count)")
        if ph.max_failed_per_day is not None:
            n = c.execute(select(func.count()).where(base, today, submissions.c.status == "failed")).scalar_one()
            if n >= ph.max_failed_per_day:
                raise LimitReached(f"limit reached: {n} of {ph.max_failed_per_day} failed uploads today "
                                   "(the day ends at 00:00 UTC; check files with 'boatbench validate' first)")

    def select(self, sub_id: int, team_id: int) -> None:
        """The team's choice: rank this finished submission of theirs (instead of the phase's
        best/latest rule) until they choose another. Refused once the phase has closed."""
        s = submissions.c
        with self.store.write() as c:
            row = c.execute(select(submissions).where(s.id == sub_id)).first()
            if row is None or row.team_id != team_id:
                raise NotFound(f"no submission {sub_id} of your team")
            ph = c.execute(select(phases).where(phases.c.id == row.phase_id)).first()
            if ph.closes_at is not None and _now() >= ph.closes_at:
                raise ServiceError(f"this phase closed at {fmt_utc(ph.closes_at)}; the choice is final", 403)
            if row.status != "finished":
                raise ServiceError(f"submission {sub_id} is {row.status}; only a scored one can be chosen", 409)
            c.execute(update(submissions).where(s.phase_id == row.phase_id, s.team_id == team_id)
                      .values(selected=s.id == sub_id))

    def rescore(self, phase_id: int) -> int:
        """Queue every submission of the phase again (after a ground-truth fix); returns how many."""
        with self.store.write() as c:
            ph = c.execute(select(phases).where(phases.c.id == phase_id).with_for_update()).first()
            if ph is None:
                raise NotFound(f"no phase {phase_id}")
            version = ph.score_version + 1
            c.execute(update(phases).where(phases.c.id == phase_id).values(score_version=version))
            return c.execute(update(submissions).where(submissions.c.phase_id == phase_id).values(
                private_results=None, private_metrics=None,
                status="queued", lease_token=None, lease_expires=None, worker=None, attempts=0, scored_count=0,
                results=None, metrics=None, plots=None, error=None, internal_error=None,
                started_at=None, finished_at=None, score_version=version)).rowcount

    def purge_failed_files(self, retention_s: float, now: float | None = None) -> int:
        """Delete the stored files of submissions that failed more than ``retention_s`` ago (a file
        another kept submission shares stays); returns how many submissions lost their file."""
        now = _now() if now is None else now
        s = submissions.c
        with self.store.write() as c:
            rows = list(c.execute(select(s.id, s.sha256).where(
                s.status == "failed", s.file_deleted_at.is_(None), s.finished_at < now - retention_s)))
            if rows:
                c.execute(update(submissions).where(s.id.in_([r.id for r in rows])).values(file_deleted_at=now))
            shas = {r.sha256 for r in rows}
            kept = {r.sha256 for r in c.execute(select(s.sha256).where(s.sha256.in_(shas),
                                                                      s.file_deleted_at.is_(None)))} if shas else set()
        for sha in shas - kept:
            self.store.files.delete(sha)
        return len(rows)

    def usage(self, phase_id: int, team_id: int) -> dict:
        """How much of each limit a team has used in a phase."""
        with self.store.read() as c:
            ph = phase_row(c, phase_id)
        base = and_(submissions.c.phase_id == ph.id, submissions.c.team_id == team_id,
                    submissions.c.by_host.is_(False))
        counted = and_(base, submissions.c.status != "failed")
        today = submissions.c.created_at >= utc_day_start(_now())
        with self.store.read() as c:
            return {
                "today": c.execute(select(func.count()).where(counted, today)).scalar_one(),
                "total": c.execute(select(func.count()).where(counted)).scalar_one(),
                "attempts": c.execute(select(func.count()).where(base)).scalar_one(),
                "failed_today": c.execute(select(func.count()).where(base, today, submissions.c.status == "failed")).scalar_one(),
                "max_per_day": ph.max_per_day, "max_total": ph.max_total, "max_attempts": ph.max_attempts,
                "max_failed_per_day": ph.max_failed_per_day,
            }

    def submission(self, sub_id: int) -> Row:
        with self.store.read() as c:
            row = c.execute(select(submissions, teams.c.name.label("team_name"), teams.c.baseline,
                                   members.c.name.label("member_name"))
                            .join(teams, teams.c.id == submissions.c.team_id)
                            .outerjoin(members, members.c.id == submissions.c.member_id)
                            .where(submissions.c.id == sub_id)).first()
        if row is None:
            raise NotFound(f"no submission {sub_id}")
        return row

    def submissions(self, phase_id: int | None = None, team_id: int | None = None, limit: int = 200) -> list[Row]:
        q = (select(submissions.c.id, submissions.c.phase_id, submissions.c.team_id, submissions.c.created_at,
                    submissions.c.filename, submissions.c.status, submissions.c.method, submissions.c.metrics,
                    submissions.c.attempts, submissions.c.scored_count, submissions.c.error,
                    submissions.c.size, submissions.c.file_deleted_at,
                    teams.c.name.label("team_name"), members.c.name.label("member_name"))
             .join(teams, teams.c.id == submissions.c.team_id)
             .outerjoin(members, members.c.id == submissions.c.member_id)
             .order_by(submissions.c.id.desc()).limit(limit))
        if phase_id is not None:
            q = q.where(submissions.c.phase_id == phase_id)
        if team_id is not None:
            q = q.where(submissions.c.team_id == team_id)
        with self.store.read() as c:
            return list(c.execute(q))

    def counts(self) -> dict[str, int]:
        with self.store.read() as c:
            rows = c.execute(select(submissions.c.status, func.count()).group_by(submissions.c.status))
            return {s: n for s, n in rows}

