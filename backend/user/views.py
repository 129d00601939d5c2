"""Routes of ``/api/users`` (admins only)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Request
from sqlalchemy.orm import Session

from backend.audit.service import record
from backend.ids import PathId
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.user.models import User
from backend.user.schemas import UserCreate, UserRead, UserUpdate
from backend.user.service import UserExists, create_user, list_users, update_user

router = APIRouter(prefix="/api/users", tags=["users"])
admin_only = require_role("admin")


@router.get("", response_model=list[UserRead], dependencies=[Depends(admin_only)])
def list_route(db: Session = Depends(get_db)) -> list[User]:
    return list_users(db)


@router.post("", status_code=201, response_model=UserRead, responses={409: {}})
def create_route(spec: UserCreate, request: Request, db: Session = Depends(get_db), admin: User = Depends(admin_only)) -> User:
    try:
        user = create_user(db, spec=spec)
    except UserExists as exc:
        raise HTTPException(409, f"username {spec.username!r} is taken") from exc
    record(db, action="user.create", actor=admin, target_type="user", target_id=user.id, ip=client_ip(request))
    return user


@router.patch("/{user_id}", response_model=UserRead, responses={404: {}})
def update_route(user_id: PathId, spec: UserUpdate, request: Request, db: Session = Depends(get_db), admin: User = Depends(admin_only)) -> User:
    user = db.get(User, user_id)
    if user is None:
        raise HTTPException(404, "unknown user")
    update_user(db, user=user, spec=spec)
    record(db, action="user.update", actor=admin, target_type="user", target_id=user.id, ip=client_ip(request))
    request.app.state.auth_cache.forget_user(user.id)  # committed: a role or active change counts now
    return user
