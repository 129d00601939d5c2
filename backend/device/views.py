"""Routes of ``/api/devices``."""

from __future__ import annotations

import time

from fastapi import APIRouter, Depends, HTTPException, Request
from sqlalchemy.orm import Session

from backend.audit.service import record as audit
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.user.models import ROLES, User

from backend.device.schemas import DeviceRead
from backend.device.service import DeviceRecord
from hardware.protocol.frames import EstopAction, EstopFrame, encode
from hardware.protocol import keys

router = APIRouter(prefix="/api/devices", tags=["devices"])


def _read(record: DeviceRecord) -> DeviceRead:
    return DeviceRead(
        id=record.id,
        kind=record.kind,
        online=record.online,
        site=record.site,
        period_s=record.period_s,
        busy_session_id=record.busy_session_id,
        info=record.info,
    )


@router.get("", response_model=list[DeviceRead], dependencies=[Depends(require_role(*ROLES))])
def list_devices(request: Request) -> list[DeviceRead]:
    """Every device seen on this site, online or not."""
    return [_read(d) for d in request.app.state.devices.list()]


@router.get("/{device_id}", response_model=DeviceRead, responses={404: {}}, dependencies=[Depends(require_role(*ROLES))])
def get_device(device_id: str, request: Request) -> DeviceRead:
    record = request.app.state.devices.get(device_id)
    if record is None:
        raise HTTPException(404, f"unknown device {device_id!r}")
    return _read(record)


@router.post("/{device_id}/rearm", response_model=DeviceRead, responses={404: {}, 409: {}})
def rearm_device(
    device_id: str, request: Request, db: Session = Depends(get_db), user: User = Depends(require_role("admin", "therapist"))
) -> DeviceRead:
    """Release a latched e-stop; refused while a session runs on the device."""
    registry = request.app.state.devices
    record = registry.get(device_id)
    if record is None:
        raise HTTPException(404, f"unknown device {device_id!r}")
    if record.busy_session_id is not None:
        raise HTTPException(409, "a session is running on this device")
    frame = EstopFrame(1, time.time_ns(), EstopAction.REARM)
    request.app.state.zenoh.put(keys.device_key(registry.site, device_id, "estop"), encode(frame))
    registry.refresh_info(device_id)
    audit(db, action="device.rearm", actor=user, target_type="device", target_id=device_id, ip=client_ip(request))
    return _read(registry.get(device_id))
