"""Accounts and logins, testable without HTTP.

A login creates an :class:`~backend.storage.models.AuthSession`: a random token
given to the client (as an HttpOnly cookie for the browser, or as a bearer
token for clinic software), of which only the SHA-256 is stored, plus a CSRF
token the browser echoes in a header. A login unused for ``idle_timeout_s``
is gone. After ``login_attempts`` failures in a row an account is locked,
for a minute and then twice as long each time, at most 15 minutes.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from datetime import datetime, timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import delete, select
from sqlalchemy.orm import Session, joinedload

from backend.storage.models import AuthSession, User, utcnow

MIN_PASSWORD_LENGTH = 12
ROLES = ("admin", "therapist")
LOCK_BASE_S = 60.0
LOCK_MAX_S = 15 * 60.0
TOUCH_EVERY_S = 15.0
"""A login's last use is written at most this often (not on every request), or a tenth
of the idle timeout if that is shorter."""

_hasher = PasswordHasher()
_DUMMY_HASH = _hasher.hash("not a password of anyone, only for timing")


class AuthError(Exception):
    """A login refused; the message is safe to show (it never says which part was wrong)."""

    def __init__(self, message: str, retry_after_s: float | None = None) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s


def check_password_rules(password: str) -> None:
    """Raises ValueError naming the rule a new password breaks."""
    if len(password) < MIN_PASSWORD_LENGTH:
        raise ValueError(f"the password must have at least {MIN_PASSWORD_LENGTH} characters")
    if password.strip() != password or not password.strip():
        raise ValueError("the password must not start or end with spaces")


def hash_password(password: str) -> str:
    check_password_rules(password)
    return _hasher.hash(password)


def generate_password() -> str:
    """A random password for a first admin: 20 URL-safe characters (~120 bits)."""
    return secrets.token_urlsafe(15)


def create_user(db: Session, username: str, full_name: str, role: str, password: str) -> User:
    """A new active account (not committed). Raises ValueError on a bad role or password."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    user = User(
        username=username, full_name=full_name, role=role, password_hash=hash_password(password)
    )
    db.add(user)
    db.flush()
    return user


def _token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass(frozen=True)
class Login:
    user: User
    token: str
    csrf_token: str


def login(
    db: Session, username: str, password: str, attempts: int, now: datetime | None = None
) -> Login:
    """Check the password; a new session token. Commits the attempt's outcome.

    Raises:
        AuthError: wrong username or password, a disabled account, or a locked one.
    """
    now = now or utcnow()
    user = db.scalar(select(User).where(User.username == username))
    if user is None:
        # Same cost as a real check, so timing does not tell which usernames exist.
        _verify(_DUMMY_HASH, password)
        raise AuthError("wrong username or password")
    if user.locked_until is not None and user.locked_until > now:
        wait = (user.locked_until - now).total_seconds()
        raise AuthError(f"too many failed logins; try again in {wait:.0f} s", wait)
    if not _verify(user.password_hash, password) or not user.active:
        user.failed_logins += 1
        if user.failed_logins >= attempts:
            lock = min(LOCK_BASE_S * 2 ** (user.failed_logins - attempts), LOCK_MAX_S)
            user.locked_until = now + timedelta(seconds=lock)
        db.commit()
        raise AuthError("wrong username or password")
    user.failed_logins = 0
    user.locked_until = None
    if _hasher.check_needs_rehash(user.password_hash):
        user.password_hash = _hasher.hash(password)
    token, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(24)
    db.add(
        AuthSession(
            token_hash=_token_hash(token),
            csrf_token=csrf,
            user_id=user.id,
            created_at=now,
            last_seen_at=now,
        )
    )
    db.commit()
    return Login(user, token, csrf)


def _verify(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def session_for_token(
    db: Session,
    token: str,
    idle_timeout_s: float,
    now: datetime | None = None,
    activity: bool = True,
) -> AuthSession | None:
    """The live login of ``token``; ``None`` if unknown or idle too long.

    With ``activity`` the use counts against the idle logoff; a page's own polling
    (``X-Pamdash-Background: 1``) does not, so an unattended page still logs off.
    """
    now = now or utcnow()
    auth = db.scalar(
        select(AuthSession)
        .where(AuthSession.token_hash == _token_hash(token))
        .options(joinedload(AuthSession.user))  # one query, not a second for the user
    )
    if auth is None:
        return None
    if (now - auth.last_seen_at).total_seconds() > idle_timeout_s or not auth.user.active:
        db.delete(auth)
        db.commit()
        return None
    touch_every_s = min(TOUCH_EVERY_S, idle_timeout_s / 10.0)
    if activity and (now - auth.last_seen_at).total_seconds() > touch_every_s:
        auth.last_seen_at = now
        db.commit()
    return auth


def end_logins(db: Session, user: User) -> None:
    """Log ``user`` out everywhere (in the caller's transaction): after a new password,
    a new role or being disabled, no earlier login of theirs may go on."""
    db.execute(delete(AuthSession).where(AuthSession.user_id == user.id))


def logout(db: Session, token: str) -> None:
    db.execute(delete(AuthSession).where(AuthSession.token_hash == _token_hash(token)))
    db.commit()
