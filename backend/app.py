"""The FastAPI application of a backend node.

The lifespan opens one Zenoh session (by default an embedded router on
loopback, so every Zenoh client on the machine sees the devices), starts the
device registry and the session manager, and closes them in reverse order.
"""

from __future__ import annotations

import gc
import logging
import sys
from contextlib import asynccontextmanager
from pathlib import Path

import zenoh
from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse

from backend.config import Settings
from backend.device.service import DeviceRegistry
from backend.device.views import router as device_router
from backend.session.admittance import InnerPdGains
from backend.session.service import SessionManager
from backend.session.views import router as session_router
from hardware.profiles import load_rig_profile
from hardware.zenoh_config import make_config

__all__ = ["create_app"]

log = logging.getLogger(__name__)


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app; nothing is opened until the lifespan starts."""
    settings = settings or Settings.from_env()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # Control threads must get the GIL back within a fraction of a 1 kHz period
        # (the default switch interval is 5 ms).
        sys.setswitchinterval(0.0002)
        config = make_config(
            mode=settings.zenoh_mode,
            listen=settings.zenoh_listen if settings.zenoh_mode != "client" else None,
            connect=settings.zenoh_connect,
        )
        session = zenoh.open(config)
        devices = DeviceRegistry(session, settings.site)
        devices.start()
        profile = load_rig_profile(settings.rig_profile)
        sessions = SessionManager(
            zenoh_session=session,
            devices=devices,
            inner_pd=InnerPdGains(profile["Kp_N_per_m"], profile["Kd_N_s_per_m"]),
            worker_connect=settings.worker_endpoints(),
            link_timeout_s=settings.link_timeout_s,
        )
        app.state.settings = settings
        app.state.zenoh = session
        app.state.devices = devices
        app.state.sessions = sessions
        # Start-up objects live as long as the process: freeze them out of the
        # collector's full passes, which otherwise pause control threads for ms.
        gc.collect()
        gc.freeze()
        log.info("backend up: site %s, zenoh %s %s", settings.site, settings.zenoh_mode, settings.zenoh_listen)
        try:
            yield
        finally:
            sessions.stop_all()
            session.close()

    app = FastAPI(title="Rehab console", version="0.1.0", lifespan=lifespan)
    app.include_router(device_router)
    app.include_router(session_router)

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        # The default handler echoes the input, which cannot be JSON when it is NaN,
        # and would put patient data into error bodies later: keep where and why only.
        detail = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")} for e in exc.errors()]
        return JSONResponse({"detail": detail}, status_code=422)

    @app.get("/api/health", tags=["health"])
    def health() -> dict:
        return {"status": "ok"}

    _mount_frontend(app, settings.frontend_dir)
    return app


def _mount_frontend(app: FastAPI, dist: Path) -> None:
    """Serve the built SPA: files as they are, every other non-API path as index.html."""
    dist = dist.resolve()

    @app.get("/{path:path}", include_in_schema=False)
    def spa(path: str):
        if path.startswith("api/"):
            raise HTTPException(404, "not found")
        index = dist / "index.html"
        if not index.is_file():
            raise HTTPException(503, "frontend not built: run `make run` (it builds frontend/dist)")
        target = (dist / path).resolve()
        if path and target.is_file() and dist in target.parents:
            return FileResponse(target)
        return FileResponse(index)
