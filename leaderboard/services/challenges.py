"""Challenges and their phases: create, add, edit, look up, make public.

A phase's settings are checked here (slugs, rules, limits, window, the guard of hidden ground
truth); its submissions are :mod:`~boatbench.leaderboard.services.submissions`'.
"""

from __future__ import annotations

import re
import time

from sqlalchemy import insert, select, update
from sqlalchemy.engine import Connection, Row

from boatbench.leaderboard.services.errors import NotFound, ServiceError
from boatbench.leaderboard.services.store import Store, now as _now
from boatbench.leaderboard.tables import challenges, phases
from boatbench.records import TASKS

RULES = ("best", "latest")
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
_SLUG = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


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


def fmt_utc(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))


def _check_slug(value: str, what: str) -> str:
    if not _SLUG.match(value or ""):
        raise ServiceError(f"{what} {value!r}: expected lower-case letters, digits, '-' or '_' (at most 64)")
    return value


def challenge_row(c: Connection, ref: int | str) -> Row:
    """A challenge by id or slug (``NotFound`` if none)."""
    col = challenges.c.id if isinstance(ref, int) or str(ref).isdigit() else challenges.c.slug
    row = c.execute(select(challenges).where(col == (int(ref) if col is challenges.c.id else ref))).first()
    if row is None:
        raise NotFound(f"no challenge {ref!r}")
    return row


def phase_row(c: Connection, phase_id: int) -> Row:
    """A phase by id (``NotFound`` if none)."""
    row = c.execute(select(phases).where(phases.c.id == phase_id)).first()
    if row is None:
        raise NotFound(f"no phase {phase_id}")
    return row


class Challenges:
    """Challenges and phases in the shared :class:`~boatbench.leaderboard.services.store.Store`."""

    def __init__(self, store: Store):
        self.store = store

    def create_challenge(self, slug: str, title: str, description: str = "") -> int:
        _check_slug(slug, "challenge")
        with self.store.write() as c:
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
        with self.store.write() as c:
            ch = challenge_row(c, challenge)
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

    def edit_phase(self, phase_id: int, **changes) -> Row:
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
        with self.store.write() as c:
            ph = c.execute(select(phases).where(phases.c.id == phase_id).with_for_update()).first()
            if ph is None:
                raise NotFound(f"no phase {phase_id}")
            _check_window(changes.get("opens_at", ph.opens_at), changes.get("closes_at", ph.closes_at))
            if changes:
                c.execute(update(phases).where(phases.c.id == phase_id).values(**changes))
            return c.execute(select(phases).where(phases.c.id == phase_id)).first()

    def challenge(self, ref: int | str) -> Row:
        with self.store.read() as c:
            return challenge_row(c, ref)

    def challenges(self) -> list[Row]:
        with self.store.read() as c:
            return list(c.execute(select(challenges).order_by(challenges.c.id)))

    def phases(self, challenge_id: int) -> list[Row]:
        with self.store.read() as c:
            return list(c.execute(select(phases).where(phases.c.challenge_id == challenge_id).order_by(phases.c.id)))

    def phase(self, phase_id: int) -> Row:
        with self.store.read() as c:
            return phase_row(c, phase_id)

    def find_phase(self, ref: str) -> Row:
        """A phase by id or by ``challenge/phase`` slug."""
        if str(ref).isdigit():
            return self.phase(int(ref))
        if "/" not in str(ref):
            raise NotFound(f"no phase {ref!r} (expected an id or CHALLENGE/PHASE)")
        ch_slug, ph_slug = str(ref).split("/", 1)
        with self.store.read() as c:
            ch = challenge_row(c, ch_slug)
            row = c.execute(select(phases).where(phases.c.challenge_id == ch.id, phases.c.slug == ph_slug)).first()
        if row is None:
            raise NotFound(f"no phase {ref!r}")
        return row

    def set_public(self, phase_id: int, public: bool = True) -> None:
        with self.store.write() as c:
            if c.execute(update(phases).where(phases.c.id == phase_id).values(public=public)).rowcount != 1:
                raise NotFound(f"no phase {phase_id}")

