"""Login sessions: create, look up (with inactivity and absolute limits), revoke;
and the failed-login rate limit."""

from __future__ import annotations

import hashlib
import secrets
import time
from dataclasses import dataclass
from datetime import timedelta

from sqlalchemy import bindparam, func, or_, select, update
from sqlalchemy.orm import Session

from backend.auth.models import AuthSession, LoginFailure
from backend.auth.passwords import verify_password
from backend.timeutil import as_utc, utcnow
from backend.user.models import User

__all__ = ["AuthPolicy", "LoginRefused", "SessionCache", "login", "lookup", "revoke", "token_sha256"]


@dataclass(frozen=True)
class AuthPolicy:
    inactivity_timeout_s: float = 30 * 60
    absolute_lifetime_s: float = 12 * 3600
    max_failures_per_minute: int = 5
    # Writing last_seen on every request would make every GET a write.
    touch_interval_s: float = 30.0


class LoginRefused(Exception):
    """``status`` 401 (bad credentials) or 429 (rate limited)."""

    def __init__(self, status: int, message: str, retry_after_s: int | None = None):
        super().__init__(message)
        self.status = status
        self.message = message
        self.retry_after_s = retry_after_s


def token_sha256(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def login(db: Session, *, username: str, password: str, ip: str, policy: AuthPolicy) -> tuple[User, str]:
    """Check the credentials and open a session; returns the user and the token.

    Raises
    ------
    LoginRefused
        401 for a wrong username or password or an inactive account, 429 when
        the account or the address had more than the allowed failures in the
        last minute (checked before the password, so guessing stops).
    """
    since = utcnow() - timedelta(seconds=60)
    failures = db.scalar(
        select(func.count()).select_from(LoginFailure).where(
            LoginFailure.at >= since, or_(LoginFailure.username == username, LoginFailure.ip == ip)
        )
    )
    if failures >= policy.max_failures_per_minute:
        raise LoginRefused(429, "too many failed logins; try again in a minute", retry_after_s=60)
    user = db.scalar(select(User).where(User.username == username))
    ok = verify_password(password, user.password_hash if user else None)
    if not ok or user is None or not user.active:
        db.add(LoginFailure(username=username[:64], ip=ip[:64], at=utcnow()))
        db.commit()
        raise LoginRefused(401, "invalid username or password")
    token = secrets.token_urlsafe(32)
    now = utcnow()
    db.add(AuthSession(token_sha256=token_sha256(token), user_id=user.id, created_at=now, last_seen_at=now))
    db.commit()
    return user, token


# Built once, columns rather than entities: it runs on every request, and the
# ORM's loading of two entities cost more than the query.
_SESSION_COLUMNS = ("id", "user_id", "created_at", "last_seen_at", "revoked_at")
_USER_COLUMNS = ("id", "username", "display_name", "role", "active", "created_at")
_LOOKUP = (
    select(*(AuthSession.__table__.c[n] for n in _SESSION_COLUMNS), *(User.__table__.c[n] for n in _USER_COLUMNS))
    .join_from(AuthSession.__table__, User.__table__, User.__table__.c.id == AuthSession.__table__.c.user_id)
    .where(AuthSession.__table__.c.token_sha256 == bindparam("token_sha256"))
)
_TOUCH = update(AuthSession.__table__).where(AuthSession.__table__.c.id == bindparam("session_id")).values(last_seen_at=bindparam("now"))


def lookup(db: Session, *, token: str, policy: AuthPolicy, activity: bool = True) -> tuple[User, AuthSession] | None:
    """The user of a live session token, or None if unknown, revoked or expired.

    ``activity=False`` (a page's background poll) checks the session without
    counting as use, so an open tab alone never keeps a login alive.

    The user and session returned are snapshots, not attached to ``db`` (no
    password hash), shared by the requests of :class:`SessionCache`: never change
    them; change the rows with their own statements (as :func:`revoke` does).
    """
    row = db.connection().execute(_LOOKUP, {"token_sha256": token_sha256(token)}).first()
    if row is None:
        return None
    n = len(_SESSION_COLUMNS)
    auth = AuthSession(**dict(zip(_SESSION_COLUMNS, row[:n])))
    user = User(**dict(zip(_USER_COLUMNS, row[n:])))
    now = utcnow()
    if not _alive(user, auth, policy, now):
        return None
    idle_s = (now - as_utc(auth.last_seen_at)).total_seconds()
    if activity and idle_s > policy.touch_interval_s:
        db.connection().execute(_TOUCH, {"session_id": auth.id, "now": now})
        db.commit()
        auth.last_seen_at = now
    return user, auth


def _alive(user: User, auth: AuthSession, policy: AuthPolicy, now) -> bool:
    if auth.revoked_at is not None or not user.active:
        return False
    if (now - as_utc(auth.created_at)).total_seconds() > policy.absolute_lifetime_s:
        return False
    return (now - as_utc(auth.last_seen_at)).total_seconds() <= policy.inactivity_timeout_s


class SessionCache:
    """Live logins seen in the last ``ttl_s`` seconds, so that a burst of requests
    does not look the same token up in the database every time.

    Only live sessions are kept, and the limits are checked again on every hit, so a
    cached login still times out to the second. Logout and changes of a user made
    through the API forget at once (:meth:`forget_session`, :meth:`forget_user`);
    a change made outside this process (``rehab users``, another node, SQL) takes
    effect within ``ttl_s``. A hit that would renew the session (``touch_interval_s``)
    is a miss, so the renewal is written.
    """

    def __init__(self, ttl_s: float = 2.0):
        self.ttl_s = ttl_s
        self._entries: dict[str, tuple[float, User, AuthSession]] = {}
        # Bumped by every forget: a lookup that began before one may have read the
        # row as it was, and must not be cached (see :meth:`generation`, :meth:`put`).
        self._generation = 0

    @property
    def generation(self) -> int:
        """Take it before a database lookup and hand it to :meth:`put` after."""
        return self._generation

    def get(self, token: str, *, policy: AuthPolicy, activity: bool) -> tuple[User, AuthSession] | None:
        """The cached login of ``token`` if it is fresh and still alive, else None (a miss)."""
        entry = self._entries.get(token_sha256(token))
        if entry is None or time.monotonic() - entry[0] > self.ttl_s:
            return None
        _, user, auth = entry
        now = utcnow()
        if not _alive(user, auth, policy, now):
            return None
        if activity and (now - as_utc(auth.last_seen_at)).total_seconds() > policy.touch_interval_s:
            return None
        return user, auth

    def put(self, token: str, found: tuple[User, AuthSession], generation: int) -> None:
        """Cache a lookup's answer, unless a logout or a user change came while it ran."""
        if generation != self._generation:
            return
        if len(self._entries) > 10_000:  # many distinct tokens: start again rather than grow
            self._entries.clear()
        self._entries[token_sha256(token)] = (time.monotonic(), *found)

    def forget_session(self, session_id: int) -> None:
        self._generation += 1
        for key, (_, _, auth) in list(self._entries.items()):
            if auth.id == session_id:
                self._entries.pop(key, None)

    def forget_user(self, user_id: int) -> None:
        self._generation += 1
        for key, (_, user, _) in list(self._entries.items()):
            if user.id == user_id:
                self._entries.pop(key, None)

    def clear(self) -> None:
        self._generation += 1
        self._entries.clear()


def revoke(db: Session, *, session_id: int) -> None:
    """End a login session now (logout): its token is refused from here on."""
    db.connection().execute(
        update(AuthSession.__table__).where(AuthSession.__table__.c.id == session_id).values(revoked_at=utcnow())
    )
    db.commit()
