"""One unit of work per request, finished in the endpoint's own thread, in a bounded slot.

A sync endpoint runs in a worker thread; FastAPI then validates its answer and closes its
dependencies in other worker threads. Were the transaction committed there, a request would
hold its connection (and SQLite's write lock) while queueing for a thread: with every thread
waiting for a connection, no owner could finish (issue 11's deadlock). So the route commits
the request's transaction in the endpoint's thread as soon as the endpoint returns, and at
most ``database_slots`` requests (fewer than the pool's connections and the thread pool's
threads) do database work at once; a few others wait in the event loop, holding nothing, and
answer 503 with Retry-After when no slot frees up in time; past those, 503 at once.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import inspect
from collections.abc import AsyncIterator, Callable, Iterator
from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.routing import APIRoute, iter_route_contexts
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.responses import Response

from app.db import DatabaseBusy

# Open streams read (their log, sign-in re-checks) in slots of their own: behind a queue of
# writers waiting for SQLite's lock, their reads, which WAL lets run beside a writer, waited too.
STREAM_SLOTS = 2


# Past its limit a queue only grows: with more than this many requests per slot already
# waiting, a new one answers 503 at once rather than after the wait. 32 a slot is about what
# one SQLite worker answers within the wait (2 s at some 130 a second); 2 a slot shed half of
# 200 sessions' events (bench ingest: 1 970 of 4 000) that waiting would have stored in time.
WAITING_PER_SLOT = 32


class DatabaseSlots:
    """At most ``size`` requests at once do database work; a few more wait, then give up."""

    def __init__(self, size: int, wait_seconds: float) -> None:
        self.size = size
        self.wait_seconds = wait_seconds
        self.max_waiting = WAITING_PER_SLOT * size
        self._waiting = 0
        self._semaphore: asyncio.Semaphore | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    def _for_this_loop(self) -> asyncio.Semaphore:
        # One semaphore per event loop: a test client may run the same app in several loops.
        loop = asyncio.get_running_loop()
        if self._semaphore is None or self._loop is not loop:
            self._semaphore, self._loop, self._waiting = asyncio.Semaphore(self.size), loop, 0
        return self._semaphore

    @contextlib.asynccontextmanager
    async def slot(self, *, wait: bool = False) -> AsyncIterator[None]:
        """Hold one slot; DatabaseBusy after ``wait_seconds`` unless ``wait`` (the ticker)."""
        semaphore = self._for_this_loop()
        if wait or not semaphore.locked():
            await semaphore.acquire()  # a free slot is taken at once: no timer, no task
        elif self._waiting >= self.max_waiting:
            raise DatabaseBusy(
                f"the server is busy: {self._waiting} requests are waiting for the database"
            )
        else:
            self._waiting += 1
            try:
                await asyncio.wait_for(semaphore.acquire(), self.wait_seconds)
            except TimeoutError:
                raise DatabaseBusy(
                    f"the server is busy: no database slot freed within {self.wait_seconds:g} s"
                ) from None
            finally:
                self._waiting -= 1
        try:
            yield
        finally:
            semaphore.release()


async def get_db(request: Request) -> AsyncIterator[Session]:
    """The request's database session, in a slot; UnitOfWorkRoute commits it in its thread."""
    state = request.app.state
    async with state.database_slots.slot():
        # GET requests only read: on SQLite they then need not queue behind writers.
        bind = state.reader if request.method in ("GET", "HEAD") else None
        db = state.sessionmaker(bind=bind) if bind is not None else state.sessionmaker()
        try:
            yield db
        finally:
            if db.in_transaction():
                # Only when the endpoint never ran (a dependency failed) or read lazily after
                # its commit: the rollback talks to the database, so it goes to a thread.
                await asyncio.to_thread(db.close)
            else:
                db.close()


# scope="function": the slot is given back before the response is sent.
DbSession = Annotated[Session, Depends(get_db, scope="function")]

_DB = "attune_unit_of_work"


class InEndpointThread:
    """A dependency's value worked out in the endpoint's own thread, inside its unit of work."""

    # A sync dependency runs in a thread of its own: one that locks a row (on SQLite, takes
    # the write lock) would hold it while the request waits for the endpoint's thread. An
    # async dependency returning this does no database work; the route computes the value
    # just before the endpoint runs, so the lock is held only while the work is done.

    def __init__(self, compute: Callable[[], Any]) -> None:
        self.compute = compute


def finishing_unit_of_work(endpoint: Callable[..., Any]) -> Callable[..., Any]:
    """``endpoint`` that commits the request's transaction (rolls back on error) itself."""

    @functools.wraps(endpoint)
    def run(*args: Any, **kwargs: Any) -> Any:
        db: Session = kwargs.pop(_DB)
        try:
            for name, value in kwargs.items():
                if isinstance(value, InEndpointThread):
                    kwargs[name] = value.compute()
            result = endpoint(*args, **kwargs)
            db.commit()
        except BaseException:
            db.rollback()
            raise
        return result

    signature = inspect.signature(endpoint)
    # The same dependency as DbSession: FastAPI gives one request one instance of it.
    extra = inspect.Parameter(_DB, inspect.Parameter.KEYWORD_ONLY, annotation=DbSession)
    run.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=[
            *(p for p in signature.parameters.values() if p.kind != p.VAR_KEYWORD),
            extra,
        ]
    )
    return run


# What a lean path makes of a request: the work to do in its unit of work, or None when the
# request is not the plain well-formed case, which then goes FastAPI's way (and its errors).
LeanWork = Callable[[Session], Response]
LeanPath = Callable[[Request, bytes], LeanWork | None]


def lean_path(prepare: LeanPath) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Mark a device's write endpoint with ``prepare``, a way past FastAPI's dependency solving."""

    # A scale posts many small writes: solving the route's dependencies (the path id, the
    # bearer token, the database session, the body, the wrapper's unit of work) cost some 600
    # Python calls a post, as much as storing it. The route keeps its declared dependencies
    # (so its OpenAPI document and every error answer stay FastAPI's) and tries this first.
    def mark(endpoint: Callable[..., Any]) -> Callable[..., Any]:
        endpoint.lean_path = prepare  # type: ignore[attr-defined]
        return endpoint

    return mark


def _finish(db: Session, work: LeanWork) -> Response:
    """``work`` as one unit of work, committed (or rolled back) and closed in this thread."""
    try:
        try:
            response = work(db)
            db.commit()
        except BaseException:
            db.rollback()
            raise
    finally:
        db.close()
    return response


class UnitOfWorkRoute(APIRoute):
    """A route whose sync endpoint finishes the request's transaction in its own thread."""

    def __init__(self, path: str, endpoint: Callable[..., Any], **kwargs: Any) -> None:
        if not inspect.iscoroutinefunction(endpoint):
            endpoint = finishing_unit_of_work(endpoint)
        super().__init__(path, endpoint, **kwargs)

    def get_route_handler(self) -> Callable[[Request], Any]:
        full = super().get_route_handler()
        prepare: LeanPath | None = getattr(self.endpoint, "lean_path", None)
        if prepare is None:
            return full

        async def handle(request: Request) -> Response:
            try:
                body = await request.body()
            except HTTPException:
                raise  # a body past its limit: 413, as FastAPI's way answers
            except Exception:
                return await full(request)
            work = prepare(request, body)
            if work is None:
                return await full(request)
            state = request.app.state
            # The same unit of work as get_db and finishing_unit_of_work give: in a slot,
            # committed in the one thread that did the work.
            async with state.database_slots.slot():
                return await run_in_threadpool(_finish, state.sessionmaker(), work)

        return handle


def _uses_db(dependant: Any) -> bool:
    return any(d.call is get_db or _uses_db(d) for d in dependant.dependencies)


def api_routes(routes: list[Any]) -> list[tuple[str, APIRoute]]:
    """Every endpoint of an app with its full path, however its routers were included
    (from FastAPI 0.16x, ``app.routes`` holds the included routers, not their routes)."""
    found = []
    for context in iter_route_contexts(routes):
        route = getattr(context, "original_route", context)
        if isinstance(route, APIRoute):
            found.append((context.path, route))
    return found


# The routes checked so far (by id, held so an id is not reused): an app includes the same
# module-level routers' routes as every other app of the process.
_CHECKED: dict[int, APIRoute] = {}


def _own_routes(routes: list[Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """The routers' own routes with their full paths: FastAPI builds each app's copies of
    them (with their dependencies) only when asked, so walking those is a rebuild."""
    for route in routes:
        router = getattr(route, "original_router", None)
        if router is not None:
            yield from _own_routes(router.routes, prefix + route.include_context.prefix)
        else:
            yield prefix + getattr(route, "path", ""), route


def check_routes(routes: list[Any]) -> None:
    """Refuse to start if a route takes the request's database session but would never commit it."""
    for path, route in _own_routes(routes):
        if not isinstance(route, APIRoute) or id(route) in _CHECKED:
            continue
        if not isinstance(route, UnitOfWorkRoute) and _uses_db(route.dependant):
            raise RuntimeError(
                f"route {path} uses the request's database session: its router needs "
                "route_class=UnitOfWorkRoute, or its transaction is never committed"
            )
        _CHECKED[id(route)] = route
