"""The challenge service: challenges, phases, teams, tokens, submissions and the leaderboard.

:class:`Board` is the one object the web app, the workers and the admin commands share. It owns
a database engine and a :class:`~boatbench.leaderboard.storage.BlobStore`; it never scores (that
is :mod:`boatbench.leaderboard.worker`'s job) and never prints.
"""

from __future__ import annotations

import calendar
import io
import secrets
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from sqlalchemy import and_, func, insert, or_, select, update

from boatbench.leaderboard import db, ranking, visibility
from boatbench.leaderboard.names import NameRefused, check_display_name, name_key
from boatbench.leaderboard.security import (UploadRejected, check_json_start, check_zip, display_filename,
                                            hash_token, new_token, sniff_kind, token_matches)
from boatbench.leaderboard.storage import BlobStore
from boatbench.leaderboard.uncertainty import SeparationCache, interval_of
from boatbench.leaderboard.tables import audit, challenges, members, phases, recoveries, submissions, teams, tokens
from boatbench.records import TASKS

RULES = ("best", "latest")
STATUSES = ("queued", "running", "finished", "failed")
# The largest upload a phase may allow (MiB << 20); the web's request-body limit is a little above.
HARD_MAX_BYTES = 200 << 20
DEFAULT_MAX_FAILED_PER_DAY = 5
# The guard of hidden ground truth (docs/leaderboard.md, "Probing"): a phase whose ground truth is
# hidden gets these defaults unless the hosts give others.
HIDDEN_GT_MAX_TOTAL = 10          # scored submissions per team
HIDDEN_GT_MAX_ATTEMPTS = 20       # all uploads per team, failed ones included
HIDDEN_GT_MIN_COVERAGE = 0.9      # share of the split's boxes a yaw file must predict
DEFAULT_SHOWN_DECIMALS = 1        # of the ranking metrics teams see before the final reveal
MAX_SHOWN_DECIMALS = 6
# Phase settings `edit_phase` may change.
REVEALS = ("results", "board")
EDITABLE = ("title", "description", "public", "final", "reveal", "gt_public", "rule", "max_per_day", "max_total", "max_attempts",
            "max_failed_per_day", "max_bytes", "opens_at", "closes_at", "frozen_at", "show_per_video",
            "min_coverage", "shown_decimals")
_EMAIL = re.compile(r"^[^@\s]{1,100}@[^@\s]{1,100}$")
_SLUG = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


class ServiceError(Exception):
    """A refused request; ``status`` is the HTTP status the web layer answers with."""

    status = 400

    def __init__(self, message: str, status: int | None = None):
        super().__init__(message)
        if status is not None:
            self.status = status


class NotFound(ServiceError):
    status = 404


class LimitReached(ServiceError):
    status = 429


@dataclass(frozen=True)
class Principal:
    """Who a token belongs to."""

    token_id: int
    admin: bool
    team_id: int | None
    team_name: str | None
    pending: bool = False       # the team registered itself and awaits the hosts' approval
    member_id: int | None = None     # the team member the token belongs to (None: admin)
    member_name: str | None = None
    owner: bool = False              # the member is the team's owner (invites and removes members)


def _now() -> float:
    return time.time()


def storage_refusal(used: int, quota: int, size: int | None = None) -> str:
    """The line that refuses an upload over the team's storage quota (sizes in bytes, shown in MiB)."""
    mib = 1 << 20
    what = f"this upload ({size / mib:.1f} MiB)" if size is not None else "this upload"
    return (f"storage quota: your team stores {used / mib:.1f} MiB of its {quota / mib:.1f} MiB; {what} would "
            "go over it (failed submissions' files count until the service deletes them after its retention "
            "period; ask the hosts to remove old files)")


def _check_name(name: str | None, what: str) -> str:
    """A displayed name: 1 to 100 characters, none of them invisible or reordering."""
    name = (name or "").strip()
    if not name or len(name) > 100:
        raise ServiceError(f"{what}: expected 1 to 100 characters")
    try:
        return check_display_name(name, what)
    except NameRefused as exc:
        raise ServiceError(str(exc)) from None


def _check_email(email: str, what: str = "e-mail") -> str:
    email = (email or "").strip()
    if not _EMAIL.match(email):
        raise ServiceError(f"{what}: expected an e-mail address (name@host)")
    return email


def utc_day_start(t: float) -> float:
    """Start (00:00 UTC) of the day holding ``t``: the per-day limit resets then."""
    g = time.gmtime(t)
    return float(calendar.timegm((g.tm_year, g.tm_mon, g.tm_mday, 0, 0, 0)))


def _check_max_bytes(max_bytes: int) -> int:
    if not isinstance(max_bytes, int) or max_bytes < 1:
        raise ServiceError(f"largest upload: expected a positive size, got {max_bytes} bytes")
    if max_bytes > HARD_MAX_BYTES:
        raise ServiceError(f"largest upload: {max_bytes / (1 << 20):g} MiB is above the service's hard limit "
                           f"of {HARD_MAX_BYTES >> 20} MiB")
    return max_bytes


def _check_coverage(share: float) -> float:
    if not isinstance(share, (int, float)) or isinstance(share, bool) or not 0.0 <= share <= 1.0:
        raise ServiceError(f"coverage rule: expected a share of the boxes from 0 to 1 (0 to 100 %), got {share}")
    return float(share)


def _check_decimals(decimals: int) -> int:
    if not isinstance(decimals, int) or isinstance(decimals, bool) or not 0 <= decimals <= MAX_SHOWN_DECIMALS:
        raise ServiceError(f"shown decimals: expected 0 to {MAX_SHOWN_DECIMALS}, got {decimals}")
    return decimals


def _check_window(opens_at: float | None, closes_at: float | None) -> None:
    if opens_at is not None and closes_at is not None and closes_at <= opens_at:
        raise ServiceError("the phase must close after it opens (--closes later than --opens)")


def check_ground_truth(dataset: str, split: str, data_root: str | None = None, gt_file: str | None = None) -> list[str]:
    """Load a phase's ground truth now, so a wrong dataset, split or path is refused at once; its
    video names."""
    from boatbench.dataset.registry import load_split
    from boatbench.errors import InputError

    try:
        return list(load_split(dataset, split, data_root=data_root, gt_file=gt_file).videos)
    except InputError as exc:
        raise ServiceError("ground truth of the phase: " + "; ".join(exc.lines())) from None


def _plain(value):
    """An audit detail's value as JSON keeps it: numbers, text, lists and dicts of them; anything
    else as its text."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return str(value)


def fmt_utc(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


def _check_slug(value: str, what: str) -> str:
    if not _SLUG.match(value or ""):
        raise ServiceError(f"{what} {value!r}: expected lower-case letters, digits, '-' or '_' (at most 64)")
    return value


class Board:
    def __init__(self, url: str, storage: str | Path, *, migrate: bool = True):
        self.url = db.normalize_url(url)
        self.engine = db.make_engine(self.url)
        if migrate:
            db.upgrade(self.engine)
        self.files = BlobStore(Path(storage) / "blobs")
        self.separation = SeparationCache(self.files)

    def close(self) -> None:
        self.engine.dispose()

    # ---- challenges and phases -------------------------------------------------------------
    def create_challenge(self, slug: str, title: str, description: str = "") -> int:
        _check_slug(slug, "challenge")
        with db.write(self.engine) as c:
            if c.execute(select(challenges.c.id).where(challenges.c.slug == slug)).first():
                raise ServiceError(f"challenge {slug!r} exists already")
            return c.execute(insert(challenges).values(slug=slug, title=title, description=description,
                                                       created_at=_now())).inserted_primary_key[0]

    def add_phase(self, challenge: str, slug: str, *, dataset: str, split: str, task: str,
                  title: str | None = None, description: str = "", public: bool = True,
                  rule: str = "best", max_per_day: int | None = 5, max_total: int | None = ...,
                  max_attempts: int | None = ..., max_bytes: int = 50 << 20,
                  max_failed_per_day: int | None = DEFAULT_MAX_FAILED_PER_DAY,
                  data_root: str | None = None, gt_file: str | None = None,
                  opens_at: float | None = None, closes_at: float | None = None,
                  gt_public: bool = False, check_gt: bool = False,
                  private_videos: list[str] | None = None, reveal: str = "results",
                  show_per_video: bool = False, min_coverage: float | None = None,
                  shown_decimals: int = DEFAULT_SHOWN_DECIMALS) -> int:
        """Add a phase. ``gt_public``: its ground truth is published (then plots drawn from it, the
        yaw along the tracks, are shown); ``check_gt`` loads the ground truth first. With hidden
        ground truth, ``max_total``, ``max_attempts`` and ``min_coverage`` default to the guard's
        :data:`HIDDEN_GT_MAX_TOTAL`, :data:`HIDDEN_GT_MAX_ATTEMPTS` and :data:`HIDDEN_GT_MIN_COVERAGE`
        (with public ground truth: no limit, no rule); ``None`` is no limit."""
        _check_slug(slug, "phase")
        if max_total is ...:
            max_total = None if gt_public else HIDDEN_GT_MAX_TOTAL
        if max_attempts is ...:
            max_attempts = None if gt_public else HIDDEN_GT_MAX_ATTEMPTS
        min_coverage = _check_coverage((0.0 if gt_public else HIDDEN_GT_MIN_COVERAGE) if min_coverage is None
                                       else min_coverage)
        _check_decimals(shown_decimals)
        if task not in TASKS:
            raise ServiceError(f"task {task!r}: expected one of {', '.join(TASKS)}")
        if rule not in RULES:
            raise ServiceError(f"rule {rule!r}: expected one of {', '.join(RULES)}")
        _check_max_bytes(max_bytes)
        _check_window(opens_at, closes_at)
        if reveal not in REVEALS:
            raise ServiceError(f"reveal {reveal!r}: expected one of {', '.join(REVEALS)}")
        if check_gt or private_videos:
            self.challenge(challenge)        # an unknown challenge is the first thing to say
            videos = check_ground_truth(dataset, split, data_root, gt_file)
            if private_videos:
                unknown = sorted(set(private_videos) - set(videos))
                if unknown:
                    raise ServiceError(f"private videos {', '.join(unknown)}: not in {dataset}/{split} "
                                       f"(its videos: {', '.join(videos)})")
                if set(private_videos) >= set(videos):
                    raise ServiceError("the private part must leave some videos for the public part")
        with db.write(self.engine) as c:
            ch = self._challenge(c, challenge)
            if c.execute(select(phases.c.id).where(phases.c.challenge_id == ch.id, phases.c.slug == slug)).first():
                raise ServiceError(f"phase {slug!r} exists already in {ch.slug!r}")
            return c.execute(insert(phases).values(
                challenge_id=ch.id, slug=slug, title=title or slug, description=description,
                dataset=dataset, split=split, task=task, data_root=data_root, gt_file=gt_file,
                rule=rule, public=public, max_per_day=max_per_day, max_total=max_total,
                max_attempts=max_attempts, max_bytes=max_bytes, opens_at=opens_at,
                max_failed_per_day=max_failed_per_day, gt_public=gt_public, reveal=reveal,
                show_per_video=show_per_video, min_coverage=min_coverage, shown_decimals=shown_decimals,
                private_videos=sorted(private_videos) if private_videos else None,
                closes_at=closes_at, score_version=1, created_at=_now())).inserted_primary_key[0]

    def edit_phase(self, phase_id: int, **changes) -> object:
        """Change a phase's texts, limits, window, visibility or freeze; returns the new row."""
        unknown = sorted(set(changes) - set(EDITABLE))
        if unknown:
            raise ServiceError(f"cannot edit {', '.join(unknown)} (editable: {', '.join(EDITABLE)})")
        if "rule" in changes and changes["rule"] not in RULES:
            raise ServiceError(f"rule {changes['rule']!r}: expected one of {', '.join(RULES)}")
        if "max_bytes" in changes:
            _check_max_bytes(changes["max_bytes"])
        if "reveal" in changes and changes["reveal"] not in REVEALS:
            raise ServiceError(f"reveal {changes['reveal']!r}: expected one of {', '.join(REVEALS)}")
        if "min_coverage" in changes:
            _check_coverage(changes["min_coverage"])
        if "shown_decimals" in changes:
            _check_decimals(changes["shown_decimals"])
        if "title" in changes and not (changes["title"] or "").strip():
            raise ServiceError("title: expected some text")
        with db.write(self.engine) as c:
            ph = c.execute(select(phases).where(phases.c.id == phase_id).with_for_update()).first()
            if ph is None:
                raise NotFound(f"no phase {phase_id}")
            _check_window(changes.get("opens_at", ph.opens_at), changes.get("closes_at", ph.closes_at))
            if changes:
                c.execute(update(phases).where(phases.c.id == phase_id).values(**changes))
            return c.execute(select(phases).where(phases.c.id == phase_id)).first()

    def _challenge(self, c, ref) -> object:
        col = challenges.c.id if isinstance(ref, int) or str(ref).isdigit() else challenges.c.slug
        row = c.execute(select(challenges).where(col == (int(ref) if col is challenges.c.id else ref))).first()
        if row is None:
            raise NotFound(f"no challenge {ref!r}")
        return row

    def challenge(self, ref) -> object:
        with db.read(self.engine) as c:
            return self._challenge(c, ref)

    def challenges(self) -> list:
        with db.read(self.engine) as c:
            return list(c.execute(select(challenges).order_by(challenges.c.id)))

    def phases(self, challenge_id: int) -> list:
        with db.read(self.engine) as c:
            return list(c.execute(select(phases).where(phases.c.challenge_id == challenge_id).order_by(phases.c.id)))

    def phase(self, phase_id: int) -> object:
        with db.read(self.engine) as c:
            row = c.execute(select(phases).where(phases.c.id == phase_id)).first()
        if row is None:
            raise NotFound(f"no phase {phase_id}")
        return row

    def find_phase(self, ref: str) -> object:
        """A phase by id or by ``challenge/phase`` slug."""
        if str(ref).isdigit():
            return self.phase(int(ref))
        if "/" not in str(ref):
            raise NotFound(f"no phase {ref!r} (expected an id or CHALLENGE/PHASE)")
        ch_slug, ph_slug = str(ref).split("/", 1)
        with db.read(self.engine) as c:
            ch = self._challenge(c, ch_slug)
            row = c.execute(select(phases).where(phases.c.challenge_id == ch.id, phases.c.slug == ph_slug)).first()
        if row is None:
            raise NotFound(f"no phase {ref!r}")
        return row

    def set_public(self, phase_id: int, public: bool = True) -> None:
        with db.write(self.engine) as c:
            if c.execute(update(phases).where(phases.c.id == phase_id).values(public=public)).rowcount != 1:
                raise NotFound(f"no phase {phase_id}")

    def rescore(self, phase_id: int) -> int:
        """Queue every submission of the phase again (after a ground-truth fix); returns how many."""
        with db.write(self.engine) as c:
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

    # ---- teams and tokens ------------------------------------------------------------------
    def register_team(self, name: str, contact: str, owner: str) -> tuple[int, str]:
        """Self-registration: a team awaiting the hosts' approval, its owner (``owner``: their name,
        1 to 100 characters; ``contact``: their e-mail) and the owner's token (shown once; it works
        once the team is approved)."""
        owner = _check_name(owner, "owner's name")
        contact = _check_email(contact, "contact")
        tid = self.add_team(name, approved=False, contact=contact, owner=owner)
        return tid, self.issue_token(tid, label="registration")

    RECOVERY_S = 3600.0
    INVITE_S = 7 * 86400.0

    def _new_code(self, c, team_id: int, member_id: int, valid_s: float) -> str:
        code = secrets.token_urlsafe(32)
        c.execute(insert(recoveries).values(team_id=team_id, member_id=member_id, code_hash=hash_token(code),
                                            expires_at=_now() + valid_s))
        return code

    def recovery_member(self, team_name: str, email: str | None = None) -> tuple | None:
        """``(team, member)`` whose lost token a recovery request names: the approved team of that
        name (ignoring case) and its member with ``email``, or its owner when none is given. None
        when either is unknown or the member has no e-mail."""
        name = (team_name or "").strip().casefold()
        row = next((t for t in self.teams() if t.name.casefold() == name), None)
        if row is None or not row.approved:
            return None
        email = (email or "").strip().casefold()
        m = next((m for m in self.members(row.id) if (m.email.casefold() == email if email else m.owner)), None)
        if m is None or not m.email:
            return None
        return row, m

    def recovery_code(self, team_id: int, member_id: int) -> str:
        """A one-time code (valid :attr:`RECOVERY_S` seconds) that replaces the member's tokens."""
        with db.write(self.engine) as c:
            return self._new_code(c, team_id, member_id, self.RECOVERY_S)

    def finish_recovery(self, code: str) -> tuple[str, str, str]:
        """Use a recovery or invitation code once: the member's tokens are revoked and a new one
        issued; ``(team name, member name, new token)``."""
        r = recoveries.c
        with db.write(self.engine) as c:
            row = c.execute(select(recoveries).where(r.code_hash == hash_token(code or ""))).first()
            if row is None or row.used_at is not None or row.expires_at < _now():
                raise NotFound("this link is unknown, used or expired; ask for a new one")
            mid = row.member_id if row.member_id is not None else self._owner_id(c, row.team_id)
            m = c.execute(select(members).where(members.c.id == mid)).first()
            if m is None or m.removed_at is not None:
                raise NotFound("this link is unknown, used or expired; ask for a new one")
            c.execute(update(recoveries).where(r.id == row.id).values(used_at=_now()))
            c.execute(update(tokens).where(tokens.c.member_id == mid, tokens.c.revoked_at.is_(None))
                      .values(revoked_at=_now()))
        return self.team(row.team_id).name, m.name, self.issue_token(row.team_id, member=mid, label="link")

    # ---- members ---------------------------------------------------------------------------
    @staticmethod
    def _owner_id(c, team_id: int) -> int:
        mid = c.execute(select(members.c.id).where(members.c.team_id == team_id, members.c.owner.is_(True),
                                                   members.c.removed_at.is_(None))).scalar()
        if mid is None:
            raise NotFound(f"team {team_id} has no owner")
        return mid

    def members(self, team_id: int, removed: bool = False) -> list:
        """The team's members, the owner first (``removed``: those removed too)."""
        q = select(members).where(members.c.team_id == team_id)
        if not removed:
            q = q.where(members.c.removed_at.is_(None))
        with db.read(self.engine) as c:
            return list(c.execute(q.order_by(members.c.owner.desc(), members.c.id)))

    def _add_member(self, team_id: int, name: str, email: str) -> int:
        name = _check_name(name, "member name")
        email = _check_email(email)
        with db.write(self.engine) as c:
            c.execute(select(teams.c.id).where(teams.c.id == team_id).with_for_update()).first()
            for (other,) in c.execute(select(members.c.email).where(members.c.team_id == team_id,
                                                                  members.c.removed_at.is_(None))):
                if other.casefold() == email.casefold():
                    raise ServiceError(f"{email} is a member of this team already")
            return c.execute(insert(members).values(team_id=team_id, name=name, email=email, owner=False,
                                                    created_at=_now())).inserted_primary_key[0]

    def add_member(self, team: str | int, name: str, email: str) -> tuple[int, str]:
        """A new member of ``team`` with their own token (returned once): ``(member id, token)``."""
        tid = self.team(team).id
        mid = self._add_member(tid, name, email)
        return mid, self.issue_token(tid, member=mid, label="member")

    def invite_member(self, team_id: int, name: str, email: str) -> tuple[int, str]:
        """The owner's invitation: a new member without a token yet and a one-time code (valid
        :attr:`INVITE_S` seconds) that gives them one: ``(member id, code)``."""
        mid = self._add_member(team_id, name, email)
        with db.write(self.engine) as c:
            return mid, self._new_code(c, team_id, mid, self.INVITE_S)

    def find_member(self, team: str | int, ref: str | int) -> object:
        """A current member of ``team`` by id or e-mail (ignoring case)."""
        tid = self.team(team).id
        for m in self.members(tid):
            if (isinstance(ref, int) and m.id == ref) or (isinstance(ref, str) and m.email.casefold() == ref.strip().casefold()):
                return m
        raise NotFound(f"no member {ref!r} in this team")

    def remove_member(self, team: str | int, ref: str | int) -> object:
        """Remove a member (not the owner): their tokens and pending links stop working at once;
        their submissions stay the team's. Returns the member's row."""
        m = self.find_member(team, ref)
        if m.owner:
            raise ServiceError(f"{m.name} is the team's owner and cannot be removed")
        now = _now()
        with db.write(self.engine) as c:
            c.execute(update(members).where(members.c.id == m.id).values(removed_at=now))
            c.execute(update(tokens).where(tokens.c.member_id == m.id, tokens.c.revoked_at.is_(None))
                      .values(revoked_at=now))
            c.execute(update(recoveries).where(recoveries.c.member_id == m.id, recoveries.c.used_at.is_(None))
                      .values(used_at=now))
        return m

    def approve_team(self, team: str | int) -> None:
        tid = self.team(team).id
        with db.write(self.engine) as c:
            c.execute(update(teams).where(teams.c.id == tid).values(approved=True))

    def add_team(self, name: str, baseline: bool = False, *, approved: bool = True,
                 contact: str | None = None, owner: str | None = None) -> int:
        """A team and its owner (``owner``: the owner's name, default the team's; their e-mail is
        ``contact``)."""
        name = _check_name(name, "team name")
        if owner:
            owner = _check_name(owner, "owner's name")
        if contact:
            contact = _check_email(contact, "contact")
        key = name_key(name)
        with db.write(self.engine) as c:
            c.execute(select(teams.c.id).with_for_update()).all()      # PostgreSQL: one insert at a time
            for (other,) in c.execute(select(teams.c.name)):
                if name_key(other) == key:
                    raise ServiceError(f"team {name!r} exists already (as {other!r}; names are compared "
                                       "ignoring case, compatibility forms and look-alike characters)")
            tid = c.execute(insert(teams).values(name=name, baseline=baseline, created_at=_now(), approved=approved,
                                                 contact=contact)).inserted_primary_key[0]
            c.execute(insert(members).values(team_id=tid, name=((owner or "").strip() or name)[:100],
                                             email=contact or "", owner=True, created_at=_now()))
            return tid

    def team(self, ref) -> object:
        col = teams.c.id if isinstance(ref, int) else teams.c.name
        with db.read(self.engine) as c:
            row = c.execute(select(teams).where(col == ref)).first()
        if row is None:
            raise NotFound(f"no team {ref!r}")
        return row

    def teams(self) -> list:
        with db.read(self.engine) as c:
            return list(c.execute(select(teams).order_by(teams.c.id)))

    def issue_token(self, team: str | int | None = None, *, admin: bool = False, label: str = "",
                    member: int | None = None) -> str:
        """A new token (returned once, stored hashed) for a team member (``member``, default the
        team's owner), or an admin token."""
        if admin == (team is not None):
            raise ServiceError("a token is either for one team or an admin token")
        team_id = self.team(team).id if team is not None else None
        token = new_token()
        with db.write(self.engine) as c:
            if team_id is not None:
                if member is None:
                    member = self._owner_id(c, team_id)
                elif c.execute(select(members.c.id).where(members.c.id == member, members.c.team_id == team_id,
                                                          members.c.removed_at.is_(None))).first() is None:
                    raise NotFound(f"no member {member} in this team")
            c.execute(insert(tokens).values(team_id=team_id, member_id=member, role="admin" if admin else "team",
                                            token_hash=hash_token(token), label=label[:100],
                                            created_at=_now()))
        return token

    def revoke_tokens(self, team: str | int) -> int:
        tid = self.team(team).id
        with db.write(self.engine) as c:
            return c.execute(update(tokens).where(tokens.c.team_id == tid, tokens.c.revoked_at.is_(None))
                             .values(revoked_at=_now())).rowcount

    def revoke_admin_tokens(self, label: str | None = None) -> int:
        """Withdraw admin tokens (all, or those with ``label``); returns how many."""
        q = update(tokens).where(tokens.c.role == "admin", tokens.c.revoked_at.is_(None))
        if label is not None:
            q = q.where(tokens.c.label == label)
        with db.write(self.engine) as c:
            return c.execute(q.values(revoked_at=_now())).rowcount

    def revoke_token_id(self, token_id: int) -> None:
        with db.write(self.engine) as c:
            if c.execute(update(tokens).where(tokens.c.id == token_id, tokens.c.revoked_at.is_(None))
                         .values(revoked_at=_now())).rowcount != 1:
                raise NotFound(f"no active token {token_id}")

    def token_list(self) -> list:
        with db.read(self.engine) as c:
            return list(c.execute(select(tokens.c.id, tokens.c.role, tokens.c.label, tokens.c.created_at,
                                         tokens.c.revoked_at, teams.c.name.label("team"),
                                         members.c.name.label("member"), members.c.email)
                                  .select_from(tokens.outerjoin(teams, teams.c.id == tokens.c.team_id)
                                               .outerjoin(members, members.c.id == tokens.c.member_id))
                                  .order_by(tokens.c.id)))

    # ---- audit log -------------------------------------------------------------------------
    def record(self, actor: str, action: str, **detail) -> None:
        """One line of the hosts' audit log."""
        with db.write(self.engine) as c:
            c.execute(insert(audit).values(at=_now(), actor=actor[:100], action=action[:64],
                                           detail={k: _plain(v) for k, v in detail.items()}))

    AUDIT_WHO = ("hosts", "teams", "all")

    def audit_log(self, limit: int = 200, offset: int = 0, *, who: str = "all", action: str | None = None) -> list:
        """Audit lines, newest first: ``who`` ``hosts`` (the CLI and admin tokens), ``teams``
        (everything else: registrations, owners, members, recoveries) or ``all``; ``action``: only
        that action. ``offset`` lines are skipped (paging)."""
        host = or_(audit.c.actor == "cli", audit.c.actor.like("admin token %"))
        q = select(audit)
        if who == "hosts":
            q = q.where(host)
        elif who == "teams":
            q = q.where(~host)
        if action:
            q = q.where(audit.c.action == action)
        with db.read(self.engine) as c:
            return list(c.execute(q.order_by(audit.c.id.desc()).limit(limit).offset(offset)))

    def authenticate(self, token: str | None) -> Principal | None:
        if not token or len(token) > 200:
            return None
        digest = hash_token(token)
        with db.read(self.engine) as c:
            row = c.execute(select(tokens.c.id, tokens.c.role, tokens.c.team_id, tokens.c.token_hash,
                                   tokens.c.revoked_at, teams.c.name, teams.c.approved, tokens.c.member_id,
                                   members.c.name.label("member_name"), members.c.owner, members.c.removed_at)
                            .select_from(tokens.outerjoin(teams, teams.c.id == tokens.c.team_id)
                                         .outerjoin(members, members.c.id == tokens.c.member_id))
                            .where(tokens.c.token_hash == digest)).first()
        if row is None or row.revoked_at is not None or not token_matches(token, row.token_hash):
            return None
        if row.member_id is not None and row.removed_at is not None:
            return None
        return Principal(row.id, row.role == "admin", row.team_id, row.name,
                         pending=row.team_id is not None and not row.approved, member_id=row.member_id,
                         member_name=row.member_name, owner=bool(row.owner))

    # ---- submissions -----------------------------------------------------------------------
    def submit(self, phase_id: int, team_id: int, filename: str | None, data: bytes | BinaryIO, *,
               by_host: bool = False, member_id: int | None = None, storage_quota: int | None = None) -> int:
        """Check an upload, store it and queue it; raises :class:`ServiceError` when refused.

        ``data`` is the bytes or a seekable file (read in chunks: a large upload is never whole in
        memory). Everything that can be refused without scoring is refused before the file is
        stored. ``by_host`` ('admin submit'): outside the team's limits, window and storage quota,
        and not counted against them later. ``member_id``: the team member who uploads;
        ``storage_quota``: the most bytes the team may have stored (:meth:`team_storage`)."""
        ph = self.phase(phase_id)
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
            with db.read(self.engine) as c:     # refuse early, before storing anything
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
        sha, stored = self.files.put_file(src)
        try:
            with db.write(self.engine) as c:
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

    def check_can_submit(self, ph, team_id: int, storage_quota: int | None = None) -> tuple[int, int] | None:
        """Refuse now what :meth:`submit` would refuse for the phase's window and the team's limits;
        with a storage quota, ``(bytes the team stores, largest upload that may still be accepted)``.
        None: no quota."""
        now = _now()
        self._check_window(ph, now)
        with db.read(self.engine) as c:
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
    def _team_storage(cls, c, team_id: int) -> int:
        s = submissions.c
        return int(c.execute(select(func.coalesce(func.sum(s.size), 0))
                             .where(s.team_id == team_id, cls._counted(s))).scalar_one())

    def team_storage(self, team_id: int) -> int:
        """Bytes a team's uploads count against its quota: every upload, the same file uploaded again
        included (each one is a stored submission with its own results); its failed submissions'
        until their files are deleted; not the hosts' submissions for it."""
        with db.read(self.engine) as c:
            return self._team_storage(c, team_id)

    def _check_storage(self, c, team_id: int, quota: int | None, size: int) -> None:
        """The quota's one rule: an upload is accepted when the team's stored bytes plus its size
        are at most the quota."""
        if quota is None:
            return
        used = self._team_storage(c, team_id)
        if used + size > quota:
            raise ServiceError(storage_refusal(used, quota, size), 413)

    def _drop_unreferenced(self, sha: str) -> None:
        with db.read(self.engine) as c:
            used = c.execute(select(func.count()).where(submissions.c.sha256 == sha,
                                                        submissions.c.file_deleted_at.is_(None))).scalar_one()
        if not used:
            self.files.delete(sha)

    @staticmethod
    def _check_window(ph, now: float) -> None:
        if ph.opens_at is not None and now < ph.opens_at:
            raise ServiceError(f"this phase opens at {fmt_utc(ph.opens_at)}", 403)
        if ph.closes_at is not None and now >= ph.closes_at:
            raise ServiceError(f"this phase closed at {fmt_utc(ph.closes_at)}", 403)

    def _check_limits(self, c, ph, team_id: int, now: float) -> None:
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
        with db.write(self.engine) as c:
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

    def purge_failed_files(self, retention_s: float, now: float | None = None) -> int:
        """Delete the stored files of submissions that failed more than ``retention_s`` ago (a file
        another kept submission shares stays); returns how many submissions lost their file."""
        now = _now() if now is None else now
        s = submissions.c
        with db.write(self.engine) as c:
            rows = list(c.execute(select(s.id, s.sha256).where(
                s.status == "failed", s.file_deleted_at.is_(None), s.finished_at < now - retention_s)))
            if rows:
                c.execute(update(submissions).where(s.id.in_([r.id for r in rows])).values(file_deleted_at=now))
            shas = {r.sha256 for r in rows}
            kept = {r.sha256 for r in c.execute(select(s.sha256).where(s.sha256.in_(shas),
                                                                      s.file_deleted_at.is_(None)))} if shas else set()
        for sha in shas - kept:
            self.files.delete(sha)
        return len(rows)

    def usage(self, phase_id: int, team_id: int) -> dict:
        """How much of each limit a team has used in a phase."""
        ph = self.phase(phase_id)
        base = and_(submissions.c.phase_id == ph.id, submissions.c.team_id == team_id,
                    submissions.c.by_host.is_(False))
        counted = and_(base, submissions.c.status != "failed")
        today = submissions.c.created_at >= utc_day_start(_now())
        with db.read(self.engine) as c:
            return {
                "today": c.execute(select(func.count()).where(counted, today)).scalar_one(),
                "total": c.execute(select(func.count()).where(counted)).scalar_one(),
                "attempts": c.execute(select(func.count()).where(base)).scalar_one(),
                "failed_today": c.execute(select(func.count()).where(base, today, submissions.c.status == "failed")).scalar_one(),
                "max_per_day": ph.max_per_day, "max_total": ph.max_total, "max_attempts": ph.max_attempts,
                "max_failed_per_day": ph.max_failed_per_day,
            }

    def submission(self, sub_id: int) -> object:
        with db.read(self.engine) as c:
            row = c.execute(select(submissions, teams.c.name.label("team_name"), teams.c.baseline,
                                   members.c.name.label("member_name"))
                            .join(teams, teams.c.id == submissions.c.team_id)
                            .outerjoin(members, members.c.id == submissions.c.member_id)
                            .where(submissions.c.id == sub_id)).first()
        if row is None:
            raise NotFound(f"no submission {sub_id}")
        return row

    def submissions(self, phase_id: int | None = None, team_id: int | None = None, limit: int = 200) -> list:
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
        with db.read(self.engine) as c:
            return list(c.execute(q))

    def counts(self) -> dict[str, int]:
        with db.read(self.engine) as c:
            rows = c.execute(select(submissions.c.status, func.count()).group_by(submissions.c.status))
            return {s: n for s, n in rows}

    # ---- leaderboard -----------------------------------------------------------------------
    def _add_uncertainty(self, rows: list, key: str, private: bool) -> None:
        """Give each ranked row ``interval`` (its 95 % interval of the first ranking metric ``key``)
        and ``vs_above`` (the paired comparison with the row above, ``None`` for the first).
        Results are read only for stored scores the cache has not seen (the interval is a function
        of them)."""
        s = submissions.c
        results_col, scores_col = (s.private_results, s.private_scores_file) if private else (s.results, s.scores_file)
        ids = [r["submission_id"] for r in rows]
        files = {}
        if ids:
            with db.read(self.engine) as c:
                files = dict(c.execute(select(s.id, scores_col).where(s.id.in_(ids))).all())
        unseen = [i for i in ids if files.get(i) and not self.separation.knows_interval(files[i], key)]
        if unseen:
            with db.read(self.engine) as c:
                for sid, results in c.execute(select(s.id, results_col).where(s.id.in_(unseen))):
                    self.separation.remember_interval(files[sid], key, interval_of(results or {}, key))
        above = None
        for row in rows:
            scores = files.get(row["submission_id"])
            row["interval"] = self.separation.interval(scores, key)
            row["vs_above"] = None if above is None else self.separation.compare(above, scores, key)
            above = scores

    def leaderboard(self, phase_id: int, part: str | None = None, decimals: int | None = None) -> dict:
        """``{"phase", "columns", "ranking", "rows"}``: one row per team (per method for baseline
        teams): the finished submission the team selected, else its best or latest by the phase's
        rule; equal keys share a rank. A frozen phase ranks only submissions made before the freeze.
        A split phase ranks its public part's scores until it is final, then the private part's
        (``part``: ``"public"`` or ``"private"`` to choose, for the hosts). ``decimals`` (the guard of
        hidden ground truth, :func:`~boatbench.leaderboard.visibility.shown_decimals`): rows carry
        only the ranking metrics rounded so, are chosen and ranked by those, and have no intervals."""
        ph = self.phase(phase_id)
        rules = ranking.ranking(ph.task)
        with db.read(self.engine) as c:
            rows = list(c.execute(
                select(submissions.c.id, submissions.c.team_id, submissions.c.created_at, submissions.c.method,
                       submissions.c.metrics, submissions.c.private_metrics, submissions.c.selected,
                       teams.c.name, teams.c.baseline)
                .join(teams, teams.c.id == submissions.c.team_id)
                .where(submissions.c.phase_id == phase_id, submissions.c.status == "finished",
                       *([submissions.c.created_at < ph.frozen_at] if ph.frozen_at is not None else []))
                .order_by(submissions.c.id)))
        # One entry per team; a baseline team gets one entry per method.
        chosen: dict[tuple, dict] = {}
        n_by_group: dict[tuple, int] = {}
        final = bool(ph.private_videos) and (ph.final if part is None else part == "private")
        for r in rows:
            m = visibility.shown_metrics((r.private_metrics if final else r.metrics) or {}, ph, decimals)
            entry = {"submission_id": r.id, "team": r.name, "team_id": r.team_id, "baseline": bool(r.baseline),
                     "method": r.method, "submitted_at": r.created_at, "metrics": m,
                     "_key": ranking.sort_key(m, rules)}
            group = (r.team_id, r.method if r.baseline else None)
            n_by_group[group] = n_by_group.get(group, 0) + 1
            entry["_group"] = group
            entry["selected"] = bool(r.selected)
            prev = chosen.get(group)
            if prev is not None and prev["selected"]:
                continue                    # the team's own choice outranks the phase's rule
            if (prev is None or r.selected or ph.rule == "latest"
                    or (ph.rule == "best" and entry["_key"] < prev["_key"])):
                chosen[group] = entry
        ordered = sorted(chosen.values(), key=lambda e: (e["_key"], e["submitted_at"]))
        out, last_key, rank = [], None, 0
        for i, e in enumerate(ordered, 1):
            if e["_key"] != last_key:
                rank, last_key = i, e["_key"]
            e = {k: v for k, v in e.items() if k not in ("_key", "_group")} | {"n_submissions": n_by_group[e["_group"]]}
            e["rank"] = rank
            out.append(e)
        if decimals is None:
            self._add_uncertainty(out, rules[0][0], final)
        else:
            for row in out:
                row["interval"] = row["vs_above"] = None
        ms = [e["metrics"] for e in out]
        return {"phase": ph, "ranking": rules, "columns": ranking.columns(ph.task, ms),
                "part": ("private" if final else "public") if ph.private_videos else None,
                "all_columns": ranking.all_columns(ph.task, ms), "rows": out}
