"""Teams and their members: register, add, approve, look up; invite, add and remove members.

A team has one owner (its contact, who invites and removes the others); each member has their own
tokens (:mod:`~boatbench.leaderboard.services.tokens` issues them). Names are checked by
:mod:`~boatbench.leaderboard.names` (look-alikes, invisible and bidirectional characters).
"""

from __future__ import annotations

import re
from typing import Protocol

from sqlalchemy import insert, select, update
from sqlalchemy.engine import Connection, Row

from boatbench.leaderboard.names import NameRefused, check_display_name, name_key
from boatbench.leaderboard.services.errors import NotFound, ServiceError
from boatbench.leaderboard.services.store import Store, now as _now
from boatbench.leaderboard.tables import members, recoveries, teams, tokens


class TokenIssuer(Protocol):
    """What teams need of :class:`~boatbench.leaderboard.services.tokens.Tokens` (which reads this
    module's rows, so this module does not import it)."""

    INVITE_S: float

    def issue_token(self, team: str | int | None = None, *, admin: bool = False, label: str = "",
                    member: int | None = None) -> str: ...

    def new_code(self, c: Connection, team_id: int, member_id: int, valid_s: float) -> str: ...


_EMAIL = re.compile(r"^[^@\s]{1,100}@[^@\s]{1,100}$")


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


def team_row(c: Connection, ref: int | str) -> Row:
    """A team by id or name (``NotFound`` if none)."""
    col = teams.c.id if isinstance(ref, int) else teams.c.name
    row = c.execute(select(teams).where(col == ref)).first()
    if row is None:
        raise NotFound(f"no team {ref!r}")
    return row


def team_rows(c: Connection) -> list[Row]:
    return list(c.execute(select(teams).order_by(teams.c.id)))


def member_rows(c: Connection, team_id: int, removed: bool = False) -> list[Row]:
    """The team's members, the owner first (``removed``: those removed too)."""
    q = select(members).where(members.c.team_id == team_id)
    if not removed:
        q = q.where(members.c.removed_at.is_(None))
    return list(c.execute(q.order_by(members.c.owner.desc(), members.c.id)))


def owner_id(c: Connection, team_id: int) -> int:
    """The id of the team's owner (``NotFound`` if it has none)."""
    mid = c.execute(select(members.c.id).where(members.c.team_id == team_id, members.c.owner.is_(True),
                                               members.c.removed_at.is_(None))).scalar()
    if mid is None:
        raise NotFound(f"team {team_id} has no owner")
    return mid


class Teams:
    """Teams and members in the shared :class:`~boatbench.leaderboard.services.store.Store`;
    ``tokens`` issues the members' tokens and invitation codes."""

    def __init__(self, store: Store, tokens: TokenIssuer):
        self.store = store
        self.tokens = tokens

    def register_team(self, name: str, contact: str, owner: str) -> tuple[int, str]:
        """Self-registration: a team awaiting the hosts' approval, its owner (``owner``: their name,
        1 to 100 characters; ``contact``: their e-mail) and the owner's token (shown once; it works
        once the team is approved)."""
        owner = _check_name(owner, "owner's name")
        contact = _check_email(contact, "contact")
        tid = self.add_team(name, approved=False, contact=contact, owner=owner)
        return tid, self.tokens.issue_token(tid, label="registration")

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
        with self.store.write() as c:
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

    def approve_team(self, team: str | int) -> None:
        tid = self.team(team).id
        with self.store.write() as c:
            c.execute(update(teams).where(teams.c.id == tid).values(approved=True))

    def team(self, ref: int | str) -> Row:
        """A team by id or name."""
        with self.store.read() as c:
            return team_row(c, ref)

    def teams(self) -> list[Row]:
        with self.store.read() as c:
            return team_rows(c)

    def members(self, team_id: int, removed: bool = False) -> list[Row]:
        """The team's members, the owner first (``removed``: those removed too)."""
        with self.store.read() as c:
            return member_rows(c, team_id, removed)

    def _add_member(self, team_id: int, name: str, email: str) -> int:
        name = _check_name(name, "member name")
        email = _check_email(email)
        with self.store.write() as c:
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
        return mid, self.tokens.issue_token(tid, member=mid, label="member")

    def invite_member(self, team_id: int, name: str, email: str) -> tuple[int, str]:
        """The owner's invitation: a new member without a token yet and a one-time code (valid
        :data:`~boatbench.leaderboard.services.tokens.INVITE_S` seconds) that gives them one:
        ``(member id, code)``."""
        mid = self._add_member(team_id, name, email)
        with self.store.write() as c:
            return mid, self.tokens.new_code(c, team_id, mid, self.tokens.INVITE_S)

    def find_member(self, team: str | int, ref: str | int) -> Row:
        """A current member of ``team`` by id or e-mail (ignoring case)."""
        tid = self.team(team).id
        for m in self.members(tid):
            if (isinstance(ref, int) and m.id == ref) or (isinstance(ref, str) and m.email.casefold() == ref.strip().casefold()):
                return m
        raise NotFound(f"no member {ref!r} in this team")

    def remove_member(self, team: str | int, ref: str | int) -> Row:
        """Remove a member (not the owner): their tokens and pending links stop working at once;
        their submissions stay the team's. Returns the member's row."""
        m = self.find_member(team, ref)
        if m.owner:
            raise ServiceError(f"{m.name} is the team's owner and cannot be removed")
        now = _now()
        with self.store.write() as c:
            c.execute(update(members).where(members.c.id == m.id).values(removed_at=now))
            c.execute(update(tokens).where(tokens.c.member_id == m.id, tokens.c.revoked_at.is_(None))
                      .values(revoked_at=now))
            c.execute(update(recoveries).where(recoveries.c.member_id == m.id, recoveries.c.used_at.is_(None))
                      .values(used_at=now))
        return m

