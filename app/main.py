"""The FastAPI application: create_app(settings) wires the database, routers and ticker."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import sys
from collections.abc import AsyncIterator

from fastapi import FastAPI
from starlette.concurrency import run_in_threadpool

from app.accounts.auth import Anyone
from app.accounts.router import router as accounts_router
from app.api.errors import install_error_handlers
from app.api.server_time import router as server_time_router
from app.api.static_files import mount_frontend
from app.api.unit_of_work import STREAM_SLOTS, DatabaseSlots, check_routes
from app.approach.router import router as approach_router
from app.audit.router import router as audit_router
from app.db import make_engine, make_sessionmaker, reader, refresh_statistics, utcnow
from app.intake.router import router as intake_router
from app.migrate import check_migrated
from app.patients.router import router as patients_router
from app.reports.router import router as reports_router
from app.reports.study_router import router as study_router
from app.security import install_defences
from app.sessions.archive_router import router as archive_router
from app.sessions.held_router import router as held_router
from app.sessions.hub import Hub
from app.sessions.mocap import router as mocap_router
from app.sessions.notify import HUB, listen, listens
from app.sessions.robot_status_router import router as robot_status_router
from app.sessions.router import router as sessions_router
from app.sessions.service import seconds_to_next_window_end, tick_live_sessions
from app.sessions.tokens_router import router as tokens_router
from app.settings import Settings

log = logging.getLogger("attune")

# How often the database's planner statistics are refreshed: a clinic's history grows by
# tens of sessions a day, so an hour-old picture of it plans as well as a fresh one.
STATISTICS_SECONDS = 3600.0

DESCRIPTION = """
Attune hosts one adaptation session per patient visit. A scale posts exercise events,
the engine adapts the robot's behaviour window by window, and the robot reads what to do
from `robot-command`. Clinicians sign in with `POST /api/auth/token`; the scale and the
robot use the device tokens a session gives when it is created.
"""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings``; refuses a database that is not migrated."""

    settings = settings or Settings()
    engine = make_engine(
        settings.resolved_database_url,
        # The health check and the ticker never wait; the streams read in slots of their own.
        connections=settings.database_slots + 2 + STREAM_SLOTS,
        lock_timeout_seconds=settings.database_lock_timeout_seconds,
    )
    try:
        check_migrated(engine)
    except Exception:
        engine.dispose()
        raise

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        async def ticker() -> None:
            wait = settings.live_tick_seconds
            while True:
                await asyncio.sleep(wait)
                wait = settings.live_tick_seconds
                try:
                    async with slots.slot(wait=True):
                        # The closes' commits hand their entries to this worker's streams
                        # (notify.py): nothing is left to wake.
                        await run_in_threadpool(tick_live_sessions, app.state.sessionmaker)
                        # Woken as the next window ends (service.py says why), not later.
                        wait = await run_in_threadpool(
                            seconds_to_next_window_end,
                            app.state.sessionmaker,
                            utcnow(),
                            settings.live_tick_seconds,
                        )
                except Exception:  # a failed tick must not stop the next one
                    log.exception("live session tick failed")

        async def refresh() -> None:
            try:
                async with slots.slot(wait=True):
                    await run_in_threadpool(refresh_statistics, engine)
            except Exception:  # stale statistics slow some reads; they break none
                log.exception("refreshing the database statistics failed")

        async def statistics() -> None:
            while True:
                await asyncio.sleep(STATISTICS_SECONDS)
                await refresh()

        await refresh()  # a server restarted on a year's history plans its first reads well
        tasks = [asyncio.create_task(ticker()), asyncio.create_task(statistics())]
        if listens(settings.resolved_database_url):
            tasks.append(asyncio.create_task(listen(settings.resolved_database_url, app.state.hub)))
        try:
            yield
        finally:
            for task in tasks:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
            engine.dispose()

    app = FastAPI(title="Attune", version="0.1.0", description=DESCRIPTION, lifespan=lifespan)
    app.state.settings = settings
    app.state.engine = engine
    app.state.sessionmaker = make_sessionmaker(engine)
    app.state.reader = reader(engine)
    # With LISTEN/NOTIFY the streams' poll is only a safety net; SQLite's workers rely on it.
    app.state.hub = Hub(poll_seconds=10.0 if listens(settings.resolved_database_url) else 1.0)
    app.state.sessionmaker.configure(info={HUB: app.state.hub})  # commits feed the streams
    slots = DatabaseSlots(settings.database_slots, settings.database_wait_seconds)
    app.state.database_slots = slots
    app.state.stream_slots = DatabaseSlots(STREAM_SLOTS, settings.database_wait_seconds)
    install_error_handlers(app)
    install_defences(app)

    @app.get(
        "/api/health",
        tags=["health"],
        summary="Whether the server and database answer",
        dependencies=[Anyone],
    )
    def health() -> dict[str, str]:
        with engine.connect() as connection:
            connection.exec_driver_sql("SELECT 1")
        return {"status": "ok"}

    # Starlette tries the routes in order: the devices' routes, posted to many times a
    # second, come first (the sessions' then the others' keep their order among themselves,
    # so every URL matches the route it matched before).
    for router in (
        sessions_router,
        mocap_router,
        held_router,
        robot_status_router,
        server_time_router,
        accounts_router,
        patients_router,
        intake_router,
        reports_router,
        study_router,
        archive_router,
        tokens_router,
        approach_router,
        audit_router,
    ):
        app.include_router(router, prefix="/api")
    check_routes(app.routes)

    mount_frontend(app)
    return app


def app_from_environment() -> FastAPI:
    """For uvicorn's --factory: settings from ATTUNE_* variables and .env."""
    # A post's thread lets the GIL go at each database call and, while a window's close
    # computes (the learner's numpy), got it back only at Python's 5 ms switch interval:
    # some 5 ms a call. At 0.5 ms, bench ingest --sessions 20: p99 0.41-0.75 of before.
    sys.setswitchinterval(0.0005)
    app = create_app(Settings())
    # A full collection scans every object the collector tracks and stops every thread while
    # it does: the start-up's 150 000 (modules, the app, SQLAlchemy's and pydantic's) made one
    # 130-160 ms here, several a minute under load, and they are never garbage. Frozen, a
    # collection scans only what the process made since.
    gc.collect()
    gc.freeze()
    return app
