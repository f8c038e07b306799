"""Errors a client can cause, as JSON with a sentence; never a traceback. The one place
the services' refusals (``backend.errors``) become HTTP responses:

* 422: a request that does not validate; FastAPI names the field (``loc``); a service's
  :class:`~backend.errors.InvalidFieldError` the same way, as a one-item list.
* 404 (:class:`~backend.errors.NotFoundError`): an unknown id, a sentence.
* 403 (:class:`~backend.errors.NotAllowedError`): someone else's patient, or a role that may not.
* 409 (:class:`~backend.errors.ConflictError`): a state change the current state does not
  allow, an object with ``message`` and the current state, or a booking that clashes,
  with the clashing booking.
* 422 too: a value the database cannot store (an id beyond its integers, a time
  beyond year 9999 in UTC, a NUL character on PostgreSQL), which it refuses.
"""

from __future__ import annotations

import logging
import traceback
from typing import Any

from fastapi import FastAPI, Request, status
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from sqlalchemy.exc import DataError, OperationalError, StatementError
from sqlalchemy.exc import TimeoutError as SqlTimeoutError

from backend.errors import ConflictError, InvalidFieldError, NotAllowedError, NotFoundError

log = logging.getLogger(__name__)


UNSTORABLE = (
    "a value the database cannot store: an id beyond 2147483647, a time outside the years "
    "1-9999 in UTC, or a NUL character in text"
)


def _raised_by_database(exc: BaseException) -> bool:
    """Whether ``exc`` came from SQLAlchemy binding or sending a statement's values."""
    return any(
        frame.f_globals.get("__name__", "").startswith("sqlalchemy.")
        for frame, _ in traceback.walk_tb(exc.__traceback__)
    )


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(NotFoundError)
    async def _not_found(request: Request, exc: NotFoundError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=status.HTTP_404_NOT_FOUND)

    @app.exception_handler(NotAllowedError)
    async def _refused(request: Request, exc: NotAllowedError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=status.HTTP_403_FORBIDDEN)

    @app.exception_handler(ConflictError)
    async def _conflict(request: Request, exc: ConflictError) -> JSONResponse:
        detail = {"message": exc.message, **exc.context}
        return JSONResponse({"detail": detail}, status_code=status.HTTP_409_CONFLICT)

    @app.exception_handler(InvalidFieldError)
    async def _invalid(request: Request, exc: InvalidFieldError) -> JSONResponse:
        # As FastAPI's own 422: a list of one error, its ``loc`` as pydantic gives one.
        loc = [exc.location, *exc.field.split(".")]
        detail = [{"loc": loc, "msg": exc.message, "type": "value_error"}]
        return JSONResponse({"detail": detail}, status_code=status.HTTP_422_UNPROCESSABLE_CONTENT)

    @app.exception_handler(StatementError)
    @app.exception_handler(OverflowError)
    async def _unstorable(request: Request, exc: Exception) -> JSONResponse:
        # PostgreSQL refuses such a value with a DataError; SQLite's driver, and the UTC
        # conversion of a bound time, with an OverflowError. Any other error is a bug of ours.
        if isinstance(exc, StatementError):
            refused = isinstance(exc, DataError) or isinstance(exc.orig, OverflowError)
        else:
            refused = _raised_by_database(exc)
        if not refused:
            raise exc
        return JSONResponse(
            {"detail": [{"loc": ["request"], "msg": UNSTORABLE, "type": "value_error"}]},
            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT,
        )

    @app.exception_handler(SqlTimeoutError)
    @app.exception_handler(OperationalError)
    async def _busy(request: Request, exc: Exception) -> JSONResponse:
        # Every connection in use, or SQLite's write lock held too long: not the client's
        # fault and not a bug; nothing was written. Say so and when to try again.
        log.warning(
            "database busy on %s %s: %s", request.method, request.url.path, str(exc).splitlines()[0]
        )
        return JSONResponse(
            {"detail": "the database is busy; nothing was changed, try again"},
            status_code=status.HTTP_503_SERVICE_UNAVAILABLE,
            headers={"Retry-After": "1"},
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        # A bug of ours: logged with its traceback, the client gets a sentence.
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return JSONResponse({"detail": "internal error; it has been logged"}, status_code=500)


class ErrorOut(BaseModel):
    """What every refusal carries: a sentence, or an object with ``message`` and what
    explains it (409), or a list of field errors (422)."""

    detail: str | dict[str, Any] | list[Any]


def _refusal(description: str) -> dict[str, Any]:
    # JSON whatever the route's own media type (a PDF route's 404 is JSON all the same):
    # an inline schema, not "model", which FastAPI would file under the route's type.
    return {
        "description": description,
        "content": {"application/json": {"schema": ErrorOut.model_json_schema()}},
    }


COMMON_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: _refusal("a body that cannot be read (not UTF-8, or not the form it says it is)"),
    401: _refusal("not logged in, or the login ended"),
    403: _refusal(
        "not yours to see or change (another therapist's patient), a role that "
        "may not, or a missing CSRF token"
    ),
    404: _refusal("an id that does not exist"),
    409: _refusal("the current state does not allow it; the body says why and what it is"),
    413: _refusal("a body larger than the route accepts"),
    429: _refusal("too many requests from this address, or a locked account (Retry-After)"),
    503: _refusal("the server is too busy now (Retry-After)"),
}
"""Declared on every API route (``backend.app``): the refusals its dependencies, handlers
and middleware may give, whatever the route (``docs/api.md``, "Errors")."""
