"""``pamdash db upgrade`` and the refusal to use an unmigrated database."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from alembic.script import ScriptDirectory
from sqlalchemy.orm import Session

from backend.auth.service import LoginThrottle, PasswordChecks, UnknownNames, login
from backend.settings import Settings
from backend.storage.database import (
    DatabaseNotMigratedError,
    alembic_config,
    is_current,
    make_engine,
    require_current,
)

ROOT = Path(__file__).resolve().parents[1]


def pamdash(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    clean = {k: v for k, v in os.environ.items() if not k.startswith(("PAMDASH_", "DATABASE_"))}
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        env={**clean, **env},
        check=False,
    )


HEAD = ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head() or ""


def test_db_upgrade_creates_a_migrated_sqlite_file(tmp_path: Path) -> None:
    data = tmp_path / "clinic-data"
    out = pamdash("db", "upgrade", env={"PAMDASH_DATA_DIR": str(data)})
    assert out.returncode == 0, out.stderr
    assert f"is at revision {HEAD}" in out.stdout
    engine = make_engine(f"sqlite:///{data / 'pamdash.db'}")
    assert is_current(engine)
    require_current(engine)
    again = pamdash("db", "upgrade", env={"PAMDASH_DATA_DIR": str(data)})
    assert again.returncode == 0 and HEAD in again.stdout  # idempotent


def test_db_upgrade_with_a_bad_url_is_one_line_and_exit_2() -> None:
    out = pamdash("db", "upgrade", env={"DATABASE_URL": "postgresql+psycopg://127.0.0.1:1/x"})
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pamdash: error: cannot migrate the database")
    assert "Traceback" not in out.stderr


def test_an_unmigrated_database_is_refused_with_the_fix(tmp_path: Path) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'empty.db'}")
    with pytest.raises(DatabaseNotMigratedError, match="run: pamdash db upgrade"):
        require_current(engine)


def test_settings_default_to_an_sqlite_file_and_take_database_url(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("DATABASE_URL", raising=False)
    monkeypatch.delenv("PAMDASH_DATABASE_URL", raising=False)
    monkeypatch.setenv("PAMDASH_DATA_DIR", str(tmp_path))
    assert Settings().resolved_database_url() == f"sqlite:///{tmp_path / 'pamdash.db'}"
    monkeypatch.setenv("DATABASE_URL", "postgresql+psycopg://127.0.0.1:5432/test")
    assert Settings().resolved_database_url() == "postgresql+psycopg://127.0.0.1:5432/test"


def test_serve_refuses_an_unmigrated_database_and_names_the_fix(tmp_path: Path) -> None:
    out = pamdash("serve", "--port", "1", env={"PAMDASH_DATA_DIR": str(tmp_path)})
    assert out.returncode == 2
    assert out.stderr.strip().endswith("run: pamdash db upgrade")
    assert "Traceback" not in out.stderr


@pytest.mark.slow
def test_serve_with_the_stop_line_s_port_taken_says_so_and_starts_nothing(tmp_path: Path) -> None:
    """The emergency stop's line (docs/api.md) cannot listen: one sentence, no server."""
    env = {"PAMDASH_DATA_DIR": str(tmp_path)}
    assert pamdash("db", "upgrade", env=env).returncode == 0
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        out = pamdash("serve", "--port", "1", env={**env, "PAMDASH_STOP_PORT": str(port)})
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        f"pamdash: error: port {port} for the emergency stop's line cannot be used (Address "
        "already in use): free it, or set PAMDASH_STOP_PORT to another port"
    ]


@pytest.mark.slow
def test_users_create_prints_a_generated_password_that_logs_in(tmp_path: Path) -> None:
    env = {"PAMDASH_DATA_DIR": str(tmp_path)}
    assert pamdash("db", "upgrade", env=env).returncode == 0
    args = ("users", "create", "--username", "t.new", "--full-name", "T New", "--role", "therapist")
    out = pamdash(*args, env=env)
    assert out.returncode == 0, out.stderr
    password = out.stdout.split("password '")[1].split("'")[0]
    engine = make_engine(f"sqlite:///{tmp_path / 'pamdash.db'}")
    with Session(engine) as db:
        throttle = LoginThrottle(UnknownNames(), PasswordChecks(workers=1, queue=0))
        done = login(db, "t.new", password, attempts=5, throttle=throttle)
        assert done.user.role == "therapist"
    engine.dispose()
    again = pamdash(*args, env=env)
    assert again.returncode == 2 and "taken" in again.stderr and "Traceback" not in again.stderr


@pytest.mark.slow
def test_serve_in_a_folder_without_its_data_folder_says_what_to_run(tmp_path: Path) -> None:
    """A fresh folder (no ./data): one sentence naming the fix, never a traceback."""
    out = pamdash("serve", "--port", "1", env={"PAMDASH_DATA_DIR": str(tmp_path / "data")})
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert "data folder" in lines[0] and "run: pamdash db upgrade" in lines[0]
    assert not (tmp_path / "data").exists()  # nothing half-made
    unreachable = pamdash("serve", env={"DATABASE_URL": "postgresql+psycopg://127.0.0.1:1/x"})
    assert unreachable.returncode == 2 and "Traceback" not in unreachable.stderr
    assert len(unreachable.stderr.strip().splitlines()) == 1
    assert "cannot be opened" in unreachable.stderr
