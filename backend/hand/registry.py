"""The stations' 3D hands: one :class:`~backend.hand.scene.HandScene` per glove station,
on loopback, reached by browsers only through :mod:`backend.hand.proxy`."""

from __future__ import annotations

import ipaddress
import threading

from backend.hand.scene import HandScene
from pamcore.exceptions import ParameterError


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class HandViews:
    """One :class:`HandScene` per glove station, created on first use, loopback only.

    Station ``n`` asks for port ``base_port + n`` (viser moves on to the next free
    port if it is taken; ``base_port=0`` lets the system choose every port). The
    servers have no authentication, so only loopback hosts are accepted and browsers
    reach them through ``backend.hand.proxy``.
    """

    def __init__(self, host: str = "127.0.0.1", base_port: int = 8090) -> None:
        """Args:
            host: loopback address to bind every scene to.
            base_port: port of station 0; ``0`` for system-chosen ports.

        Raises:
            ParameterError: for a host that is not loopback or a port outside 0-65535.
        """
        if not _is_loopback(host):
            raise ParameterError(
                "host",
                f"must be a loopback address (the 3D view has no authentication), got {host!r}",
            )
        if not 0 <= base_port <= 65535:
            raise ParameterError("base_port", f"must be in [0, 65535], got {base_port}")
        self._host = host
        self._base_port = base_port
        self._scenes: dict[int, HandScene] = {}
        self._lock = threading.Lock()

    @property
    def host(self) -> str:
        """The loopback address every scene is bound to."""
        return self._host

    def scene(self, station_id: int) -> HandScene:
        """The scene of ``station_id``, started now if it has none yet.

        Raises:
            ParameterError: for a negative station id.
        """
        if station_id < 0:
            raise ParameterError("station_id", f"must be >= 0, got {station_id}")
        with self._lock:
            scene = self._scenes.get(station_id)
            if scene is None:
                port = self._base_port + station_id if self._base_port else 0
                scene = HandScene(self._host, port, label=f"Station {station_id}")
                self._scenes[station_id] = scene
            return scene

    def get(self, station_id: int) -> HandScene | None:
        """The scene of ``station_id`` if it has been started, else ``None`` (never starts one)."""
        with self._lock:
            return self._scenes.get(station_id)

    def ports(self) -> dict[int, int]:
        """Port of every started scene, by station id."""
        with self._lock:
            return {station: scene.port for station, scene in self._scenes.items()}

    def stop_all(self) -> None:
        """Stop every scene; a later :meth:`scene` starts a fresh one."""
        with self._lock:
            scenes = list(self._scenes.values())
            self._scenes.clear()
        for scene in scenes:
            scene.stop()
