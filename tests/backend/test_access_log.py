"""The access log names the status of every request, an unhandled exception's 500 included."""

from __future__ import annotations

import asyncio
import logging

import pytest

from backend.app import AccessLog


class _Route:
    path = "/api/patients/{patient_id}"


def _call(app) -> list[dict]:
    sent: list[dict] = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "method": "GET", "path": "/api/patients/7", "query_string": b"name=Doe", "route": _Route()}
    asyncio.run(AccessLog(app)(scope, receive, send))
    return sent


def test_an_answered_request_is_logged_with_its_status_and_template_only(caplog):
    async def app(scope, receive, send):
        await send({"type": "http.response.start", "status": 404, "headers": []})
        await send({"type": "http.response.body", "body": b""})

    with caplog.at_level(logging.INFO, logger="backend.access"):
        _call(app)
    (line,) = [r.getMessage() for r in caplog.records if r.name == "backend.access"]
    assert line.startswith("GET /api/patients/{patient_id} 404 "), line
    assert "7" not in line.split()[1] and "Doe" not in line, line  # no id, no query string


def test_an_unhandled_exception_is_logged_as_500_and_still_raised(caplog):
    async def app(scope, receive, send):
        raise RuntimeError("a bug")

    with caplog.at_level(logging.INFO, logger="backend.access"), pytest.raises(RuntimeError):
        _call(app)
    (line,) = [r.getMessage() for r in caplog.records if r.name == "backend.access"]
    assert line.startswith("GET /api/patients/{patient_id} 500 "), line
