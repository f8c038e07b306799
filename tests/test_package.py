"""What ships: the compose file against the Compose Specification's schema, and the wheel,
installed into a fresh virtual environment, migrating a database and serving the dashboard.

These machines have no Docker engine, so ``docker compose config`` cannot run here: the
compose file is checked against the specification's JSON schema instead
(``tests/schemas/compose-spec.json``: ``compose/config/compose_spec.json`` of the docker-compose
1.29.2 wheel, from the compose-spec project, Apache-2.0). The Dockerfile's Python stages do
what the wheel test does: build the wheel with the built dashboard, install it without the
source tree, ``pamdash db upgrade``, ``pamdash serve``.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import sysconfig
import time
from pathlib import Path
from typing import Any

import httpx
import jsonschema
import pytest
import yaml

from tests.live_server import free_port

ROOT = Path(__file__).resolve().parents[1]


def _compose() -> dict[str, Any]:
    loaded: dict[str, Any] = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    return loaded


def _compose_errors(compose: dict[str, Any]) -> list[str]:
    schema = json.loads((ROOT / "tests" / "schemas" / "compose-spec.json").read_text())
    validator = jsonschema.Draft201909Validator(schema)
    errors = validator.iter_errors(compose)
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in errors]


def test_the_compose_file_is_valid_compose_with_real_time_scheduling() -> None:
    compose = _compose()
    assert _compose_errors(compose) == []
    assert compose["services"]["app"]["cap_add"] == ["SYS_NICE"]
    # The schema is live: a service key compose does not know is refused.
    broken = copy.deepcopy(compose)
    broken["services"]["app"]["cap_added"] = ["SYS_NICE"]
    assert any("cap_added" in e for e in _compose_errors(broken))


def test_the_image_runs_the_wheel_as_a_user_and_checks_its_health() -> None:
    lines = (ROOT / "Dockerfile").read_text().splitlines()
    last_from = max(i for i, line in enumerate(lines) if line.startswith("FROM "))
    final = lines[last_from:]
    assert any(line.startswith("USER ") and "root" not in line for line in final)
    assert any(line.startswith("HEALTHCHECK ") for line in final)
    assert any("/api/v1/health" in line for line in final)
    assert any("requirements.lock" in line for line in final)
    assert not any("requirements-dev.lock" in line or "-e ." in line for line in lines)


def _run(args: list[str], **kwargs: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, capture_output=True, text=True, check=False, timeout=600, **kwargs)


@pytest.mark.slow
def test_the_wheel_installed_alone_migrates_and_serves_the_dashboard(tmp_path: Path) -> None:
    """The wheel is built from this checkout (the dashboard built first, ``make test`` does)
    and installed with ``--no-deps`` into a new venv; its dependencies come from the
    development venv's site-packages, put on the path by a ``.pth`` file (no network, no
    reinstall of numba and scipy). That path holds no pamdash: the editable install's own
    ``.pth`` is not read from there, so ``backend`` is the wheel's."""
    assert (ROOT / "frontend" / "dist" / "index.html").is_file(), "make frontend first"
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip"]
    built = _run([*pip, "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)])
    assert built.returncode == 0, built.stderr
    (wheel,) = wheels.glob("pamdash-*.whl")

    venv = tmp_path / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = Path(_run([str(python), "-c", purelib]).stdout.strip())
    (site / "dev-dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    installed = _run([*pip, "--python", str(python), "install", "-q", "--no-deps", str(wheel)])
    assert installed.returncode == 0, installed.stderr

    work = tmp_path / "work"  # not the checkout: nothing found from the current folder
    work.mkdir()
    locate = (
        "import backend.app as a, backend.storage.database as d; "
        "print(a.FRONTEND_DIST, d.MIGRATIONS)"
    )
    where = _run([str(python), "-c", locate], cwd=work)
    assert where.returncode == 0, where.stderr
    packaged = [str(site / "backend" / "dashboard"), str(site / "backend" / "migrations")]
    assert where.stdout.split() == packaged

    port, line_port = free_port(), free_port()
    env = {
        **os.environ,
        "PAMDASH_DATA_DIR": str(tmp_path / "data"),
        "PAMDASH_PORT": str(port),
        "PAMDASH_HAND_VIEW_PORT": "0",
        "PAMDASH_STOP_PORT": str(line_port),
    }
    env.pop("DATABASE_URL", None)
    pamdash = str(venv / "bin" / "pamdash")
    upgraded = _run([pamdash, "db", "upgrade"], cwd=work, env=env)
    assert upgraded.returncode == 0, upgraded.stderr
    assert (tmp_path / "data" / "pamdash.db").is_file()

    log = (tmp_path / "serve.log").open("w")
    server = subprocess.Popen(
        [pamdash, "serve"], cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120.0
        while True:
            assert server.poll() is None, (tmp_path / "serve.log").read_text()
            try:
                if httpx.get(f"{base}/api/v1/health", timeout=2.0).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, "the server did not come up"
            time.sleep(0.2)
        page = httpx.get(f"{base}/", timeout=10.0)
        assert page.status_code == 200
        assert page.text == (ROOT / "frontend" / "dist" / "index.html").read_text()
        asset = next((ROOT / "frontend" / "dist" / "assets").glob("*.js"))
        served = httpx.get(f"{base}/assets/{asset.name}", timeout=10.0)
        assert served.status_code == 200 and served.content == asset.read_bytes()
        line = httpx.get(f"http://127.0.0.1:{line_port}/health", timeout=10.0)
        assert line.json() == {"status": "ok"}  # the emergency stop's line, from the wheel
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(30)
        log.close()
