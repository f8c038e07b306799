"""The tests' databases: PostgreSQL where ``PAMDASH_TEST_POSTGRES`` says, and new
databases at the newest migration made by copying one migrated once per test run.

Migrating a new database takes about a second (PostgreSQL more under load); a copy of a
migrated one takes a tenth of that: PostgreSQL's ``CREATE DATABASE ... TEMPLATE``, or a
file copy for SQLite. The copies are what :func:`~backend.storage.database.upgrade` would
have built (the template is built by it); the migrations themselves are tested from an
empty database in ``tests/test_storage.py`` and ``tests/test_db_cli.py``.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from pathlib import Path

import psycopg
import pytest
from sqlalchemy.engine import URL

from backend.storage.database import upgrade

PG_ADMIN = os.environ.get("PAMDASH_TEST_POSTGRES", "host=127.0.0.1 port=5432 dbname=test")
"""A libpq connection string to an existing database of the server the tests use; the
role needs CREATEDB. The tests make databases of their own beside it and drop them."""


def _admin() -> psycopg.Connection[tuple[object, ...]]:
    try:
        return psycopg.connect(PG_ADMIN, autocommit=True, connect_timeout=5)
    except psycopg.OperationalError as exc:
        first = str(exc).strip().splitlines()[0]
        pytest.fail(
            f"PostgreSQL not reachable with PAMDASH_TEST_POSTGRES={PG_ADMIN!r} ({first}): "
            "start it, or point the variable at one; pytest -m 'not postgres' runs the rest",
            pytrace=False,
        )


@functools.cache
def _server() -> URL:
    with _admin() as conn:
        info = conn.info
        return URL.create(
            "postgresql+psycopg",
            username=info.user,
            password=info.password or None,
            host=info.host,
            port=info.port,
        )


def pg_url(name: str) -> str:
    """The SQLAlchemy URL of database ``name`` on the tests' PostgreSQL server."""
    return _server().set(database=name).render_as_string(hide_password=False)


def create_pg(name: str, template: str | None = None) -> str:
    """A new PostgreSQL database ``name`` (empty, or a copy of ``template``); its URL."""
    with _admin() as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        conn.execute(f'CREATE DATABASE "{name}"' + (f' TEMPLATE "{template}"' if template else ""))
    return pg_url(name)


def drop_pg(name: str) -> None:
    with _admin() as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@functools.cache
def pg_template() -> str:
    """The name of a PostgreSQL database migrated to the newest revision, made once per
    test run (dropped at its end by ``tests/conftest.py``)."""
    name = f"pamdash_template_{os.getpid()}"
    upgrade(create_pg(name))
    return name


@functools.cache
def _sqlite_template() -> Path:
    path = Path(tempfile.mkdtemp(prefix="pamdash-template-")) / "pamdash.db"
    upgrade(f"sqlite:///{path}")
    return path


def migrate(url: str) -> None:
    """Bring the new database at ``url`` to the newest migration: an SQLite file not
    there yet becomes a copy of the template, anything else is upgraded (a no-op for a
    copy of :func:`pg_template`)."""
    if url.startswith("sqlite:///"):
        path = Path(url.removeprefix("sqlite:///"))
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(_sqlite_template(), path)
            return
    upgrade(url)


def drop_templates() -> None:
    """Drop what :func:`pg_template` and the SQLite template made (at the run's end)."""
    if pg_template.cache_info().currsize:
        drop_pg(pg_template())
    if _sqlite_template.cache_info().currsize:
        shutil.rmtree(_sqlite_template().parent, ignore_errors=True)
