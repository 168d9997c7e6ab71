"""The hosts' audit log: one line per action (who, what, its details), newest first, filtered
by actor kind and action and paged, so no flood of team actions pushes the hosts' own off it."""

from __future__ import annotations

from sqlalchemy import insert, or_, select
from sqlalchemy.engine import Row

from boatbench.leaderboard.services.store import Store, now as _now
from boatbench.leaderboard.tables import audit

AUDIT_WHO = ("hosts", "teams", "all")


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


class AuditLog:
    """The audit table of the shared :class:`~boatbench.leaderboard.services.store.Store`."""

    AUDIT_WHO = AUDIT_WHO

    def __init__(self, store: Store):
        self.store = store

    def record(self, actor: str, action: str, **detail) -> None:
        """One line of the hosts' audit log."""
        with self.store.write() as c:
            c.execute(insert(audit).values(at=_now(), actor=actor[:100], action=action[:64],
                                           detail={k: _plain(v) for k, v in detail.items()}))

    def audit_log(self, limit: int = 200, offset: int = 0, *, who: str = "all", action: str | None = None) -> list[Row]:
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
        with self.store.read() as c:
            return list(c.execute(q.order_by(audit.c.id.desc()).limit(limit).offset(offset)))

