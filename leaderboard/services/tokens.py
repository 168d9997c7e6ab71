"""Tokens and their recovery: issue, revoke, list, authenticate; one-time codes (recovery links
and invitations) that replace or first give a member's token.

Tokens are random, shown once and stored hashed (:mod:`~boatbench.leaderboard.security`).
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass

from sqlalchemy import insert, select, update
from sqlalchemy.engine import Connection, Row

from boatbench.leaderboard.security import hash_token, new_token, token_matches
from boatbench.leaderboard.services.errors import NotFound, ServiceError
from boatbench.leaderboard.services.store import Store, now as _now
from boatbench.leaderboard.services.teams import member_rows, owner_id, team_row, team_rows
from boatbench.leaderboard.tables import members, recoveries, teams, tokens

RECOVERY_S = 3600.0          # a recovery link is valid this long (seconds)
INVITE_S = 7 * 86400.0       # an owner's invitation is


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


class Tokens:
    """Tokens and one-time codes in the shared :class:`~boatbench.leaderboard.services.store.Store`."""

    RECOVERY_S = RECOVERY_S
    INVITE_S = INVITE_S

    def __init__(self, store: Store):
        self.store = store

    @staticmethod
    def new_code(c: Connection, team_id: int, member_id: int, valid_s: float) -> str:
        """A one-time code for ``member_id``, valid ``valid_s`` seconds, stored hashed (in ``c``'s
        transaction); the code itself is returned once."""
        code = secrets.token_urlsafe(32)
        c.execute(insert(recoveries).values(team_id=team_id, member_id=member_id, code_hash=hash_token(code),
                                            expires_at=_now() + valid_s))
        return code

    def issue_token(self, team: str | int | None = None, *, admin: bool = False, label: str = "",
                    member: int | None = None) -> str:
        """A new token (returned once, stored hashed) for a team member (``member``, default the
        team's owner), or an admin token."""
        if admin == (team is not None):
            raise ServiceError("a token is either for one team or an admin token")
        token = new_token()
        with self.store.write() as c:
            team_id = team_row(c, team).id if team is not None else None
            if team_id is not None:
                if member is None:
                    member = owner_id(c, team_id)
                elif c.execute(select(members.c.id).where(members.c.id == member, members.c.team_id == team_id,
                                                          members.c.removed_at.is_(None))).first() is None:
                    raise NotFound(f"no member {member} in this team")
            c.execute(insert(tokens).values(team_id=team_id, member_id=member, role="admin" if admin else "team",
                                            token_hash=hash_token(token), label=label[:100],
                                            created_at=_now()))
        return token

    def revoke_tokens(self, team: str | int) -> int:
        with self.store.write() as c:
            tid = team_row(c, team).id
            return c.execute(update(tokens).where(tokens.c.team_id == tid, tokens.c.revoked_at.is_(None))
                             .values(revoked_at=_now())).rowcount

    def revoke_admin_tokens(self, label: str | None = None) -> int:
        """Withdraw admin tokens (all, or those with ``label``); returns how many."""
        q = update(tokens).where(tokens.c.role == "admin", tokens.c.revoked_at.is_(None))
        if label is not None:
            q = q.where(tokens.c.label == label)
        with self.store.write() as c:
            return c.execute(q.values(revoked_at=_now())).rowcount

    def revoke_token_id(self, token_id: int) -> None:
        with self.store.write() as c:
            if c.execute(update(tokens).where(tokens.c.id == token_id, tokens.c.revoked_at.is_(None))
                         .values(revoked_at=_now())).rowcount != 1:
                raise NotFound(f"no active token {token_id}")

    def token_list(self) -> list[Row]:
        with self.store.read() as c:
            return list(c.execute(select(tokens.c.id, tokens.c.role, tokens.c.label, tokens.c.created_at,
                                         tokens.c.revoked_at, teams.c.name.label("team"),
                                         members.c.name.label("member"), members.c.email)
                                  .select_from(tokens.outerjoin(teams, teams.c.id == tokens.c.team_id)
                                               .outerjoin(members, members.c.id == tokens.c.member_id))
                                  .order_by(tokens.c.id)))

    def authenticate(self, token: str | None) -> Principal | None:
        if not token or len(token) > 200:
            return None
        digest = hash_token(token)
        with self.store.read() as c:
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

    def recovery_member(self, team_name: str, email: str | None = None) -> tuple[Row, Row] | None:
        """``(team, member)`` whose lost token a recovery request names: the approved team of that
        name (ignoring case) and its member with ``email``, or its owner when none is given. None
        when either is unknown or the member has no e-mail."""
        name = (team_name or "").strip().casefold()
        with self.store.read() as c:
            row = next((t for t in team_rows(c) if t.name.casefold() == name), None)
            if row is None or not row.approved:
                return None
            email = (email or "").strip().casefold()
            m = next((m for m in member_rows(c, row.id) if (m.email.casefold() == email if email else m.owner)),
                     None)
        if m is None or not m.email:
            return None
        return row, m

    def recovery_code(self, team_id: int, member_id: int) -> str:
        """A one-time code (valid :data:`RECOVERY_S` seconds) that replaces the member's tokens."""
        with self.store.write() as c:
            return self.new_code(c, team_id, member_id, RECOVERY_S)

    def finish_recovery(self, code: str) -> tuple[str, str, str]:
        """Use a recovery or invitation code once: the member's tokens are revoked and a new one
        issued; ``(team name, member name, new token)``."""
        r = recoveries.c
        with self.store.write() as c:
            row = c.execute(select(recoveries).where(r.code_hash == hash_token(code or ""))).first()
            if row is None or row.used_at is not None or row.expires_at < _now():
                raise NotFound("this link is unknown, used or expired; ask for a new one")
            mid = row.member_id if row.member_id is not None else owner_id(c, row.team_id)
            m = c.execute(select(members).where(members.c.id == mid)).first()
            if m is None or m.removed_at is not None:
                raise NotFound("this link is unknown, used or expired; ask for a new one")
            c.execute(update(recoveries).where(r.id == row.id).values(used_at=_now()))
            c.execute(update(tokens).where(tokens.c.member_id == mid, tokens.c.revoked_at.is_(None))
                      .values(revoked_at=_now()))
            team_name = team_row(c, row.team_id).name
        return team_name, m.name, self.issue_token(row.team_id, member=mid, label="link")

