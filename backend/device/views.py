"""Routes of ``/api/devices``."""

from __future__ import annotations

import time

from fastapi import APIRouter, HTTPException, Request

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


@router.get("", response_model=list[DeviceRead])
def list_devices(request: Request) -> list[DeviceRead]:
    """Every device seen on this site, online or not."""
    return [_read(d) for d in request.app.state.devices.list()]


@router.get("/{device_id}", response_model=DeviceRead)
def get_device(device_id: str, request: Request) -> DeviceRead:
    record = request.app.state.devices.get(device_id)
    if record is None:
        raise HTTPException(404, f"unknown device {device_id!r}")
    return _read(record)


@router.post("/{device_id}/rearm", response_model=DeviceRead)
def rearm_device(device_id: str, request: Request) -> DeviceRead:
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
    return _read(registry.get(device_id))
