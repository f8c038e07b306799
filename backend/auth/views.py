"""``/auth`` (log in and out) and ``/users`` (accounts, admin only)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, Response, status

from backend.api.deps import (
    AdminUser,
    CurrentLogin,
    LiveSessions,
    LoginThrottleDep,
    SessionDep,
    SettingsDep,
    StopLineDep,
)
from backend.api.json_body import StrictJsonRoute
from backend.audit import audit
from backend.auth import service
from backend.auth.credentials import COOKIE, token_of
from backend.auth.schemas import Credentials, LoginOut, TokenOut, UserCreate, UserOut, UserUpdate

router = APIRouter(tags=["auth"], route_class=StrictJsonRoute)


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
    line: StopLineDep,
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
        user=UserOut.model_validate(done.user),
        csrf_token=done.csrf_token,
        idle_timeout_s=settings.idle_timeout_s,
        stop_line_port=None if line is None else line.port,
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
def me(auth: CurrentLogin, settings: SettingsDep, line: StopLineDep) -> LoginOut:
    return LoginOut(
        user=UserOut.model_validate(auth.user),
        csrf_token=auth.csrf_token,
        idle_timeout_s=settings.idle_timeout_s,
        stop_line_port=None if line is None else line.port,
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
    return [UserOut.model_validate(u) for u in service.users(db)]


@router.post(
    "/users",
    tags=["users"],
    status_code=status.HTTP_201_CREATED,
    summary="Create an account (admin)",
)
def create_user(db: SessionDep, admin: AdminUser, body: UserCreate) -> UserOut:
    user = service.add_account(db, admin, body)
    db.commit()
    return UserOut.model_validate(user)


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
    user = service.change_account(db, admin, auth.id, live, user_id, body)
    db.commit()
    return UserOut.model_validate(user)
