"""The FastAPI application of a backend node.

The lifespan opens one Zenoh session (by default an embedded router on
loopback, so every Zenoh client on the machine sees the devices), starts the
device registry and the session manager, and closes them in reverse order.
"""

from __future__ import annotations

import gc
import logging
import time
from contextlib import asynccontextmanager
from pathlib import Path

import anyio
import zenoh
from fastapi import FastAPI, HTTPException, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.assist.views import router as assist_router
from backend.assist.views import session_router as assist_session_router
from backend.audit.views import router as audit_router
from backend.auth.service import AuthPolicy, SessionCache
from backend.auth.views import router as auth_router
from backend.compute import ComputePool
from backend.identification.service import mark_interrupted
from backend.identification.views import router as identification_router
from backend.calibration.views import router as calibration_router
from backend.config import Settings
from backend.database.core import Database, upgrade
from backend.patient.views import router as patient_router
from backend.recording.views import router as recording_router
from backend.review.views import patient_router as progress_router
from backend.review.views import router as clinical_router
from backend.security_headers import SecurityHeaders
from backend.user.views import router as user_router
from backend.device.service import DeviceRegistry
from backend.device.views import router as device_router
from backend.emg.views import compare_router as emg_compare_router
from backend.emg.views import router as emg_router
from backend.emg.reference_views import router as emg_reference_router
from backend.session.admittance import InnerPdGains
from backend.node_id import node_id
from backend.session.service import SessionManager, mark_orphaned_sessions
from backend.session.views import router as session_router
from backend.stability.views import router as stability_router
from backend.viewer3d.supervisor import Viewer3DSupervisor
from backend.viewer3d.views import router as viewer3d_router
from hardware.profiles import load_rig_profile
from hardware.realtime import ROUTER_PRIORITY, promote_zenoh_threads
from hardware.zenoh_config import make_config

__all__ = ["create_app"]

log = logging.getLogger(__name__)
access = logging.getLogger("backend.access")


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app; nothing is opened until the lifespan starts."""
    settings = settings or Settings.from_env()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        settings.recordings_dir.mkdir(parents=True, exist_ok=True)
        upgrade(settings.effective_database_url)  # the schema is Alembic's: bring it to head
        # Few worker threads for the sync routes: with anyio's default 40, under
        # load they fought over the GIL and served fewer requests than one thread.
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.worker_threads
        db = Database(settings.effective_database_url)
        config = make_config(
            mode=settings.zenoh_mode,
            listen=settings.zenoh_listen if settings.zenoh_mode != "client" else None,
            connect=settings.zenoh_connect,
            tls=settings.zenoh_tls,  # its children read the same files from REHAB_ZENOH_TLS_*
        )
        session = zenoh.open(config)
        devices = DeviceRegistry(session, settings.site)
        devices.start()
        if settings.zenoh_mode == "router":
            # A device that is a Zenoh client of this router (behind it, or over UDP) has its
            # frames routed by these threads: real-time, but below the frame-carrying threads of
            # the loops' processes, which a new client's handshake here must not hold off a CPU.
            promote_zenoh_threads(priority=ROUTER_PRIORITY)
        profile = load_rig_profile(settings.rig_profile)
        app.state.compute = ComputePool(workers=settings.compute_workers)
        sessions = SessionManager(
            zenoh_session=session,
            devices=devices,
            inner_pd=InnerPdGains(profile["Kp_N_per_m"], profile["Kd_N_s_per_m"]),
            worker_connect=settings.worker_endpoints(),
            database=db,
            recordings_dir=settings.recordings_dir,
            link_timeout_s=settings.link_timeout_s,
            min_free_recording_bytes=settings.min_free_recording_mb * 1e6,
            rig_profile=settings.rig_profile,
            allow_unstable_on_simulators=settings.allow_unstable_on_simulators,
            compute=app.state.compute,
            spare_workers=settings.spare_workers,
            spare_recorders=settings.spare_recorders,
            node_id=node_id(settings.data_dir),
        )
        app.state.settings = settings
        app.state.node_id = node_id(settings.data_dir)  # this backend among those sharing the database
        app.state.db = db
        app.state.auth_policy = AuthPolicy(
            inactivity_timeout_s=settings.inactivity_timeout_s, absolute_lifetime_s=settings.absolute_lifetime_s
        )
        app.state.auth_cache = SessionCache()
        app.state.zenoh = session
        app.state.devices = devices
        app.state.sessions = sessions
        # The cable robot's 3-D view: its own process, started once a cable session runs.
        app.state.viewer3d = Viewer3DSupervisor(
            site=settings.site, port=settings.viser_port, zenoh_connect=settings.worker_endpoints(), list_sessions=sessions.list
        )
        app.state.viewer3d.start()
        with db.session() as startup:
            mark_interrupted(startup, app.state.node_id)
            mark_orphaned_sessions(startup, app.state.node_id)
        app.state.background_tasks = set()  # fits in the compute pool, held until they end
        app.state.compute.start()
        # What exists now (the imported stack: numpy, scipy, zenoh, SQLAlchemy,
        # FastAPI) lives as long as the process: keep it out of the collector's
        # full passes, which took 110-140 ms each and stalled every request.
        gc.collect()
        gc.freeze()
        log.info("backend up: site %s, zenoh %s %s", settings.site, settings.zenoh_mode, settings.zenoh_listen)
        try:
            yield
        finally:
            sessions.stop_all()
            app.state.viewer3d.close()
            app.state.compute.close()
            session.close()
            db.dispose()

    telemetry = None if settings.opentelemetry else {"tracing": False, "metrics": False, "logs": False, "operation_spans": False}
    app = FastAPI(title="Rehab console", version="0.1.0", lifespan=lifespan, telemetry=telemetry)
    for router in (auth_router, user_router, patient_router, audit_router, device_router, session_router, recording_router):
        app.include_router(router)
    app.include_router(stability_router)
    for router in (assist_router, assist_session_router, emg_router, emg_compare_router):
        app.include_router(router)
    app.include_router(identification_router)
    app.include_router(calibration_router)
    app.include_router(emg_reference_router)
    app.include_router(clinical_router)
    app.include_router(progress_router)
    app.include_router(viewer3d_router)

    app.add_middleware(AccessLog)
    app.add_middleware(SecurityHeaders)

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        # The default handler echoes the input, which cannot be JSON when it is NaN,
        # and would put patient data into error bodies later: keep where and why only.
        detail = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")} for e in exc.errors()]
        return JSONResponse({"detail": detail}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        # A 422 has one documented shape, FastAPI's list of {loc, msg, type}: our
        # own refusals (a limit outside the device's, unstable gains) take it too.
        if exc.status_code == 422 and isinstance(exc.detail, str):
            body = {"detail": [{"loc": [], "msg": exc.detail, "type": "value_error"}]}
            return JSONResponse(body, status_code=422, headers=getattr(exc, "headers", None))
        return await http_exception_handler(request, exc)

    @app.get("/api/health", tags=["health"])
    def health() -> dict:
        return {"status": "ok"}

    _mount_frontend(app, settings.frontend_dir)
    return app


class AccessLog:
    """Our own access log instead of uvicorn's: the route's template, never the
    query string or the ids in the path, which could name or identify a patient.
    (Pure ASGI: a BaseHTTPMiddleware would cost a millisecond a request.)"""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = time.perf_counter()
        status = {"code": 0}

        async def send_and_note(message):
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_and_note)
        except BaseException:
            # Unhandled: Starlette's outermost middleware answers 500 after us, if nothing was sent yet.
            if status["code"] == 0:
                status["code"] = 500
            raise
        finally:
            template = getattr(scope.get("route"), "path", "") or "(no route)"
            access.info("%s %s %d %.1f ms", scope["method"], template, status["code"], (time.perf_counter() - started) * 1e3)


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
