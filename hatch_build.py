"""The wheel's package data: the migrations and the built dashboard, so that an installed
wheel migrates (``pamdash db upgrade``) and serves the dashboard with no source checkout.

Found there by ``backend/storage/database.py`` (``MIGRATIONS``) and ``backend/app.py``
(``FRONTEND_DIST``). An editable install (``make``'s venv) reads both from the checkout,
so it needs no dashboard built; a wheel does (``make frontend``, or the Dockerfile's Node
stage).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

PACKAGE_DATA = {"migrations": "backend/migrations", "frontend/dist": "backend/dashboard"}


class PackageDataHook(BuildHookInterface):
    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if version == "editable":
            return
        root = Path(self.root)
        if not (root / "frontend" / "dist" / "index.html").is_file():
            raise FileNotFoundError(
                "the dashboard is not built (frontend/dist/index.html): run make frontend first"
            )
        for source, target in PACKAGE_DATA.items():
            build_data["force_include"][str(root / source)] = target
