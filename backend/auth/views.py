"""Routes of ``/api/auth``."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session

from backend.audit.service import record
from backend.auth.dependencies import COOKIE_NAME, client_ip, current_user, get_db, require_role
from backend.auth.service import LoginRefused, login, revoke
from backend.user.schemas import UserRead
from backend.user.models import ROLES, User

router = APIRouter(prefix="/api/auth", tags=["auth"])


class LoginRequest(BaseModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class Me(BaseModel):
    user: UserRead


@router.post("/login", response_model=Me, responses={401: {}, 429: {}})
def login_route(body: LoginRequest, request: Request, response: Response, db: Session = Depends(get_db)) -> Me:
    """Open a session; the token goes in an HttpOnly cookie (and nowhere in logs)."""
    ip = client_ip(request)
    try:
        user, token = login(db, username=body.username, password=body.password, ip=ip, policy=request.app.state.auth_policy)
    except LoginRefused as exc:
        record(db, action="login.failed", actor_username=body.username[:64], ip=ip, outcome=str(exc.status))
        headers = {"Retry-After": str(exc.retry_after_s)} if exc.retry_after_s else None
        raise HTTPException(exc.status, exc.message, headers=headers) from exc
    record(db, action="login", actor=user, target_type="user", target_id=user.id, ip=ip)
    policy = request.app.state.auth_policy
    response.set_cookie(
        COOKIE_NAME,
        token,
        max_age=int(policy.absolute_lifetime_s),
        httponly=True,
        samesite="strict",
        # Secure whenever the request came over HTTPS (directly or through a trusted TLS proxy).
        secure=request.app.state.settings.cookie_secure or request.url.scheme == "https",
        path="/",
    )
    return Me(user=UserRead.model_validate(user))


@router.post("/logout", status_code=204, dependencies=[Depends(require_role(*ROLES))])
def logout_route(request: Request, response: Response, db: Session = Depends(get_db)) -> Response:
    """Revoke the session server-side, so a copied cookie is worthless too."""
    user = request.state.user
    revoke(db, session_id=request.state.auth_session.id)
    request.app.state.auth_cache.forget_session(request.state.auth_session.id)
    record(db, action="logout", actor=user, target_type="user", target_id=user.id, ip=client_ip(request))
    response.delete_cookie(COOKIE_NAME, path="/")
    response.status_code = 204
    return response


@router.get("/me", response_model=Me, dependencies=[Depends(require_role(*ROLES))])
def me_route(user: User = Depends(current_user)) -> Me:
    return Me(user=UserRead.model_validate(user))
