"""``/auth`` (log in and out) and ``/users`` (accounts, admin only)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, Response, status
from sqlalchemy import select

from backend.api.deps import (
    COOKIE,
    AdminUser,
    CurrentLogin,
    LiveSessions,
    LoginThrottleDep,
    SessionDep,
    SettingsDep,
    token_of,
)
from backend.api.json_body import StrictJsonRoute
from backend.audit import audit
from backend.auth import service
from backend.auth.schemas import Credentials, LoginOut, TokenOut, UserCreate, UserOut, UserUpdate
from backend.errors import ConflictError, InvalidFieldError, NotFoundError
from backend.storage.models import User

router = APIRouter(tags=["auth"], route_class=StrictJsonRoute)


def user_out(user: User) -> UserOut:
    return UserOut(
        id=user.id,
        username=user.username,
        full_name=user.full_name,
        role=user.role,
        active=user.active,
        created_at=user.created_at,
    )


def _login(
    throttle: LoginThrottleDep, db: SessionDep, settings: SettingsDep, body: Credentials
) -> service.Login:
    try:
        return service.login(db, body.username, body.password, settings.login_attempts, throttle)
    except service.LoginsBusyError as exc:
        raise HTTPException(
            status.HTTP_503_SERVICE_UNAVAILABLE, str(exc), headers={"Retry-After": "1"}
        ) from None
    except service.AuthError as exc:
        if exc.retry_after_s is not None:
            raise HTTPException(
                status.HTTP_429_TOO_MANY_REQUESTS,
                str(exc),
                headers={"Retry-After": f"{exc.retry_after_s:.0f}"},
            ) from None
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, str(exc)) from None


@router.post(
    "/auth/login",
    summary="Log in (browser): sets an HttpOnly session cookie",
    responses={
        401: {"description": "wrong username or password"},
        429: {"description": "locked after too many failures (Retry-After)"},
        503: {"description": "too many logins at once (Retry-After)"},
    },
)
def login(
    request: Request,
    response: Response,
    throttle: LoginThrottleDep,
    db: SessionDep,
    settings: SettingsDep,
    body: Credentials,
) -> LoginOut:
    done = _login(throttle, db, settings, body)
    secure = settings.secure_cookies or request.url.scheme == "https"
    response.set_cookie(
        COOKIE, done.token, httponly=True, secure=secure, samesite="strict", path="/"
    )
    audit(db, done.user, "login", "session")
    db.commit()
    return LoginOut(
        user=user_out(done.user), csrf_token=done.csrf_token, idle_timeout_s=settings.idle_timeout_s
    )


@router.post(
    "/auth/token",
    summary="Log in (clinic software): a bearer token",
    responses={
        401: {"description": "wrong username or password"},
        429: {"description": "locked after too many failures (Retry-After)"},
        503: {"description": "too many logins at once (Retry-After)"},
    },
)
def token(
    throttle: LoginThrottleDep, db: SessionDep, settings: SettingsDep, body: Credentials
) -> TokenOut:
    done = _login(throttle, db, settings, body)
    audit(db, done.user, "login", "token")
    db.commit()
    return TokenOut(access_token=done.token, idle_timeout_s=settings.idle_timeout_s)


@router.get("/auth/me", summary="Who is logged in, and the CSRF token of this login")
def me(auth: CurrentLogin, settings: SettingsDep) -> LoginOut:
    return LoginOut(
        user=user_out(auth.user), csrf_token=auth.csrf_token, idle_timeout_s=settings.idle_timeout_s
    )


@router.post("/auth/logout", status_code=status.HTTP_204_NO_CONTENT, summary="Log out")
def logout(request: Request, db: SessionDep, auth: CurrentLogin) -> Response:
    found = token_of(request)
    if found is not None:
        service.logout(db, found[0])
    response = Response(status_code=status.HTTP_204_NO_CONTENT)
    response.delete_cookie(COOKIE, path="/")
    return response


@router.get("/users", tags=["users"], summary="Every account (admin)")
def list_users(db: SessionDep, admin: AdminUser) -> list[UserOut]:
    return [user_out(u) for u in db.scalars(select(User).order_by(User.username))]


@router.post(
    "/users",
    tags=["users"],
    status_code=status.HTTP_201_CREATED,
    summary="Create an account (admin)",
)
def create_user(db: SessionDep, admin: AdminUser, body: UserCreate) -> UserOut:
    if db.scalar(select(User).where(User.username == body.username)) is not None:
        raise ConflictError(f"username {body.username!r} is taken")
    try:
        user = service.create_user(db, body.username, body.full_name, body.role, body.password)
    except ValueError as exc:
        raise InvalidFieldError("password", str(exc)) from None
    audit(db, admin, "create", "user", detail=body.username)
    db.commit()
    return user_out(user)


@router.patch(
    "/users/{user_id}",
    tags=["users"],
    summary="Change an account (admin); a new password or disabling ends its logins",
    responses={409: {"description": "your own account, or one whose live session is running"}},
)
def update_user(
    db: SessionDep,
    admin: AdminUser,
    auth: CurrentLogin,
    live: LiveSessions,
    user_id: int,
    body: UserUpdate,
) -> UserOut:
    user = db.get(User, user_id)
    if user is None:
        raise NotFoundError("user", user_id)
    changed = body.model_dump(exclude_none=True)
    if user.id == admin.id and (
        changed.get("active") is False or changed.get("role") == "therapist"
    ):
        raise ConflictError("you cannot disable or demote your own account", user_id=user.id)
    if changed.get("active") is False:
        live.refuse_while_live(db, "started_by_id", user_id, f"user {user_id}")
    password = changed.pop("password", None)
    if password is not None:
        try:
            user.password_hash = service.hash_password(password)
        except ValueError as exc:
            raise InvalidFieldError("password", str(exc)) from None
    for name, value in changed.items():
        setattr(user, name, value)
    if password is not None or changed.get("active") is False or "role" in changed:
        # a stolen password or token stops working now (an admin's own change keeps the
        # login that made it)
        service.end_logins(db, user, keep=auth.id if user.id == admin.id else None)
    audit(
        db,
        admin,
        "update",
        "user",
        detail=f"{user.username}: {', '.join(sorted(body.model_dump(exclude_none=True)))}",
    )
    db.commit()
    return user_out(user)
