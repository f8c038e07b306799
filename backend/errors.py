"""What a service refuses, without HTTP: subclasses of the builtin exceptions, as
python-control's ``exception.py`` does. ``backend.api.errors.install_error_handlers``
maps each to its HTTP response, in one place:

* :class:`NotFoundError` (404): an unknown id.
* :class:`NotAllowedError` (403): someone else's patient, or a role that may not.
* :class:`ConflictError` (409): a state change the current state does not allow, or a clash,
  with what explains it (the current state, the clashing booking).
* :class:`InvalidFieldError` (422): a value pydantic cannot check alone, naming its field.
"""

from __future__ import annotations

from typing import Any, Literal


class NotFoundError(LookupError):
    """No ``what`` with id ``ident``; the message says so, or ``message`` when given."""

    def __init__(self, what: str, ident: object, message: str | None = None) -> None:
        self.message = message or f"{what} {ident} does not exist"
        super().__init__(self.message)


class NotAllowedError(PermissionError):
    """Not the user's to see or do; ``message`` says why."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class ConflictError(RuntimeError):
    """The current state does not allow it; ``context`` is what explains the clash (the
    current ``status``, the ``run_id`` in the way, the clashing booking)."""

    def __init__(self, message: str, **context: Any) -> None:
        super().__init__(message)
        self.message = message
        self.context = context


class InvalidFieldError(ValueError):
    """A value refused for what pydantic cannot check alone (a peak beyond the patient's
    range); ``field`` dotted (``parameters.peak_rad``), in the request's ``location``."""

    def __init__(
        self, field: str, message: str, location: Literal["body", "query"] = "body"
    ) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message
        self.location = location
