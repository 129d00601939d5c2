"""FastAPI dependencies: the database session, the current user, role checks.

Authorization is declared on each route::

    @router.get("/x", dependencies=[Depends(require_role("admin"))])
"""

from __future__ import annotations

from collections.abc import AsyncIterator

from fastapi import Depends, HTTPException, Request, WebSocket
from starlette.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

from backend.auth.service import lookup
from backend.user.models import User

__all__ = ["COOKIE_NAME", "get_db", "urgent", "current_user", "require_role", "client_ip", "request_token", "user_from_websocket"]

COOKIE_NAME = "rehab_session"
BACKGROUND_HEADER = "x-rehab-background"


async def get_db(request: Request) -> AsyncIterator[Session]:
    # async: creating a Session does no I/O (it connects on first use, in the
    # route's worker thread), and closing one hands its idle connection back to the
    # pool without waiting; a sync generator would cost two thread-pool hops a request.
    # Admitted here, in the event loop, so that no worker thread ever waits for a
    # pooled connection (see backend.database.core.REQUEST_SESSIONS).
    database = request.app.state.db
    if getattr(request.scope.get("endpoint"), "urgent", False):
        # Stop and e-stop never queue behind record reads; the pool keeps
        # connections beyond the admitted requests for them.
        db = database.session()
        try:
            yield db
        finally:
            db.close()
        return
    async with database.request_slots:
        db = database.session()
        try:
            yield db
        finally:
            db.close()


def urgent(endpoint):
    """Mark a route that must not wait for admission to the database (stop, e-stop)."""
    endpoint.urgent = True
    return endpoint


def client_ip(request: Request) -> str:
    return request.client.host if request.client else ""


def request_token(headers, cookies) -> str | None:
    """The login token of a request or websocket: a Bearer header, else the cookie."""
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    return cookies.get(COOKIE_NAME)


async def current_user(request: Request, db: Session = Depends(get_db)) -> User:
    """The logged-in user; 401 if there is no live session.

    async, and answered from the app's :class:`SessionCache` when it can: most
    requests then cost no query and no thread-pool hop for the login check.
    """
    token = request_token(request.headers, request.cookies)
    # The SPA marks its timer polls so that they do not count as the user's activity.
    activity = request.headers.get(BACKGROUND_HEADER) != "1"
    found = None
    if token:
        policy, cache = request.app.state.auth_policy, request.app.state.auth_cache
        found = cache.get(token, policy=policy, activity=activity)
        if found is None:
            generation = cache.generation
            found = await run_in_threadpool(lookup, db, token=token, policy=policy, activity=activity)
            if found is not None:
                cache.put(token, found, generation)
    if found is None:
        raise HTTPException(401, "not logged in or session expired", headers={"WWW-Authenticate": "Bearer"})
    request.state.user, request.state.auth_session = found
    return found[0]


def require_role(*roles: str):
    """A dependency that lets only users with one of ``roles`` through (403 otherwise)."""

    async def check(user: User = Depends(current_user)) -> User:  # no I/O: no thread hop
        if user.role not in roles:
            raise HTTPException(403, f"this needs the role {' or '.join(roles)}")
        return user

    check.roles = roles  # read by the access test
    return check


def user_from_websocket(websocket: WebSocket) -> User | None:
    """The user of a WebSocket's cookie (browsers send it on same-origin upgrades)."""
    token = request_token(websocket.headers, websocket.cookies)
    if not token:
        return None
    with websocket.app.state.db.session() as db:
        found = lookup(db, token=token, policy=websocket.app.state.auth_policy)
        return found[0] if found else None
