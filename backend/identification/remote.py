"""A device run's controls over Zenoh: stop, pose confirmation and progress from any backend of its site.

A device run is supervised by the backend that started it: an asyncio task in
its event loop (:func:`backend.identification.device_run.supervise`), with its
stop handle and pose-confirmation event in that process's memory. Behind one
origin with several backends (``deploy/README.md``), the therapist's next
request, a stop, "the leg is set" or a poll of the run's progress, may reach
another backend. So the backend
that runs a device run declares its ``control`` queryable for as long as it
runs (:func:`hardware.protocol.keys.identification_control_key`), and the
routes of the other backends ask it there (:func:`ask_run`), as a session's
stop reaches its worker (:mod:`backend.session.worker`).

Requests: ``{"type": "stop", "reason": "stopped by <user>"}``,
``{"type": "confirm"}`` and ``{"type": "progress"}`` (record k of n, stage,
live samples: what the row shows while the run lasts). Answers: ``{"ok":
true}`` (with ``progress`` for the last), or ``{"ok": false, "status": 409,
"error": ...}``. The asking backend has checked that its user
may (the records are shared) and writes the audit entry; the running one acts
as if its own route had been called.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Awaitable, Callable

import zenoh

from backend.device.service import ask_json
from hardware.protocol import keys

__all__ = ["RunControl", "ask_run", "REQUEST_TYPES", "ANSWER_TIMEOUT_S"]

log = logging.getLogger(__name__)

REQUEST_TYPES = ("stop", "confirm", "progress")
#: How long the asking backend waits for the running one's answer [s] (its event loop takes the request).
ANSWER_TIMEOUT_S = 3.0
#: A stop's reason is a short sentence ("stopped by <user>"); nothing longer is taken.
MAX_REASON_CHARS = 120


def parse_request(payload: bytes) -> dict | None:
    """The request in a query's payload, or None if it is not one.

    Examples
    --------
    >>> parse_request(b'{"type": "stop", "reason": "stopped by ana"}')
    {'type': 'stop', 'reason': 'stopped by ana'}
    >>> parse_request(b'{"type": "fit"}') is None, parse_request(b'[') is None
    (True, True)
    """
    try:
        request = json.loads(payload)
    except ValueError:
        return None
    if not isinstance(request, dict) or request.get("type") not in REQUEST_TYPES:
        return None
    if request["type"] == "stop":
        reason = request.get("reason")
        if not isinstance(reason, str) or not reason:
            return None
        return {"type": "stop", "reason": reason[:MAX_REASON_CHARS]}
    return {"type": request["type"]}


class RunControl:
    """The ``control`` queryable of one device run, in the backend that runs it.

    Parameters
    ----------
    zenoh_session : zenoh.Session
        The backend's session.
    site : str
    identification_id : int
    loop : asyncio.AbstractEventLoop
        The event loop the run's supervision runs in: ``handle`` runs there.
    handle : callable
        ``await handle(request)`` returns the answer (a dict with ``ok``).
    """

    def __init__(self, zenoh_session: zenoh.Session, *, site: str, identification_id: int,
                 loop: asyncio.AbstractEventLoop, handle: Callable[[dict], Awaitable[dict]]):
        self.key = keys.identification_control_key(site, identification_id)
        self._loop = loop
        self._handle = handle
        self._queryable = zenoh_session.declare_queryable(self.key, self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        # A Zenoh callback thread: the request is taken in the event loop, and waited for here.
        request = parse_request(query.payload.to_bytes() if query.payload is not None else b"")
        if request is None:
            answer = {"ok": False, "status": 422, "error": "not a request a device run takes"}
        else:
            future = asyncio.run_coroutine_threadsafe(self._handle(request), self._loop)
            try:
                answer = future.result(ANSWER_TIMEOUT_S)
            except Exception as exc:  # the loop is closing, or the handler failed: say so
                future.cancel()
                answer = {"ok": False, "status": 503, "error": f"the backend running it could not take it ({type(exc).__name__})"}
        try:
            query.reply(self.key, json.dumps(answer).encode())
        except Exception as exc:  # the asking backend gave up: nobody to tell
            log.debug("device run control reply not sent: %s", exc)
        finally:
            query.drop()

    def close(self) -> None:
        """Take the queryable away (the run ended)."""
        try:
            self._queryable.undeclare()
        except Exception:  # the Zenoh session closed first, at shutdown
            pass


def ask_run(zenoh_session: zenoh.Session, *, site: str, identification_id: int, request: dict,
            timeout_s: float = ANSWER_TIMEOUT_S) -> dict | None:
    """Send ``request`` to the backend of ``site`` that runs the device run; its answer, None if none.

    Blocks up to ``timeout_s``: call it off the event loop.
    """
    return ask_json(zenoh_session, keys.identification_control_key(site, identification_id), request, timeout_s=timeout_s)
