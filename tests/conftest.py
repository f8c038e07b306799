"""Shared fixtures: the calibrated paper twin and controller setups on it, and databases.

The PostgreSQL runs are required, not skipped: these machines run PostgreSQL at
127.0.0.1:5432 (trust authentication; elsewhere ``PAMDASH_TEST_POSTGRES``, see
``tests/databases.py``); tests get databases of their own, dropped afterwards.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from pamcore.controllers import ControllerSetup
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples, trajectory_named
from tests.databases import create_pg, drop_pg, drop_templates, migrate, pg_template


@pytest.fixture(scope="session")
def paper_twin() -> PlantConfig:
    return PlantConfig.paper_twin()


@pytest.fixture(scope="session")
def passive_setup(paper_twin: PlantConfig) -> ControllerSetup:
    samples = desired_samples(trajectory_named("passive"), 0.01)
    return ControllerSetup(pam_model(paper_twin), samples, nodes=10, seed=0)


@pytest.fixture(scope="session")
def sine_setup(paper_twin: PlantConfig) -> ControllerSetup:
    samples = desired_samples(trajectory_named("paper-sine"), 0.01)
    return ControllerSetup(pam_model(paper_twin), samples, nodes=10, seed=0)


_databases = itertools.count()


@pytest.fixture(scope="session")
def postgres_url() -> Iterator[str]:
    """One PostgreSQL database for the whole test session."""
    name = f"pamdash_test_{os.getpid()}"
    yield create_pg(name)
    drop_pg(name)


@pytest.fixture(params=["sqlite", "postgresql"])
def empty_database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A new, empty database for one test: an SQLite file, then a PostgreSQL database."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'pamdash.db'}"
        return
    name = f"pamdash_test_{os.getpid()}_{next(_databases)}"
    yield create_pg(name)
    drop_pg(name)


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A new database at the newest migration for one test, SQLite then PostgreSQL: a copy
    of one migrated once per run (``tests/databases.py``)."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'pamdash.db'}"
        migrate(url)
        yield url
        return
    name = f"pamdash_test_{os.getpid()}_{next(_databases)}"
    yield create_pg(name, template=pg_template())
    drop_pg(name)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tiers a test's fixtures and place decide: ``postgres`` for a test on the
    PostgreSQL server, ``e2e`` and ``alone`` for the browser suite (``realtime``, ``slow``
    and the serial emulator's ``alone`` are marked by hand, where the test is)."""
    for item in items:
        callspec = getattr(item, "callspec", None)
        params = callspec.params.values() if callspec is not None else ()
        on_postgres = any(isinstance(p, str) and p == "postgresql" for p in params)
        if on_postgres or (
            isinstance(item, pytest.Function) and "postgres_url" in item.fixturenames
        ):
            item.add_marker(pytest.mark.postgres)
        if "e2e" in item.path.relative_to(Path(__file__).parent).parts:
            item.add_marker(pytest.mark.e2e)
            item.add_marker(pytest.mark.alone)  # Chromium draws the 3D hand in software here


def pytest_sessionfinish() -> None:
    drop_templates()
