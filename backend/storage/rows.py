"""A row by its id, or a :class:`~backend.errors.NotFoundError` naming what is missing."""

from __future__ import annotations

from typing import TypeVar

from sqlalchemy.orm import Session

from backend.errors import NotFoundError
from backend.storage.models import Base

_Row = TypeVar("_Row", bound=Base)


def stored(db: Session, kind: type[_Row], ident: int, what: str) -> _Row:
    """The ``kind`` row with id ``ident``.

    Raises:
        NotFoundError: there is none, named as ``what`` ("booking 7 does not exist").
    """
    row = db.get(kind, ident)
    if row is None:
        raise NotFoundError(what, ident)
    return row
