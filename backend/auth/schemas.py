"""What the login and user APIs take and give."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

_IN = ConfigDict(extra="forbid")

Username = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9._-]{1,63}$", examples=["t.lindqvist"])]
Password = Annotated[str, Field(min_length=12, max_length=256, examples=["correct horse battery"])]
Role = Literal["admin", "therapist"]


class Credentials(BaseModel):
    model_config = _IN

    username: Annotated[str, Field(min_length=1, max_length=64, examples=["t.lindqvist"])]
    password: Annotated[
        str, Field(min_length=1, max_length=256, examples=["correct horse battery"])
    ]


class UserOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    username: str
    full_name: str
    role: Role
    active: bool
    created_at: datetime


class LoginOut(BaseModel):
    user: UserOut
    csrf_token: str = Field(description="send it back in the X-CSRF-Token header")
    idle_timeout_s: float
    stop_line_port: int | None = Field(
        default=None,
        description="the emergency stop's own port on this host (the stop line, "
        "docs/api.md); none if the server runs without it",
    )


class TokenOut(BaseModel):
    access_token: str
    token_type: Literal["bearer"] = "bearer"
    idle_timeout_s: float


class UserCreate(BaseModel):
    model_config = _IN

    username: Username
    full_name: Annotated[str, Field(min_length=1, max_length=128, examples=["Tove Lindqvist"])]
    role: Role
    password: Password


class UserUpdate(BaseModel):
    model_config = _IN

    full_name: Annotated[str, Field(min_length=1, max_length=128)] | None = None
    role: Role | None = None
    active: bool | None = None
    password: Password | None = None
