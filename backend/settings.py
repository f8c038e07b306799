"""pamdash's settings: one ``Settings``, from the environment and an optional file.

Read once (:func:`get_settings`), after the full-stack-fastapi-template's
``core/config.py``. Every field has an embedded default, so ``make run`` needs
no configuration: an SQLite file in ``./data``, the simulated glove, localhost.
"""

from __future__ import annotations

import os
import socket
from functools import lru_cache
from pathlib import Path
from typing import Annotated

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Environment variables are ``PAMDASH_<FIELD>``; ``DATABASE_URL`` also works.

    The file ``pamdash.env`` in the working directory, if present, is read too
    (``KEY=value`` lines); the environment wins over it.
    """

    model_config = SettingsConfigDict(env_prefix="PAMDASH_", env_file="pamdash.env", extra="ignore")

    data_dir: Path = Path("data")
    """Where the SQLite database and other local files live."""
    database_url: str | None = Field(
        default=None, validation_alias=AliasChoices("DATABASE_URL", "PAMDASH_DATABASE_URL")
    )
    """SQLAlchemy URL; an SQLite file in ``data_dir`` when unset."""
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 8000
    hand_view_port: Annotated[int, Field(ge=0, le=65535)] = 8090
    """Port base of the 3D hand's viser servers: station n listens on loopback at
    base + n (0: ports chosen by the system). Browsers reach them through the API."""
    stop_line: bool = True
    """Serve the emergency stop on a process and port of its own as well (the stop line,
    ``backend.sessions.stop_line``), beside the API's own stop routes."""
    settle_heap: bool = True
    """Once started, collect the server's garbage and freeze what survived
    (``hardware.priority.settle_heap``): a later full collection walks only what came
    after, instead of holding every telemetry stream for ~170 ms."""
    stop_port: Annotated[int, Field(ge=0, le=65535)] = 8001
    """The stop line's port, on ``host`` (0: chosen by the system). The dashboard finds it
    in ``/api/v1/auth/me``; behind a TLS proxy it needs a TLS port of its own."""
    idle_timeout_s: Annotated[float, Field(gt=0)] = 15 * 60.0
    """A login unused this long is logged off."""
    secure_cookies: bool = False
    """Mark the session cookie Secure; set it when a TLS proxy sits in front."""
    unattended_pause_s: Annotated[float, Field(gt=0)] = 15.0
    """A running session with no authorised viewer for this long pauses (vents)."""
    identify_hand: bool = True
    """A session whose request does not say (``controller.hand_model`` unset) starts with
    the 13 s identification of the patient's hand, for controllers with a hand model."""
    telemetry_hz: Annotated[float, Field(ge=30, le=60)] = 50.0
    """Display rate of live telemetry (the loop runs faster)."""
    login_attempts: Annotated[int, Field(ge=1)] = 5
    """Failed logins in a row after which an account is locked for a while."""
    password_check_workers: Annotated[int, Field(ge=1, le=64)] = Field(
        default_factory=lambda: max(1, (os.cpu_count() or 2) // 2)
    )
    """Logins whose password (argon2, ~0.3 s of a core and 64 MiB each) is checked at once;
    by default half the cores, so a flood of logins leaves the rest to the session."""
    password_check_queue: Annotated[int, Field(ge=0, le=1000)] = 8
    """Logins that may wait for a check; more at once are refused (503, ``Retry-After``)."""
    request_threads: Annotated[int, Field(ge=1, le=256)] = 8
    """Requests handled at once in threads (the database's work); more wait their turn on
    the event loop, which costs nothing. Each thread beside it takes the interpreter in turn
    with the event loop that sends telemetry, so a few keep telemetry on time under load
    (Starlette's default is 40)."""
    rate_limit_per_s: Annotated[float, Field(ge=0)] = 20.0
    """API requests per second a client address may send, sustained (0: no limit); beyond
    it, 429 with ``Retry-After``. The dashboard sends a few; emergency stops are exempt."""
    rate_limit_burst: Annotated[int, Field(ge=1)] = 60
    """Requests a client address may send at once before the rate applies."""
    server_id: Annotated[str, Field(min_length=1, max_length=128)] = Field(
        default_factory=socket.gethostname
    )
    """This server's name among several on one database (default: the computer's host
    name). Runs are stamped with it, and on start-up a server marks as aborted only the
    live runs it started itself (``docs/deploy.md``)."""
    fhir_system_base: Annotated[str, Field(pattern=r"^(urn:[A-Za-z0-9.-]+|https?://\S+)$")] = (
        "urn:pamdash"
    )
    """Base of the FHIR export's identifier and code systems (``docs/fhir.md``): set it to a
    URL your organisation controls, so that two clinics' patient codes never collide."""

    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'pamdash.db').resolve()}"


@lru_cache
def get_settings() -> Settings:
    return Settings()
