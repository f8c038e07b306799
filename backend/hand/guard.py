"""Only the API's proxy reaches a station's viser server: a per-process secret.

viser has no authentication: its server (viser 1.1.1, ``infra/_infra.py``) answers any
HTTP request or WebSocket handshake on its port, from any local process and from a page
of any Origin in a browser on the machine. Loopback binding (:mod:`backend.hand.registry`)
keeps other machines out, not other processes. So every viser server this process starts
refuses an opening handshake (HTTP or WebSocket) unless it carries
:data:`PROXY_HEADER` with this process's secret, drawn at import from the operating
system's random source and never written anywhere, and refuses any that carries an
``Origin`` header (a browser's; the proxy sends none). A refusal is HTTP 403.

viser offers no hook for its opening handshake: it hands its own ``process_request``
to ``websockets.asyncio.server.serve``. :func:`install` therefore gives viser's server
module a ``serve`` that puts the check in front of viser's ``process_request`` and
changes nothing else; it touches no other user of ``websockets`` in the process.
``tests/test_hand_view.py`` connects without the secret and from an Origin and expects
the refusal, so a viser release that serves differently fails there, not silently.
"""

from __future__ import annotations

import hmac
import http
import secrets
import types
from collections.abc import Awaitable, Callable
from typing import Any

import websockets.asyncio.server
import websockets.datastructures
import websockets.exceptions
from viser.infra import _infra
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

PROXY_HEADER = "X-Pamdash-Proxy"
"""The request header that carries :data:`_SECRET` from the proxy to viser."""

_SECRET = secrets.token_urlsafe(32)

ProcessRequest = Callable[
    [ServerConnection, Request], "Response | Awaitable[Response | None] | None"
]


def proxy_headers() -> dict[str, str]:
    """The headers a request to this process's viser servers needs (the proxy's)."""
    return {PROXY_HEADER: _SECRET}


def refusal(request: Request) -> str | None:
    """Why a handshake to a viser server is refused, or ``None`` when it may pass."""
    if "Origin" in request.headers:
        return "the 3D view is reached through pamdash's API only, not from a page"
    if not hmac.compare_digest(request.headers.get(PROXY_HEADER, ""), _SECRET):
        return "the 3D view is reached through pamdash's API only"
    return None


def _guarded(process_request: ProcessRequest | None) -> ProcessRequest:
    async def check(connection: ServerConnection, request: Request) -> Response | None:
        if (reason := refusal(request)) is not None:
            return connection.respond(http.HTTPStatus.FORBIDDEN, reason + "\n")
        if process_request is None:
            return None
        response = process_request(connection, request)
        if isinstance(response, Awaitable):
            return await response
        return response

    return check


def _serve(*args: Any, process_request: ProcessRequest | None = None, **kwargs: Any) -> Any:
    return websockets.asyncio.server.serve(
        *args, process_request=_guarded(process_request), **kwargs
    )


# viser's module reads ``websockets.asyncio.server.serve``, ``.datastructures`` and
# ``.exceptions`` through its global ``websockets``: the same, with the guarded serve.
_GUARDED_WEBSOCKETS = types.SimpleNamespace(
    asyncio=types.SimpleNamespace(
        server=types.SimpleNamespace(serve=_serve, ServerConnection=ServerConnection)
    ),
    datastructures=websockets.datastructures,
    exceptions=websockets.exceptions,
)


def install() -> None:
    """Put the check in front of every viser server started from now on (idempotent)."""
    vars(_infra)["websockets"] = _GUARDED_WEBSOCKETS
