"""The challenge service, one module per concern, all sharing one unit of work (:class:`Store`):

- :mod:`.challenges`: challenges and phases (settings, window, the guard's defaults);
- :mod:`.teams`: teams and their members (names, owners, invitations);
- :mod:`.tokens`: tokens, authentication, recovery and invitation codes;
- :mod:`.submissions`: uploads, limits and quotas, the team's choice, re-scoring, retention;
- :mod:`.rankings`: a phase's leaderboard (rules, ties, parts, rounding, intervals);
- :mod:`.audit`: the hosts' audit log.

Who may see what is none of theirs: :mod:`boatbench.leaderboard.visibility` decides it for every
route, page and export. The services never score (the workers do) and never print.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from boatbench.leaderboard.services.audit import AuditLog
from boatbench.leaderboard.services.challenges import Challenges
from boatbench.leaderboard.services.errors import LimitReached, NotFound, ServiceError
from boatbench.leaderboard.services.rankings import Rankings
from boatbench.leaderboard.services.store import Store
from boatbench.leaderboard.services.submissions import Submissions
from boatbench.leaderboard.services.teams import Teams
from boatbench.leaderboard.services.tokens import Principal, Tokens

__all__ = ["AuditLog", "Challenges", "LimitReached", "NotFound", "Principal", "Rankings", "ServiceError",
           "Services", "Store", "Submissions", "Teams", "Tokens"]


@dataclass(frozen=True)
class Services:
    """Every service over one :class:`Store` (open with :meth:`open`, end with :meth:`close`)."""

    store: Store
    challenges: Challenges
    teams: Teams
    tokens: Tokens
    submissions: Submissions
    rankings: Rankings
    audit: AuditLog

    #: Each concern's attribute and service class, in the order of the module list above.
    CONCERNS = {"challenges": Challenges, "teams": Teams, "tokens": Tokens, "submissions": Submissions,
                "rankings": Rankings, "audit": AuditLog}

    @classmethod
    def open(cls, url: str, storage: str | Path, *, migrate: bool = True) -> Services:
        """The services of the database ``url`` and the file store under ``storage`` (the schema
        migrated to the head revision first, unless ``migrate`` is False)."""
        store = Store(url, storage, migrate=migrate)
        tokens = Tokens(store)
        return cls(store=store, challenges=Challenges(store), teams=Teams(store, tokens), tokens=tokens,
                   submissions=Submissions(store), rankings=Rankings(store), audit=AuditLog(store))

    def close(self) -> None:
        self.store.close()
