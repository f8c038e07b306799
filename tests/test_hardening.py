"""Hardening (issue 13): what a client sends cannot break the server, nor show it what is
not its own. One test per defect of the issue; each failed on the main of 2026-12-17."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.api_helpers import ApiRig, api_rig


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[ApiRig]:
    with api_rig(f"sqlite:///{tmp_path / 'pamdash.db'}", tmp_path) as r:
        yield r


def _json_operations(rig: ApiRig) -> list[tuple[str, str]]:
    schema = rig.client.get("/api/v1/openapi.json").json()
    return [
        (method.upper(), re.sub(r"\{[^}]+\}", "1", path))
        for path, item in schema["paths"].items()
        for method, op in item.items()
        if "application/json" in op.get("requestBody", {}).get("content", {})
    ]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_are_a_422_that_encodes_on_every_json_endpoint(
    rig: ApiRig, literal: str
) -> None:
    """Defect 2: ``{"username": NaN}`` gave a 500 (the 422 could not encode the NaN)."""
    admin = rig.admin()
    operations = _json_operations(rig)
    assert len(operations) >= 9
    for method, path in operations:
        r = rig.client.request(
            method, path, headers={**admin, "Content-Type": "application/json"},
            content=f'{{"username": {literal}, "password": "x", "peak_rad": {literal}}}',
        )  # fmt: skip
        assert r.status_code == 422, (method, path, r.status_code, r.text)
        (error,) = json.loads(r.text)["detail"]
        assert error["type"] == "json_invalid" and literal in error["msg"], (path, error)
