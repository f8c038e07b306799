"""Where a request carries its login: a bearer token or the session cookie (with the
CSRF token a cookie's unsafe requests must also carry). Shared by the API
(``backend.api.deps``) and the emergency stop's line (``backend.sessions.stop_line``),
which must not import the API's stack."""

from __future__ import annotations

from starlette.requests import HTTPConnection

COOKIE = "pamdash_session"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


def token_of(conn: HTTPConnection) -> tuple[str, bool] | None:
    """The client's token and whether it came in the cookie."""
    header = conn.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    if scheme.lower() == "bearer" and value:
        return value.strip(), False
    cookie = conn.cookies.get(COOKIE)
    return (cookie, True) if cookie else None
