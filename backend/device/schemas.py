"""API schemas of devices."""

from __future__ import annotations

from pydantic import BaseModel

__all__ = ["DeviceRead"]


class DeviceRead(BaseModel):
    id: str
    kind: str | None
    online: bool
    site: str
    period_s: float | None
    busy_session_id: str | None
    info: dict
