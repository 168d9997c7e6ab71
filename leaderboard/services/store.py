"""The unit of work every service shares: one database engine, its transactions, the file store.

A service method opens one transaction (:meth:`Store.read` or :meth:`Store.write`) for what it
does; a service that needs another's rows inside its own transaction calls that module's row
functions with the same connection (``phase_row(c, id)``), so one action is one transaction.
"""

from __future__ import annotations

import time
from contextlib import AbstractContextManager
from pathlib import Path

from sqlalchemy.engine import Connection

from boatbench.leaderboard import db
from boatbench.leaderboard.storage import BlobStore
from boatbench.leaderboard.uncertainty import SeparationCache


def now() -> float:
    """Unix seconds (UTC): every stored time."""
    return time.time()


class Store:
    """The database (``url``: SQLite or PostgreSQL, migrated to the head revision unless
    ``migrate`` is False) and the content-addressed files under ``storage/blobs``."""

    def __init__(self, url: str, storage: str | Path, *, migrate: bool = True):
        self.url = db.normalize_url(url)
        self.engine = db.make_engine(self.url)
        if migrate:
            db.upgrade(self.engine)
        self.files = BlobStore(Path(storage) / "blobs")
        self.separation = SeparationCache(self.files)

    def read(self) -> AbstractContextManager[Connection]:
        """A read transaction."""
        return db.read(self.engine)

    def write(self) -> AbstractContextManager[Connection]:
        """A write transaction (``BEGIN IMMEDIATE`` on SQLite: writers queue, never fail)."""
        return db.write(self.engine)

    def close(self) -> None:
        self.engine.dispose()
