"""UTC time helpers: every stored time is timezone-aware UTC."""

from __future__ import annotations

from datetime import datetime, timezone

__all__ = ["utcnow", "as_utc"]


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


def as_utc(value: datetime) -> datetime:
    """SQLite returns naive datetimes for aware columns: read them as UTC."""
    return value if value.tzinfo is not None else value.replace(tzinfo=timezone.utc)
