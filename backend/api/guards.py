"""What stands between a client and the server's work: nothing a client sends may slow the
session running beside it.

* :class:`AuthenticateBeforeBody`: an API request with a body is answered 401 before a
  byte of it is read unless it carries a live login (logging in excepted), so nobody who is
  not logged in gets the server to read and parse megabytes.
* :class:`RateLimit`: per client address, a token bucket; excess is answered 429 with
  ``Retry-After``. The stop path (every ``…/emergency-stop``) is never limited.

Body sizes are limited by FastAPI's own ``max_body_size`` (the app's default for JSON,
more for a take's upload), which refuses an oversized ``Content-Length`` before reading;
:class:`CloseRefusedBodies` then closes the connection instead of draining the body.
Both guards are plain ASGI, as :class:`backend.app.SecurityHeaders` is.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections import OrderedDict

from starlette.datastructures import MutableHeaders
from starlette.requests import HTTPConnection
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.deps import NOT_LOGGED_IN, still_logged_in
from backend.auth.credentials import SAFE_METHODS

JSON_BODY_LIMIT = 64 * 1024
"""Bytes of a JSON request body (the largest real one, a calibration, is under 2 KiB)."""
STOP_SUFFIX = "/emergency-stop"
CLOSE = {"Connection": "close"}
"""On an answer sent before the request's body was read: the server closes the connection
rather than receive the rest."""


def _api(scope: Scope, prefix: str) -> bool:
    return scope["type"] == "http" and str(scope["path"]).startswith(prefix)


def _has_body(scope: Scope) -> bool:
    for name, value in scope["headers"]:
        if name == b"content-length":
            return value.strip() not in (b"", b"0")
        if name == b"transfer-encoding":
            return True
    return False


class AuthenticateBeforeBody:
    """401 for an unauthenticated API request with a body, before its body is read."""

    def __init__(self, app: ASGIApp, prefix: str, open_paths: frozenset[str]) -> None:
        self.app = app
        self.prefix = prefix
        self.open_paths = open_paths

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            not _api(scope, self.prefix)
            or scope["method"] in SAFE_METHODS
            or scope["path"] in self.open_paths
            or not _has_body(scope)
        ):
            await self.app(scope, receive, send)
            return
        if await asyncio.to_thread(still_logged_in, HTTPConnection(scope)):
            await self.app(scope, receive, send)
            return
        response = JSONResponse(
            {"detail": NOT_LOGGED_IN},
            status_code=401,
            headers={"WWW-Authenticate": "Bearer", **CLOSE},
        )
        await response(scope, receive, send)


class CloseRefusedBodies:
    """A body refused as too large (413) is not drained: the connection is closed. Else the
    server would still receive, and parse, the 40 MB it refused, on its event loop."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def closing(message: Message) -> None:
            if message["type"] == "http.response.start" and message["status"] == 413:
                MutableHeaders(scope=message)["Connection"] = "close"
            await send(message)

        await self.app(scope, receive, closing)


class TokenBuckets:
    """A token bucket per key: ``rate_per_s`` sustained, ``burst`` at once; the newest
    ``capacity`` keys remembered."""

    def __init__(self, rate_per_s: float, burst: int, capacity: int = 10_000) -> None:
        self.rate_per_s = rate_per_s
        self.burst = burst
        self.capacity = capacity
        self._buckets: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self._lock = threading.Lock()

    def take(self, key: str, now: float) -> float:
        """Take a token for ``key``: 0 if there was one, else the seconds until there is."""
        with self._lock:
            tokens, then = self._buckets.pop(key, (float(self.burst), now))
            tokens = min(float(self.burst), tokens + (now - then) * self.rate_per_s)
            wait = 0.0 if tokens >= 1.0 else (1.0 - tokens) / self.rate_per_s
            self._buckets[key] = (tokens - 1.0 if wait == 0.0 else tokens, now)
            while len(self._buckets) > self.capacity:
                self._buckets.popitem(last=False)
            return wait


class RateLimit:
    """429 with ``Retry-After`` beyond a client address's share of API requests."""

    def __init__(self, app: ASGIApp, prefix: str, buckets: TokenBuckets) -> None:
        self.app = app
        self.prefix = prefix
        self.buckets = buckets

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        path = str(scope.get("path", ""))
        if not _api(scope, self.prefix) or path.endswith(STOP_SUFFIX):
            await self.app(scope, receive, send)
            return
        client = scope.get("client")
        wait = self.buckets.take(client[0] if client else "-", time.monotonic())
        if wait == 0.0:
            await self.app(scope, receive, send)
            return
        response = JSONResponse(
            {"detail": "too many requests from this address; slow down"},
            status_code=429,
            headers={"Retry-After": str(max(1, math.ceil(wait)))},
        )
        await response(scope, receive, send)
