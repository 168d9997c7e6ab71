"""Database engines (SQLite by default, PostgreSQL by URL) and schema migrations.

SQLite runs in WAL mode with a busy timeout; every transaction that writes starts with
``BEGIN IMMEDIATE`` (use :func:`write`), so concurrent writers queue instead of failing.
PostgreSQL URLs use psycopg 3 (``postgresql+psycopg://user:pass@host/db``; a plain
``postgresql://`` URL is rewritten to that driver). JSON columns are written by :func:`json_text`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path

from sqlalchemy import create_engine, event, text
from sqlalchemy.engine import Connection, Engine

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
SQLITE_BUSY_TIMEOUT_MS = 30_000
# Any constant: the key of the PostgreSQL advisory lock held while migrating.
_PG_MIGRATION_LOCK = 0x626F6174


def default_home() -> Path:
    """The folder of the default database and files: $BOATBENCH_LEADERBOARD_HOME, else
    $XDG_DATA_HOME/boatbench/leaderboard, else ~/.local/share/boatbench/leaderboard."""
    env = os.environ.get("BOATBENCH_LEADERBOARD_HOME")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base).expanduser() / "boatbench" / "leaderboard"


def default_url(home: Path | None = None) -> str:
    return f"sqlite:///{(home or default_home()) / 'leaderboard.db'}"


def normalize_url(url: str) -> str:
    """Accept ``postgresql://`` and ``postgres://`` and pick the psycopg 3 driver."""
    for prefix in ("postgresql://", "postgres://"):
        if url.startswith(prefix):
            return "postgresql+psycopg://" + url[len(prefix):]
    return url


def finite(value):
    """``value`` with every float that is not finite (NaN, infinities) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def json_text(value) -> str:
    """The text of a JSON column's value: standard JSON, so numbers that are not finite become
    ``null`` (PostgreSQL's ``json`` type refuses ``NaN``; the ranking and the pages treat a missing
    value and NaN alike)."""
    return json.dumps(finite(value), allow_nan=False, ensure_ascii=False, separators=(",", ":"))


def is_sqlite(engine: Engine) -> bool:
    return engine.dialect.name == "sqlite"


def make_engine(url: str) -> Engine:
    """An engine for ``url``; for SQLite the file's folder is created and WAL mode set."""
    url = normalize_url(url)
    if url.startswith("sqlite"):
        path = url.split("///", 1)[1] if "///" in url else ""
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(url, json_serializer=json_text,
                               connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})

        @event.listens_for(engine, "connect")
        def _on_connect(dbapi_conn, _record):
            # Let SQLAlchemy's begin event below emit BEGIN itself (pysqlite's own is lazy).
            dbapi_conn.isolation_level = None
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()

        @event.listens_for(engine, "begin")
        def _on_begin(conn):
            mode = conn.get_execution_options().get("sqlite_begin", "DEFERRED")
            conn.exec_driver_sql(f"BEGIN {mode}")

        return engine
    return create_engine(url, json_serializer=json_text, pool_pre_ping=True, pool_size=5, max_overflow=10)


@contextlib.contextmanager
def write(engine: Engine):
    """A write transaction: ``BEGIN IMMEDIATE`` on SQLite, a normal one on PostgreSQL."""
    with engine.connect() as conn:
        if is_sqlite(engine):
            conn.execution_options(sqlite_begin="IMMEDIATE")
        with conn.begin():
            yield conn


@contextlib.contextmanager
def read(engine: Engine):
    with engine.connect() as conn:
        with conn.begin():
            yield conn


def _alembic_config(engine: Engine, conn: Connection):
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("sqlalchemy.url", engine.url.render_as_string(hide_password=False).replace("%", "%%"))
    cfg.attributes["connection"] = conn
    return cfg


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Bring the schema to ``revision`` (idempotent; safe when several processes start at once)."""
    from alembic import command

    if is_sqlite(engine):
        lock_path = _sqlite_lock_path(engine)
        with _file_lock(lock_path):
            with engine.connect() as conn:
                command.upgrade(_alembic_config(engine, conn), revision)
                conn.commit()
        return
    with engine.connect() as conn:
        conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": _PG_MIGRATION_LOCK})
        conn.commit()
        try:
            command.upgrade(_alembic_config(engine, conn), revision)
            conn.commit()
        finally:
            conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": _PG_MIGRATION_LOCK})
            conn.commit()


def current_revision(engine: Engine) -> str | None:
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def head_revision() -> str:
    from alembic.config import Config
    from alembic.script import ScriptDirectory

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    return ScriptDirectory.from_config(cfg).get_current_head()


def _sqlite_lock_path(engine: Engine) -> Path | None:
    db = engine.url.database
    if not db or db == ":memory:":
        return None
    return Path(db + ".migrate.lock")


@contextlib.contextmanager
def _file_lock(path: Path | None):
    if path is None:
        yield
        return
    import fcntl

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
