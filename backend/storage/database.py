"""Engines and migrations: SQLite by default (WAL, foreign keys on), PostgreSQL by URL."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.exc import OperationalError

_PACKAGED = Path(__file__).resolve().parents[1] / "migrations"
MIGRATIONS = _PACKAGED if _PACKAGED.is_dir() else Path(__file__).resolve().parents[2] / "migrations"
"""The Alembic scripts: package data in an installed wheel (``backend/migrations``, see
``pyproject.toml``), ``migrations/`` beside the packages in a source checkout."""


def make_engine(url: str, pool_size: int = 10, max_overflow: int = 40) -> Engine:
    """An engine for ``url``; SQLite gets WAL journaling, synced commits and enforced
    foreign keys.

    The default pool is sized for the server's worker threads (40), so a burst of requests
    waits for a connection rather than failing; past 5 s it is a 503 (shed, not queued for
    minutes). The live sessions have an engine of their own (``backend.app``), so requests
    cannot take the connections the recording needs.
    """
    engine = create_engine(url, pool_size=pool_size, max_overflow=max_overflow, pool_timeout=5)
    if engine.dialect.name == "sqlite":

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_connection: Any, _record: Any) -> None:
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA foreign_keys=ON")
            # Every commit on disk before it returns: NORMAL (WAL) could lose more than the
            # last second of a session to a power loss. Costs ~9 ms per chunk commit, ~3 ms
            # per API write (benchmarks/bench_sqlite_sync.py, docs/performance.md).
            cursor.execute("PRAGMA synchronous=FULL")
            cursor.close()

    return engine


def alembic_config(url: str) -> Config:
    config = Config()  # alembic.ini is for the alembic command in a checkout; not needed here
    config.set_main_option("script_location", str(MIGRATIONS))
    config.set_main_option("sqlalchemy.url", url)
    return config


def upgrade(url: str, revision: str = "head") -> str | None:
    """Migrate the database at ``url`` (``pamdash db upgrade``); its revision after."""
    if url.startswith("sqlite:///"):
        Path(url.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    command.upgrade(alembic_config(url), revision)
    engine = create_engine(url)
    try:
        with engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()
    finally:
        engine.dispose()


class DatabaseNotMigratedError(RuntimeError):
    """The database is not at the newest migration; the message says what to run."""


def require_current(engine: Engine) -> None:
    """Refuse to go on with a database that is not fully migrated.

    Raises:
        DatabaseNotMigratedError: naming the command that fixes it (also when there is
            no database yet, or it cannot be opened).
    """
    shown = engine.url.render_as_string(hide_password=True)
    file = engine.url.database
    if engine.dialect.name == "sqlite" and file and file != ":memory:":
        folder = Path(file).parent
        if not folder.is_dir():
            raise DatabaseNotMigratedError(
                f"there is no database yet: the data folder {folder} does not exist; "
                "run: pamdash db upgrade (it creates the folder and the database)"
            )
    try:
        current = is_current(engine)
    except OperationalError as exc:
        first = str(exc.orig or exc).strip().splitlines()[0]
        raise DatabaseNotMigratedError(
            f"the database at {shown} cannot be opened ({first}); check the URL or the "
            "data folder, then run: pamdash db upgrade"
        ) from None
    if not current:
        raise DatabaseNotMigratedError(
            f"the database at {shown} is not "
            "migrated to this version of pamdash; run: pamdash db upgrade"
        )


def is_current(engine: Engine) -> bool:
    """Whether the database is migrated to the newest revision."""
    head = ScriptDirectory.from_config(alembic_config(str(engine.url))).get_current_head()
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision() == head
