"""The security headers on the backend's own error responses: an unhandled exception's 500
(Starlette's ServerErrorMiddleware answers it from outside every middleware of the app)
and an HTTPException's. The app as the backend builds it, in-process, its lifespan not
started (no Zenoh, no database: the failing route needs neither)."""

from __future__ import annotations

import warnings

import pytest

from backend.app import create_app
from backend.config import Settings
from backend.security_headers import APP_CSP, HSTS

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # Starlette's note on httpx, not ours
    from fastapi.testclient import TestClient


class _Broken(RuntimeError):
    pass


@pytest.fixture
def app(tmp_path):
    app = create_app(Settings(data_dir=tmp_path))

    def broken() -> dict:
        raise _Broken("a bug")

    app.add_api_route("/api/test-broken", broken, methods=["GET"])
    # Ahead of the SPA's catch-all GET route, which would answer the path otherwise.
    app.router.routes.insert(0, app.router.routes.pop())
    return app


def _assert_headers(response, *, https: bool) -> None:
    h = response.headers
    assert h.get_list("content-security-policy") == [APP_CSP]
    assert "frame-ancestors 'none'" in h["content-security-policy"]
    assert h["x-content-type-options"] == "nosniff"
    assert h["referrer-policy"] == "no-referrer"
    assert h.get("strict-transport-security") == (HSTS if https else None)


@pytest.mark.parametrize("scheme", ["https", "http"])
def test_an_unhandled_exceptions_500_carries_the_security_headers(app, scheme):
    client = TestClient(app, base_url=f"{scheme}://testserver", raise_server_exceptions=False)
    r = client.get("/api/test-broken")
    assert r.status_code == 500
    assert r.text == "Internal Server Error"  # Starlette's body: nothing of the error
    _assert_headers(r, https=scheme == "https")


def test_the_exception_still_reaches_the_server_after_the_500(app):
    # uvicorn logs the traceback of what ServerErrorMiddleware re-raises: it must still be raised.
    with pytest.raises(_Broken):
        TestClient(app).get("/api/test-broken")


def test_an_http_errors_response_carries_them_too(app):
    r = TestClient(app, base_url="https://testserver").get("/api/no-such-route")
    assert r.status_code == 404
    _assert_headers(r, https=True)
