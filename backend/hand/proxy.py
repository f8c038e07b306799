"""Authorised access to the stations' 3D hands: the API proxies each viser server.

viser has no authentication, so its servers listen on loopback only
(:class:`backend.hand.registry.HandViews`), answer only requests that carry this
process's secret (:mod:`backend.hand.guard`), and browsers reach them through these
routes, which ask ``authorise`` first and add the secret. With the router included
under ``/api/v1``:

- ``GET /api/v1/stations/{id}/view/`` (and anything below it) is forwarded to
  ``http://127.0.0.1:<port>/...``: viser's client, one self-contained ``index.html``.
  ``/view`` without the slash is redirected there by Starlette (``redirect_slashes``),
  which matters: the client derives its WebSocket address from the page's address.
- ``WS /api/v1/stations/{id}/view`` is piped to viser's WebSocket. viser's client
  (``client/src/App.tsx``, ``getDefaultServerFromUrl``) connects to
  ``window.location.href`` with ``http`` replaced by ``ws``, the query dropped and a
  trailing ``/`` removed, so a page at ``.../stations/3/view/`` connects to
  ``ws://host/.../stations/3/view``; any prefix therefore works. It offers one
  subprotocol, ``viser-v<version>`` (``WebsocketClientWorker.ts``), and the server
  closes with 1002 unless it gets it, so the proxy passes the browser's offer
  upstream and accepts the browser with the subprotocol viser selected. The same
  WebSocket is also served below ``/view/`` for a page loaded as ``/view/index.html``.

The page is viser's with one stylesheet added (:data:`CLINICAL_STYLE`): viser's own
interface (the control panel with its server address, Save Canvas, Dev Settings and
scene tree; the notifications such as "Software WebGL rendering detected") is for
developers, and in the dashboard it would cover the hand a therapist watches. Only the
3D canvas shows; the camera still turns with the mouse.

Refusals: the status ``authorise`` names, 401 (nobody logged in) or 403 (not theirs to
see), for HTTP and as the WebSocket handshake's denial (falling back to close code 1008
where the server cannot send a denial response); then 404 when the station has no
scene, so nobody unauthorised learns which stations exist; 502 when the scene's server
does not answer. The proxy never starts a scene: scenes are started by whatever runs a
station.

A browser sends its cookies with a WebSocket handshake even when another site's page
opens it, and no CORS check applies to WebSockets. An ``authorise`` that trusts a
session cookie should therefore also check the ``Origin`` header of WebSocket
connections (or the cookie be ``SameSite=Strict``).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import gzip
import urllib.parse
from collections.abc import Awaitable, Callable

import httpx
from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import JSONResponse, Response
from starlette.requests import HTTPConnection
from starlette.websockets import WebSocketDisconnect, WebSocketState
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake
from websockets.typing import Subprotocol

from backend.hand.guard import proxy_headers
from backend.hand.registry import HandViews
from backend.hand.scene import HandScene

Authorise = Callable[[HTTPConnection, int], Awaitable[int | None]]
"""``await authorise(connection, station_id)``: ``None`` when this request may see this
station's hand, else the HTTP status to refuse it with (401 or 403)."""
Subject = Callable[[int], object]
"""``subject(station_id)``: whose hand the station shows now (cheap, in memory). When it
changes under an open WebSocket, ``authorise`` is asked again before the next message
passes; a refusal closes the socket with 4000 + the status (4401, 4403)."""

UPSTREAM_TIMEOUT_S = 5.0
"""How long to wait for a scene's server to answer or accept a WebSocket, s."""

# viser accepts messages up to 50 MiB (infra/_infra.py, ``max_size``); so does the pipe.
_MAX_MESSAGE_BYTES = 50 * 1024 * 1024
# Close codes that may not be sent in a close frame (RFC 6455, 7.4.1).
_UNSENDABLE_CLOSE_CODES = frozenset({1005, 1006, 1015})
# A close frame's reason is at most 123 bytes (RFC 6455, 5.5); viser's are ASCII.
_MAX_CLOSE_REASON_CHARS = 123
# Response headers of viser's worth passing on (Content-Length is recomputed).
_FORWARDED_HEADERS = ("content-encoding", "cache-control", "etag", "last-modified")

CLINICAL_STYLE = (
    "<style data-pamdash>"
    # The control panel: floating or docked on a wide page, a bottom sheet on a narrow
    # one (a Mantine Paper beside the canvas), and its minimised bar.
    "[data-floating-window],[data-dock-leaf],[data-dock-bar],#root .mantine-Paper-root,"
    # Toasts (software rendering, connection notices) and the command palette.
    ".mantine-Notifications-root,.mantine-Spotlight-root{display:none!important}"
    "</style>"
)
"""Added to viser's page before ``</head>``: hides everything but the 3D canvas."""


@functools.lru_cache(maxsize=4)
def _clinical_page(page: bytes, compress: bool) -> bytes:
    """viser's page with :data:`CLINICAL_STYLE` added, gzipped when ``compress``.

    Cached: every station serves the same page, and compressing 0.8 MB costs tens of
    milliseconds of a core the control loop shares.
    """
    head_end = page.lower().find(b"</head>")
    head_end = max(head_end, 0)  # not the page expected; the style still applies at the top
    styled = page[:head_end] + CLINICAL_STYLE.encode() + page[head_end:]
    return gzip.compress(styled, compresslevel=6, mtime=0) if compress else styled


def _loopback(host: str) -> str:
    """The address to reach a scene bound to ``host`` at (IPv6 in brackets, for URLs)."""
    if host in ("", "0.0.0.0", "localhost"):
        return "127.0.0.1"
    return f"[{host}]" if ":" in host else host


def _not_authorised(station_id: int) -> str:
    return f"not authorised to view station {station_id}"


def _no_scene(station_id: int) -> str:
    return f"station {station_id} has no 3D view"


def hand_view_router(
    views: HandViews, authorise: Authorise, subject: Subject = lambda station_id: None
) -> APIRouter:
    """Routes that serve each station's 3D hand to authorised browsers only.

    Args:
        views: the stations' scenes; a station without a started scene gives 404.
        authorise: asked before anything is forwarded, with the request or WebSocket
            and the station id; a status it returns refuses the request (or WebSocket)
            with it.
        subject: whose hand each station shows; an open WebSocket is authorised again
            whenever it changes (a session of another patient started on the station).

    Returns:
        A router to include in the API, e.g. ``app.include_router(router, prefix="/api/v1")``.
        Its routes are left out of the OpenAPI schema: they carry viser's client,
        not the API.
    """
    router = APIRouter(tags=["3d view"])

    async def scene_for(connection: HTTPConnection, station_id: int) -> HandScene:
        if (refusal := await authorise(connection, station_id)) is not None:
            raise HTTPException(status_code=refusal, detail=_not_authorised(station_id))
        scene = views.get(station_id)
        if scene is None:
            raise HTTPException(status_code=404, detail=_no_scene(station_id))
        return scene

    async def forward(request: Request, station_id: int, path: str) -> Response:
        scene = await scene_for(request, station_id)
        page = path in ("", "index.html")
        # Starlette hands over the path decoded: encode it again, "?" and "#" included.
        url = f"http://{_loopback(scene.host)}:{scene.port}/{urllib.parse.quote(path)}"
        if request.url.query:
            url += "?" + request.url.query
        # Pass the browser's Accept-Encoding on and the body through as it comes, so
        # viser's gzip of its 0.8 MB client reaches the browser still compressed.
        # The page itself comes plain, to add the style to (and is gzipped here).
        accepted = request.headers.get("accept-encoding", "identity")
        headers = {"Accept-Encoding": "identity" if page else accepted, **proxy_headers()}
        try:
            async with httpx.AsyncClient(timeout=UPSTREAM_TIMEOUT_S, trust_env=False) as client:
                upstream_request = client.build_request("GET", url, headers=headers)
                upstream = await client.send(upstream_request, stream=True)
                try:
                    body = b"".join([chunk async for chunk in upstream.aiter_raw()])
                finally:
                    await upstream.aclose()
        except httpx.HTTPError:
            return JSONResponse(
                status_code=502,
                content={"detail": f"the 3D view of station {station_id} is not answering"},
            )
        forwarded = {
            name: upstream.headers[name]
            for name in _FORWARDED_HEADERS
            if name in upstream.headers and upstream.headers[name] != "identity"
        }
        forwarded["Vary"] = "Accept-Encoding"
        if page and upstream.status_code == 200:
            compress = "gzip" in accepted.lower()
            body = _clinical_page(body, compress)
            forwarded.pop("etag", None)  # not viser's bytes any more
            if compress:
                forwarded["content-encoding"] = "gzip"
        return Response(
            content=body,
            status_code=upstream.status_code,
            media_type=upstream.headers.get("content-type", "application/octet-stream"),
            headers=forwarded,
        )

    @router.get("/stations/{station_id}/view/", include_in_schema=False)
    async def view_index(request: Request, station_id: int) -> Response:
        """viser's client page for the station (HTML)."""
        return await forward(request, station_id, "")

    @router.get("/stations/{station_id}/view/{path:path}", include_in_schema=False)
    async def view_file(request: Request, station_id: int, path: str) -> Response:
        """Any other file of viser's client for the station."""
        return await forward(request, station_id, path)

    async def pipe(websocket: WebSocket, station_id: int) -> None:
        shown = subject(station_id)
        if (refusal := await authorise(websocket, station_id)) is not None:
            await _refuse(websocket, refusal, _not_authorised(station_id))
            return
        scene = views.get(station_id)
        if scene is None:
            await _refuse(websocket, 404, _no_scene(station_id))
            return
        offered = [Subprotocol(p) for p in websocket.scope.get("subprotocols", [])]
        try:
            upstream = await connect(
                f"ws://{_loopback(scene.host)}:{scene.port}/",
                subprotocols=offered or None,
                additional_headers=proxy_headers(),
                compression=None,  # viser turns it off: too slow for its traffic
                proxy=None,  # loopback: never through a proxy from the environment
                open_timeout=UPSTREAM_TIMEOUT_S,
                max_size=_MAX_MESSAGE_BYTES,
            )
        except (OSError, InvalidHandshake, TimeoutError):
            await _refuse(websocket, 502, f"the 3D view of station {station_id} is not answering")
            return

        async def still_allowed() -> int | None:
            nonlocal shown
            now = subject(station_id)
            if now == shown:
                return None
            shown = now
            return await authorise(websocket, station_id)

        try:
            await websocket.accept(subprotocol=upstream.subprotocol)
            await _relay(websocket, upstream, still_allowed)
        finally:
            await upstream.close()

    @router.websocket("/stations/{station_id}/view")
    async def view_socket(websocket: WebSocket, station_id: int) -> None:
        """viser's WebSocket for the station, piped both ways."""
        await pipe(websocket, station_id)

    @router.websocket("/stations/{station_id}/view/{path:path}")
    async def view_socket_below(websocket: WebSocket, station_id: int, path: str) -> None:
        """The same WebSocket, for a client page loaded from below ``/view/``."""
        await pipe(websocket, station_id)

    return router


async def _refuse(websocket: WebSocket, status_code: int, detail: str) -> None:
    """Refuse a WebSocket handshake with an HTTP status, or close 1008 if impossible."""
    if "websocket.http.response" in websocket.scope.get("extensions", {}):
        await websocket.send_denial_response(
            JSONResponse(status_code=status_code, content={"detail": detail})
        )
    else:
        await websocket.close(code=1008, reason=detail)


async def _relay(
    browser: WebSocket,
    upstream: ClientConnection,
    still_allowed: Callable[[], Awaitable[int | None]],
) -> None:
    """Copy frames both ways until one side closes, then close the other with its code;
    before each frame to the browser, ``still_allowed`` (a refusal closes it, 4000 + the
    status)."""

    async def browser_to_viser() -> None:
        while True:
            message = await browser.receive()
            if message["type"] == "websocket.disconnect":
                code = int(message.get("code", 1000))
                await upstream.close(code=1000 if code in _UNSENDABLE_CLOSE_CODES else code)
                return
            data: bytes | str | None = message.get("bytes")
            if data is None:
                data = message.get("text")
            if data is not None:
                try:
                    await upstream.send(data)
                except ConnectionClosed:
                    return

    async def viser_to_browser() -> None:
        try:
            async for data in upstream:
                if (refusal := await still_allowed()) is not None:
                    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
                        await browser.close(code=4000 + refusal, reason="not authorised any more")
                    return
                if isinstance(data, bytes):
                    await browser.send_bytes(data)
                else:
                    await browser.send_text(data)
        except ConnectionClosed:
            pass  # closed abnormally; the close code below says so
        except WebSocketDisconnect:
            return  # the browser went away while we were sending
        browser_open = (
            browser.client_state == WebSocketState.CONNECTED
            and browser.application_state == WebSocketState.CONNECTED
        )
        if browser_open:
            code = upstream.close_code
            if code is None or code in _UNSENDABLE_CLOSE_CODES:
                code = 1011
            reason = (upstream.close_reason or "")[:_MAX_CLOSE_REASON_CHARS]
            # The browser may close at the same moment.
            with contextlib.suppress(WebSocketDisconnect, RuntimeError):
                await browser.close(code=code, reason=reason)

    tasks = {
        asyncio.create_task(browser_to_viser()),
        asyncio.create_task(viser_to_browser()),
    }
    try:
        done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        # Also when this handler is cancelled (server shutdown): no task outlives it.
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    for task in done:
        task.result()  # re-raise anything unexpected; the expected endings return
