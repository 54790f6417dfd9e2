"""A route that takes the request's database session must commit it: start-up refuses one
that would not (app/api/unit_of_work.py check_routes), however its router was included."""

from __future__ import annotations

import pytest
from fastapi import APIRouter, FastAPI

from app.api.deps import DbSession, UnitOfWorkRoute
from app.api.unit_of_work import api_routes, check_routes


def app_with(router: APIRouter) -> FastAPI:
    app = FastAPI()
    app.include_router(router, prefix="/api")
    return app


def test_an_included_router_without_the_unit_of_work_is_refused():
    plain = APIRouter()

    @plain.get("/things")
    def things(db: DbSession) -> list[int]:
        return []

    for _ in range(2):  # every app that includes it: a refusal is not remembered as checked
        with pytest.raises(RuntimeError, match="route /api/things uses the request's database"):
            check_routes(app_with(plain).routes)


def test_a_route_added_to_a_checked_router_is_checked():
    router = APIRouter()

    @router.get("/ping")
    def ping() -> str:
        return "pong"

    check_routes(app_with(router).routes)

    @router.get("/things")
    def things(db: DbSession) -> list[int]:
        return []

    with pytest.raises(RuntimeError, match="route /api/things uses the request's database"):
        check_routes(app_with(router).routes)


def test_a_unit_of_work_router_and_a_route_without_the_database_pass():
    committed, free = APIRouter(route_class=UnitOfWorkRoute), APIRouter()

    @committed.get("/things")
    def things(db: DbSession) -> list[int]:
        return []

    @free.get("/ping")
    def ping() -> str:
        return "pong"

    check_routes(app_with(committed).routes)
    check_routes(app_with(free).routes)


def test_every_route_of_the_app_is_seen(client):
    paths = {path for path, _ in api_routes(client.app.routes)}
    assert {"/api/sessions", "/api/auth/token", "/api/audit"} <= paths
