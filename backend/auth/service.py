"""Accounts and logins, testable without HTTP.

A login creates an :class:`~backend.storage.models.AuthSession`: a random token
given to the client (as an HttpOnly cookie for the browser, or as a bearer
token for clinic software), of which only the SHA-256 is stored, plus a CSRF
token the browser echoes in a header. A login unused for ``idle_timeout_s``
is gone. After ``login_attempts`` failures in a row an account is locked,
for a minute and then twice as long each time, at most 15 minutes.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import secrets
import threading
from collections import OrderedDict
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import TYPE_CHECKING

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import case, delete, or_, select, update
from sqlalchemy.orm import Session, joinedload

from backend.audit import audit
from backend.auth.schemas import UserCreate, UserUpdate
from backend.errors import ConflictError, InvalidFieldError
from backend.storage.models import AuthSession, User, utcnow
from backend.storage.rows import stored

if TYPE_CHECKING:  # the sessions' stack (numpy, the loop) only where sessions run
    from backend.sessions.service import SessionRegistry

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


def users(db: Session) -> list[User]:
    """Every account, by username."""
    return list(db.scalars(select(User).order_by(User.username)))


def add_account(db: Session, admin: User, body: UserCreate) -> User:
    """A new account ``admin`` creates, audited (not committed).

    Raises:
        ConflictError: the username is taken. InvalidFieldError: a password the rules refuse.
    """
    if db.scalar(select(User).where(User.username == body.username)) is not None:
        raise ConflictError(f"username {body.username!r} is taken")
    try:
        user = create_user(db, body.username, body.full_name, body.role, body.password)
    except ValueError as exc:
        raise InvalidFieldError("password", str(exc)) from None
    audit(db, admin, "create", "user", detail=body.username)
    return user


def change_account(
    db: Session,
    admin: User,
    login_id: int,
    live: SessionRegistry,
    user_id: int,
    body: UserUpdate,
) -> User:
    """Change the account as ``admin`` (logged in as ``login_id``) asks, audited (not
    committed). A new password, a new role or disabling ends its logins (an admin's own
    change keeps the login that made it).

    Raises:
        NotFoundError: no such account. ConflictError: disabling or demoting oneself, or
            disabling the account of a live session. InvalidFieldError: a password the
            rules refuse.
    """
    user = stored(db, User, user_id, "user")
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
            user.password_hash = hash_password(password)
        except ValueError as exc:
            raise InvalidFieldError("password", str(exc)) from None
    for name, value in changed.items():
        setattr(user, name, value)
    if password is not None or changed.get("active") is False or "role" in changed:
        # a stolen password or token stops working now
        end_logins(db, user, keep=login_id if user.id == admin.id else None)
    audit(
        db,
        admin,
        "update",
        "user",
        detail=f"{user.username}: {', '.join(sorted(body.model_dump(exclude_none=True)))}",
    )
    return user


def _token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass(frozen=True)
class Login:
    user: User
    token: str
    csrf_token: str


def lock_s(failures: int, attempts: int) -> float:
    """How long an account (or an unknown name) is locked after ``failures`` in a row."""
    return float(min(LOCK_BASE_S * 2 ** (failures - attempts), LOCK_MAX_S))


class UnknownNames:
    """Failed logins of usernames that do not exist, counted and locked exactly as an
    account's are: a lock (429) must not tell that a name exists. This server's memory,
    at most ``capacity`` names (the oldest forgotten first)."""

    def __init__(self, capacity: int = 10_000) -> None:
        self.capacity = capacity
        self._names: OrderedDict[str, tuple[int, datetime | None]] = OrderedDict()
        self._lock = threading.Lock()

    def reserve(self, username: str, attempts: int, now: datetime) -> float | None:
        """Count a failure of ``username`` before its check, as :func:`login` does for an
        account; the seconds to wait if it is locked (then nothing is counted)."""
        with self._lock:
            failures, locked_until = self._names.pop(username, (0, None))
            if locked_until is not None and locked_until > now:
                self._names[username] = (failures, locked_until)
                return (locked_until - now).total_seconds()
            failures += 1
            if failures >= attempts:
                locked_until = now + timedelta(seconds=lock_s(failures, attempts))
            self._names[username] = (failures, locked_until)
            while len(self._names) > self.capacity:
                self._names.popitem(last=False)
            return None


class LoginsBusyError(Exception):
    """More logins at once than the server checks passwords for; try again shortly."""


CHECK_NICENESS = 10
"""The password checks' threads run this much nicer than the server: a flood of logins
takes only the CPU that the session's telemetry and stop leave."""


def _yield_cpu() -> None:
    # Linux: a thread's own niceness (setpriority(2) takes a thread id); elsewhere, as is.
    with contextlib.suppress(OSError, AttributeError):
        me = threading.get_native_id()
        os.setpriority(
            os.PRIO_PROCESS, me, min(19, os.getpriority(os.PRIO_PROCESS, me) + CHECK_NICENESS)
        )


class PasswordChecks:
    """At most ``workers`` argon2 checks of logins at once (each costs ~0.3 s of a core and
    64 MiB), on threads of their own at a lower CPU priority, and at most ``queue`` more
    waiting; beyond that a login is refused at once (:class:`LoginsBusyError`: 503 with
    ``Retry-After``) instead of piling up threads and memory that the running session's
    server needs."""

    def __init__(self, workers: int, queue: int, wait_s: float = 10.0) -> None:
        self.capacity = workers + queue
        self.wait_s = wait_s
        self._slots = threading.BoundedSemaphore(workers)
        self._inside = 0  # checking or waiting to
        self._lock = threading.Lock()
        self._threads = ThreadPoolExecutor(
            workers, thread_name_prefix="password-check", initializer=_yield_cpu
        )

    def verify(self, password_hash: str, password: str) -> bool:
        """Whether ``password`` matches (in :meth:`slot`): on the checks' own threads."""
        return self._threads.submit(_verify, password_hash, password).result()

    @contextmanager
    def slot(self) -> Iterator[None]:
        with self._lock:
            if self._inside >= self.capacity:
                raise LoginsBusyError("too many logins at once; try again in a second")
            self._inside += 1
        try:
            if not self._slots.acquire(timeout=self.wait_s):
                raise LoginsBusyError("too many logins at once; try again in a second")
            try:
                yield
            finally:
                self._slots.release()
        finally:
            with self._lock:
                self._inside -= 1


@dataclass(frozen=True)
class LoginThrottle:
    """What a server keeps to throttle logins: the unknown names' failures and the gate of
    the password checks."""

    unknown: UnknownNames
    checks: PasswordChecks


def _refuse(db: Session, user: User | None, detail: str) -> None:
    audit(db, user, "denied", "login", detail=detail)
    db.commit()


def login(
    db: Session,
    username: str,
    password: str,
    attempts: int,
    throttle: LoginThrottle,
    now: datetime | None = None,
) -> Login:
    """Check the password; a new session token. Commits the attempt's outcome.

    The attempt is counted as a failure before the password is checked (one atomic
    ``UPDATE … RETURNING``), so parallel guesses cannot slip past the count: at most
    ``attempts`` are checked before the lock. Every outcome costs one argon2 check, so
    neither a lock nor an unknown name answers faster. Failures are audited.

    Raises:
        AuthError: wrong username or password, a disabled account, or a locked one.
        LoginsBusyError: too many logins at once (nothing counted).
    """
    with throttle.checks.slot():
        return _login(db, username, password, attempts, throttle, now or utcnow())


def _login(
    db: Session,
    username: str,
    password: str,
    attempts: int,
    throttle: LoginThrottle,
    now: datetime,
) -> Login:
    reserved = db.execute(
        update(User)
        .where(User.username == username)
        .where(or_(User.locked_until.is_(None), User.locked_until <= now))
        .values(
            failed_logins=User.failed_logins + 1,
            # the attempt that reaches the limit locks at once; parallel ones find it locked
            locked_until=case(
                (User.failed_logins + 1 >= attempts, now + timedelta(seconds=LOCK_BASE_S)),
                else_=User.locked_until,
            ),
        )
        .returning(User.id, User.failed_logins)
        .execution_options(synchronize_session=False)
    ).first()
    db.commit()
    if reserved is None:
        user = db.scalar(select(User).where(User.username == username))
        throttle.checks.verify(_DUMMY_HASH, password)  # a real check's cost, whatever the reason
        if user is None:
            wait = throttle.unknown.reserve(username, attempts, now)
            _refuse(db, None, "unknown username" + (", throttled" if wait else ""))
            if wait is None:
                raise AuthError("wrong username or password")
        else:
            locked = user.locked_until or now + timedelta(seconds=LOCK_BASE_S)
            wait = max((locked - now).total_seconds(), 1.0)
            _refuse(db, user, "refused: locked after failed logins")
        raise AuthError(f"too many failed logins; try again in {wait:.0f} s", wait)
    user_id, failures = reserved
    user = db.get_one(User, user_id)
    db.refresh(user)
    if not throttle.checks.verify(user.password_hash, password) or not user.active:
        if failures >= attempts:
            user.locked_until = now + timedelta(seconds=lock_s(failures, attempts))
        _refuse(db, user, f"wrong password or disabled ({failures} in a row)")
        raise AuthError("wrong username or password")
    user.failed_logins = 0
    user.locked_until = None
    if _hasher.check_needs_rehash(user.password_hash):
        user.password_hash = _hasher.hash(password)
    token, csrf = secrets.token_urlsafe(32), secrets.token_urlsafe(24)
    begins = max(now, utcnow())  # after the check: its time is not idle time of the login
    db.add(
        AuthSession(
            token_hash=_token_hash(token),
            csrf_token=csrf,
            user_id=user.id,
            created_at=begins,
            last_seen_at=begins,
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


def end_logins(db: Session, user: User, keep: int | None = None) -> None:
    """Log ``user`` out everywhere but the login ``keep`` (in the caller's transaction):
    after a new password, a new role or being disabled, no earlier login may go on."""
    db.execute(
        delete(AuthSession).where(AuthSession.user_id == user.id, AuthSession.id != (keep or -1))
    )


def logout(db: Session, token: str) -> None:
    db.execute(delete(AuthSession).where(AuthSession.token_hash == _token_hash(token)))
    db.commit()
