"""Create and change users."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.auth.passwords import hash_password
from backend.user.models import ROLES, User
from backend.user.schemas import UserCreate, UserUpdate

__all__ = ["UserExists", "create_user", "update_user", "list_users"]


class UserExists(Exception):
    pass


def create_user(db: Session, *, spec: UserCreate) -> User:
    if db.scalar(select(User).where(User.username == spec.username)) is not None:
        raise UserExists(spec.username)
    if spec.role not in ROLES:
        raise ValueError(f"unknown role {spec.role!r}")
    user = User(
        username=spec.username,
        display_name=spec.display_name or spec.username,
        role=spec.role,
        password_hash=hash_password(spec.password),
        active=True,
    )
    db.add(user)
    db.flush()
    return user


def update_user(db: Session, *, user: User, spec: UserUpdate) -> User:
    if spec.role is not None:
        user.role = spec.role
    if spec.active is not None:
        user.active = spec.active
    if spec.display_name is not None:
        user.display_name = spec.display_name
    if spec.password is not None:
        user.password_hash = hash_password(spec.password)
    db.flush()
    return user


def list_users(db: Session) -> list[User]:
    return list(db.scalars(select(User).order_by(User.username)))
