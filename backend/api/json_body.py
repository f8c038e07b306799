"""JSON bodies as RFC 8259 has them: ``NaN``, ``Infinity`` and ``-Infinity`` are refused.

Python's :func:`json.loads` accepts those literals, so a body carrying one reached the
models as a float, and the 422 answering it could not itself be encoded (a 500). Every
router of the API uses :class:`StrictJsonRoute`, whose requests parse JSON strictly.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import HTTPException, status
from fastapi.routing import APIRoute
from starlette.requests import Request
from starlette.responses import Response

NOT_JSON = "NaN, Infinity and -Infinity are not JSON (RFC 8259); send a number or null"


def _refuse_constant(name: str) -> None:
    raise HTTPException(
        status.HTTP_422_UNPROCESSABLE_CONTENT,
        [{"loc": ["body"], "msg": f"{name}: {NOT_JSON}", "type": "json_invalid"}],
    )


class StrictJsonRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            self._json = json.loads(await self.body(), parse_constant=_refuse_constant)
        return self._json


class StrictJsonRoute(APIRoute):
    """An API route whose JSON body is parsed strictly (:class:`StrictJsonRequest`)."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def strict(request: Request) -> Response:
            return await handler(StrictJsonRequest(request.scope, request.receive))

        return strict
