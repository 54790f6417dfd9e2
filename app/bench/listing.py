"""`attune bench list`: GET /api/sessions at a clinic's history of N finished sessions.

Fills a fresh SQLite database (or the empty one given) with N copies of one played session
(rows and logs), then times the list's first page, a patient's page and a code search, through
the app in-process; with --export, also the study export of all N (its bytes read as they
stream, and how far the process's resident memory rose meanwhile).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

from app.arguments import CommandError, database_url, positive_int

PASSWORD = "bench-password-not-secret"


def _test_client():
    """Starlette's in-process client, without its warning about the transport it uses."""
    # Starlette 1.x asks for httpx2 in its test client; the benchmark's figures are the app's.
    warnings.filterwarnings("ignore", message="Using `httpx` with `starlette.testclient`")
    from fastapi.testclient import TestClient

    return TestClient


def _fill(app, count: int) -> dict[str, str]:
    """N finished sessions of N patients; returns the clinician's headers."""
    from sqlalchemy import insert, select

    from app.accounts.service import create_clinician, new_token, token_hash
    from app.patients.models import Patient
    from app.sessions.models import SessionEvent, TherapySession

    with app.state.sessionmaker() as db, db.begin():
        create_clinician(db, username="bench", password=PASSWORD, role="clinician")
    client = _test_client()(app)
    token = client.post("/api/auth/token", data={"username": "bench", "password": PASSWORD})
    headers = {"Authorization": f"Bearer {token.json()['access_token']}"}
    patient = client.post("/api/patients", headers=headers, json={"code": "H-0"}).json()["id"]
    client.post(
        f"/api/patients/{patient}/intake",
        headers=headers,
        json={"instrument": "epi", "scores": {"E": 16, "N": 8, "L": 2}},
    ).raise_for_status()
    body = {"patient_id": patient, "protocol": "tapus-exp1", "clock": "simulated"}
    session = client.post("/api/sessions", headers=headers, json=body).json()["id"]
    url = f"/api/sessions/{session}"
    client.post(f"{url}/start", headers=headers, json={"at": "2026-01-05T10:00:00Z"})
    client.post(f"{url}/clock", headers=headers, json={"now": "2026-01-05T10:15:00Z"})
    with app.state.sessionmaker() as db, db.begin():
        row = db.get(TherapySession, session)
        columns = {c.key: getattr(row, c.key) for c in TherapySession.__table__.columns}
        log = [
            {c.key: getattr(e, c.key) for c in SessionEvent.__table__.columns if c.key != "id"}
            for e in db.scalars(select(SessionEvent).where(SessionEvent.session_id == session))
        ]
        owner = db.get(Patient, patient)
        for start in range(1, count, 1000):
            chunk = range(start, min(count, start + 1000))
            patients = db.execute(
                insert(Patient).returning(Patient.id),
                [{"code": f"H-{n}", "clinician_id": owner.clinician_id} for n in chunk],
            ).scalars()
            rows = [
                {
                    **{k: v for k, v in columns.items() if k != "id"},
                    "patient_id": p,
                    "scale_token_hash": token_hash(new_token()),
                    "robot_token_hash": token_hash(new_token()),
                }
                for p in patients
            ]
            ids = db.execute(insert(TherapySession).returning(TherapySession.id), rows).scalars()
            db.execute(insert(SessionEvent), [{**e, "session_id": i} for i in ids for e in log])
    client.close()
    return headers


def _time(client, path: str, params: dict, repeat: int) -> tuple[float, float]:
    """Median wall and CPU milliseconds of a request (CPU: this process's, client included)."""
    wall, cpu = [], []
    for _ in range(repeat):
        began, began_cpu = time.perf_counter(), time.process_time()
        response = client.get(path, params=params)
        wall.append(time.perf_counter() - began)
        cpu.append(time.process_time() - began_cpu)
        response.raise_for_status()
    return statistics.median(wall) * 1000, statistics.median(cpu) * 1000


def _rss() -> int:
    """This process's resident memory, bytes (Linux)."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _export(client) -> tuple[float, int, float]:
    """GET /api/studies/export read as it streams: seconds, bytes, and how far the resident
    memory rose above where it was before (MiB, sampled every 20 ms)."""
    before, peak, done = _rss(), [0], threading.Event()

    def sample() -> None:
        while not done.wait(0.02):
            peak[0] = max(peak[0], _rss())

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    began, size = time.perf_counter(), 0
    try:
        with client.stream("GET", "/api/studies/export") as response:
            response.raise_for_status()
            for chunk in response.iter_bytes():
                size += len(chunk)
    finally:
        done.set()
        sampler.join()
    return time.perf_counter() - began, size, max(0, peak[0] - before) / 2**20


def _check_empty(database_url: str) -> None:
    """Refuse a database that cannot be opened or already holds tables (it is dropped after)."""
    from sqlalchemy import create_engine, inspect
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import OperationalError

    shown = make_url(database_url).render_as_string(hide_password=True)
    engine = create_engine(database_url)
    try:
        tables = inspect(engine).get_table_names()
    except OperationalError as exc:
        raise CommandError(f"cannot open the database {shown}: {exc.orig}".strip()) from None
    finally:
        engine.dispose()
    if tables:
        raise CommandError(
            f"{shown} is not empty ({len(tables)} tables): bench list fills a database with "
            "sessions and drops them after, so give it an empty one"
        )


@contextlib.contextmanager
def _history_database(database_url: str | None) -> Iterator[str]:
    """A database to fill: a new SQLite file, or the empty one given, emptied again after."""
    if database_url is None:
        with tempfile.TemporaryDirectory(prefix="attune-bench-") as tmp:
            yield f"sqlite:///{Path(tmp) / 'bench.db'}"
        return
    from sqlalchemy import MetaData, create_engine

    try:
        yield database_url
    finally:
        engine = create_engine(database_url)
        emptied = MetaData()
        emptied.reflect(engine)
        emptied.drop_all(engine)
        engine.dispose()


def run(args: argparse.Namespace) -> int:
    from app.db import refresh_statistics
    from app.main import create_app
    from app.migrate import upgrade
    from app.settings import Settings

    if args.database_url is not None:
        _check_empty(args.database_url)
    where = "SQLite" if args.database_url is None else "the database given"
    print(f"attune bench list: GET /api/sessions, median of {args.repeat}, in-process, {where}")
    for count in args.sessions:
        with (
            _history_database(args.database_url) as url,
            tempfile.TemporaryDirectory(prefix="attune-bench-") as tmp,
        ):
            upgrade(url)
            app = create_app(Settings(_env_file=None, database_url=url, data_dir=Path(tmp)))
            headers = _fill(app, count)
            # As the server does hourly on SQLite (app/main.py), and autovacuum on PostgreSQL.
            refresh_statistics(app.state.engine)
            if app.state.engine.dialect.name == "postgresql":
                autocommit = app.state.engine.execution_options(isolation_level="AUTOCOMMIT")
                with autocommit.connect() as connection:  # VACUUM runs outside a transaction
                    connection.exec_driver_sql("VACUUM ANALYZE")
            with _test_client()(app, headers=headers) as client:
                first = client.get("/api/sessions").json()
                patient = first["items"][-1]["patient_id"]
                figures = {
                    "first page of 50": _time(client, "/api/sessions", {}, args.repeat),
                    "one patient's": _time(
                        client, "/api/sessions", {"patient_id": patient}, args.repeat
                    ),
                    "code search": _time(client, "/api/sessions", {"q": "H-12"}, args.repeat),
                    "a page of 500": _time(client, "/api/sessions", {"limit": 500}, args.repeat),
                }
                exported = _export(client) if args.export else None
            app.state.engine.dispose()
            shown = ", ".join(
                f"{name} {wall:.1f} ms ({cpu:.1f} ms CPU)" for name, (wall, cpu) in figures.items()
            )
            print(f"{first['total']:>6} sessions: {shown}")
            if exported is not None:
                seconds, size, peak = exported
                print(
                    f"{'':>15} study export: {size / 2**20:.1f} MiB zip in {seconds:.1f} s, "
                    f"resident memory rose {peak:.1f} MiB while it streamed"
                )
    return 0


def add_commands(benches: argparse._SubParsersAction) -> None:
    """`attune bench list`."""
    listing = benches.add_parser(
        "list", help="GET /api/sessions at N sessions of history (in-process)"
    )
    listing.add_argument(
        "--sessions", type=positive_int, nargs="+", default=[1000, 10000], help="history sizes"
    )
    listing.add_argument("--repeat", type=positive_int, default=20, help="requests per figure")
    listing.add_argument(
        "--export",
        action="store_true",
        help="also stream GET /api/studies/export of all N and report its peak memory",
    )
    listing.add_argument(
        "--database-url",
        type=database_url,
        help="an empty database to fill (PostgreSQL, say), emptied again after "
        "(default a new SQLite)",
    )
    listing.set_defaults(run=run)
