"""Requests with a database session are admitted a few at a time; stop and e-stop never wait."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

from fastapi import Depends, FastAPI, Request
from fastapi.testclient import TestClient

from backend.auth.dependencies import get_db, urgent
from backend.session.views import estop_session, stop_session


class _Database:
    def __init__(self, slots: int):
        self.request_slots = asyncio.Semaphore(slots)
        self.opened = 0

    def session(self):
        self.opened += 1
        return SimpleNamespace(close=lambda: None)


def _request(database, endpoint):
    return SimpleNamespace(app=SimpleNamespace(state=SimpleNamespace(db=database)), scope={"endpoint": endpoint})


async def _first(gen):
    return await asyncio.wait_for(gen.__anext__(), timeout=0.2)


def test_stop_and_estop_do_not_wait_for_admission_when_every_slot_is_taken():
    async def scenario():
        full = _Database(slots=0)  # every admission slot held by slow record reads
        for endpoint in (estop_session, stop_session):
            assert getattr(endpoint, "urgent", False)
            gen = get_db(_request(full, endpoint))
            await _first(gen)  # a session at once
            await gen.aclose()

        def ordinary():
            pass

        try:
            await _first(get_db(_request(full, ordinary)))
        except asyncio.TimeoutError:
            return full.opened
        raise AssertionError("an ordinary request got a session without a slot")

    assert asyncio.run(scenario()) == 2


def test_urgent_marks_the_endpoint_itself():
    def f():
        pass

    assert urgent(f) is f and f.urgent is True


def test_the_router_names_the_endpoint_before_the_dependencies_run():
    """get_db reads scope["endpoint"]: check FastAPI sets it that early."""
    app = FastAPI()

    def seen(request: Request) -> bool:
        return getattr(request.scope.get("endpoint"), "urgent", False)

    @app.post("/stop")
    @urgent
    async def stop(flag: bool = Depends(seen)) -> dict:
        return {"urgent": flag}

    @app.get("/read")
    async def read(flag: bool = Depends(seen)) -> dict:
        return {"urgent": flag}

    with TestClient(app) as client:
        assert client.post("/stop").json() == {"urgent": True}
        assert client.get("/read").json() == {"urgent": False}
