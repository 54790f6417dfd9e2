"""Fixtures for the device tests: a live clinic server on a loopback port that can be restarted."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest
from device_helpers import HOST, PASSWORD, Clinic, Running


@pytest.fixture(autouse=True)
def no_bridge_outlives_its_test() -> Iterator[None]:
    yield
    while Running.started:
        running = Running.started.pop()
        running.stop.set()
        running.thread.join(timeout=10)


@pytest.fixture
def clinic_factory(settings) -> Iterator[Callable[..., Any]]:
    """clinic_factory() -> a context manager serving the app on one fixed free port.

    Entering it again (after leaving) serves the same database on the same port: the way to
    take the server down and bring it back while a bridge keeps trying.
    """
    from app.accounts.service import create_clinician
    from app.db import make_engine, make_sessionmaker
    from app.demo import free_port, running_server

    engine = make_engine(settings.resolved_database_url)
    with make_sessionmaker(engine)() as db, db.begin():
        create_clinician(db, username="therapist", password=PASSWORD, role="clinician")
    engine.dispose()
    port = free_port(HOST)

    @contextlib.contextmanager
    def serve() -> Iterator[Clinic]:
        with (
            running_server(settings, HOST, port) as url,
            httpx.Client(base_url=url, timeout=10) as client,
        ):
            token = client.post(
                "/api/auth/token", data={"username": "therapist", "password": PASSWORD}
            )
            token.raise_for_status()
            client.headers["Authorization"] = f"Bearer {token.json()['access_token']}"
            yield Clinic(settings, port, url, client)

    serve.port = port  # type: ignore[attr-defined]
    serve.url = f"http://{HOST}:{port}"  # type: ignore[attr-defined]
    yield serve
