"""Track device nodes by Zenoh liveliness and fetch their ``info``.

A node's liveliness token appears when it starts and disappears when it stops
or its link is lost; the registry follows the tokens (with history, so nodes
that were up before the backend are seen too) and asks each new node for its
kind, parameters and hard limits.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass, field

import zenoh

from hardware.protocol import keys

__all__ = ["DeviceRecord", "DeviceRegistry", "DeviceConfigError", "ask_json", "claim_device", "configure_device"]

log = logging.getLogger(__name__)


class DeviceConfigError(ValueError):
    """A device refused a ``config`` request, or did not answer it (the message says which)."""


def ask_json(zenoh_session, key: str, request: dict, *, timeout_s: float) -> dict | None:
    """Query ``key`` with ``request`` as JSON; the first JSON answer, None if none came in ``timeout_s``."""
    for reply in zenoh_session.get(key, payload=json.dumps(request).encode(), timeout=timeout_s):
        if reply.ok is None:
            continue
        try:
            return json.loads(reply.ok.payload.to_bytes())
        except ValueError:  # not JSON: not an answer of ours
            continue
    return None


def configure_device(zenoh_session, *, site: str, device_id: str, request: dict, what: str, timeout_s: float = 2.0) -> dict:
    """Send ``request`` to a node's ``config`` queryable and return what it applied.

    ``what`` names the request in the errors ("the relax hint").

    Raises
    ------
    DeviceConfigError
        The node answered with an error, or no node confirmed within ``timeout_s``.
    """
    answer = ask_json(zenoh_session, keys.device_key(site, device_id, "config"), request, timeout_s=timeout_s)
    if answer is None:
        raise DeviceConfigError(f"device {device_id!r} did not confirm {what}")
    if answer.get("ok"):
        return answer.get("applied")
    raise DeviceConfigError(f"device {device_id!r} refused {what}: {answer.get('error')}")


def claim_device(zenoh_session, *, site: str, device_id: str, session_tag: int, release: bool = False,
                 timeout_s: float = 2.0, attempts: int = 3) -> str | None:
    """Ask a node for the device, for the session tagged ``session_tag``; None if granted.

    The node is the arbiter (``claim`` queryable, :mod:`hardware.node.runtime`):
    of two backends starting sessions on one device at once, one is granted it.
    With ``release`` a claim not taken up is given back (best effort).

    Returns
    -------
    str or None
        None when granted (or released); otherwise why not, for the 409.
    """
    request = {"session_tag": int(session_tag), "action": "release" if release else "claim"}
    for _ in range(attempts):  # a query lost on a lossy link is asked again
        answer = ask_json(zenoh_session, keys.device_key(site, device_id, "claim"), request, timeout_s=timeout_s)
        if answer is not None:
            if answer.get("granted") or (release and answer.get("released")):
                return None
            return str(answer.get("error", "refused"))
        if release:
            return None  # the claim lapses on its own (hardware.node.runtime.CLAIM_HOLD_S)
    return "the device did not answer its claim"


@dataclass
class DeviceRecord:
    """What the backend knows of one device."""

    id: str
    site: str
    online: bool = False
    kind: str | None = None
    info: dict = field(default_factory=dict)
    busy_session_id: str | None = None
    last_change_utc: float = field(default_factory=time.time)

    @property
    def period_s(self) -> float | None:
        return self.info.get("period_s")


class DeviceRegistry:
    """The devices of one site, kept current from liveliness tokens."""

    def __init__(self, session: zenoh.Session, site: str, info_timeout_s: float = 2.0):
        self._session = session
        self.site = site
        self.info_timeout_s = info_timeout_s
        self._devices: dict[str, DeviceRecord] = {}
        self._lock = threading.Lock()
        self._subscriber = None

    def start(self) -> None:
        self._subscriber = self._session.liveliness().declare_subscriber(
            keys.devices_wildcard(self.site, "alive"), self._on_token, history=True
        )

    def _on_token(self, sample: zenoh.Sample) -> None:
        try:
            _site, device_id, _topic = keys.parse_device_key(str(sample.key_expr))
        except ValueError:
            return
        online = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            record = self._devices.setdefault(device_id, DeviceRecord(device_id, self.site))
            record.online = online
            record.last_change_utc = time.time()
        log.info("device %s %s", device_id, "online" if online else "offline")
        if online:
            # A query from inside a Zenoh callback would wait on that same callback thread.
            threading.Thread(target=self.refresh_info, args=(device_id,), daemon=True).start()

    def query_info(self, device_id: str) -> dict | None:
        """Ask a node for its info now; ``None`` if it does not answer in time."""
        replies = self._session.get(
            keys.device_key(self.site, device_id, "info"), timeout=self.info_timeout_s
        )
        for reply in replies:
            if reply.ok is not None:
                try:
                    return json.loads(reply.ok.payload.to_bytes())
                except ValueError:
                    log.warning("device %s sent unreadable info", device_id)
        return None

    def refresh_info(self, device_id: str) -> dict | None:
        """Query a node's info and store it in its record."""
        info = self.query_info(device_id)
        if info is not None:
            with self._lock:
                record = self._devices.setdefault(device_id, DeviceRecord(device_id, self.site))
                record.info = info
                record.kind = info.get("kind")
        return info

    def get(self, device_id: str) -> DeviceRecord | None:
        with self._lock:
            return self._devices.get(device_id)

    def list(self) -> list[DeviceRecord]:
        with self._lock:
            return sorted(self._devices.values(), key=lambda d: d.id)

    def set_busy(self, device_id: str, session_id: str | None) -> None:
        with self._lock:
            if device_id in self._devices:
                self._devices[device_id].busy_session_id = session_id
