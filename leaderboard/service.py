"""The challenge service as one object: :class:`Board`, for the admin commands, the demo, the
scripts and the tests.

The service itself is :mod:`boatbench.leaderboard.services`, one module per concern over one
shared :class:`~boatbench.leaderboard.services.store.Store`; the web application and the workers
use those directly. A :class:`Board` opens them (``board.services``) and offers each service's
public methods under their own names: ``board.add_team(...)`` is
``board.services.teams.add_team(...)``. This module also gathers the names callers import
(the refusals, :class:`Principal`, the phase settings' limits).
"""

from __future__ import annotations

import functools
from pathlib import Path

from sqlalchemy.engine import Engine

from boatbench.leaderboard.services import Services
from boatbench.leaderboard.services.challenges import (  # noqa: F401 - the names callers import
    DEFAULT_MAX_FAILED_PER_DAY, DEFAULT_SHOWN_DECIMALS, EDITABLE, HARD_MAX_BYTES, HIDDEN_GT_MAX_ATTEMPTS,
    HIDDEN_GT_MAX_TOTAL, HIDDEN_GT_MIN_COVERAGE, MAX_SHOWN_DECIMALS, REVEALS, RULES, check_ground_truth, fmt_utc)
from boatbench.leaderboard.services.errors import LimitReached, NotFound, ServiceError  # noqa: F401
from boatbench.leaderboard.services.submissions import STATUSES, storage_refusal, utc_day_start  # noqa: F401
from boatbench.leaderboard.services.tokens import Principal  # noqa: F401
from boatbench.leaderboard.storage import BlobStore
from boatbench.leaderboard.uncertainty import SeparationCache


class Board:
    """The services of one database and file store, as one object (see the module's docstring)."""

    def __init__(self, url: str, storage: str | Path, *, migrate: bool = True):
        self.services = Services.open(url, storage, migrate=migrate)

    @property
    def url(self) -> str:
        return self.services.store.url

    @property
    def engine(self) -> Engine:
        return self.services.store.engine

    @property
    def files(self) -> BlobStore:
        return self.services.store.files

    @property
    def separation(self) -> SeparationCache:
        return self.services.store.separation

    def close(self) -> None:
        self.services.close()


def _forward(concern: str, name: str, method):
    @functools.wraps(method)
    def call(self, *args, **kwargs):
        return getattr(getattr(self.services, concern), name)(*args, **kwargs)
    return call


def _public_methods(cls) -> list[str]:
    return [n for n, v in vars(cls).items() if not n.startswith("_") and callable(v)]


for _concern, _cls in Services.CONCERNS.items():
    for _name in _public_methods(_cls):
        assert not hasattr(Board, _name), f"{_name} is offered by two services"
        setattr(Board, _name, _forward(_concern, _name, getattr(_cls, _name)))
