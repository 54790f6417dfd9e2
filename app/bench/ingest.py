"""`attune bench ingest`: live sessions posting exercises through the bridge's own poster,
a dashboard stream per session, against Attune and a bare FastAPI endpoint in the same run.

Prints throughput, POST latency (p50/p95/p99), errors, event-to-stream latency and the
server's CPU per request beside the bare endpoint's, and checks that the server's totals
equal what it accepted. --find-limit raises the rate until errors or p99 break.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from app.arguments import (
    CommandError,
    database_url,
    output_file,
    positive_float,
    positive_int,
    server_url,
)

# asyncio, subprocess, sockets, thread pools, httpx, the bridge's poster and the serving
# settings are imported where a run needs them: `attune --help` and every other command
# would otherwise load them (asyncio alone, with ssl and subprocess: some 60 ms).
if TYPE_CHECKING:
    import subprocess

    import httpx

PASSWORD = "bench-password-not-secret"
USERNAME = "bench"
P99_LIMIT_MS = 100.0
ERROR_LIMIT = 0.01
WORKERS = 1  # of the server it starts


# --- servers -------------------------------------------------------------------------------


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _cpu_seconds(pid: int) -> float:
    """User + system CPU of a process and its children (uvicorn's workers), from /proc."""
    total = 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except (OSError, IndexError, ValueError):
        return total
    return total + sum(_cpu_seconds(int(child)) for child in children)


@dataclass
class Server:
    url: str
    process: subprocess.Popen | None = None

    def cpu(self) -> float | None:
        return None if self.process is None else _cpu_seconds(self.process.pid)


def _listen() -> tuple[str, ...]:
    """The same worker ping as `attune serve` (under load, uvicorn's 5 s default lost workers)."""
    from app.operations.serving import WORKER_PING_SECONDS

    return (
        "--host",
        "127.0.0.1",
        "--log-level",
        "warning",
        "--timeout-worker-healthcheck",
        str(WORKER_PING_SECONDS),
    )


@contextlib.contextmanager
def _uvicorn(target: list[str], env: dict[str, str], cwd: Path, log: Path) -> Iterator[Server]:
    import subprocess

    import httpx

    port = _free_port()
    with log.open("wb") as out:
        process = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", *target, *_listen(), "--port", str(port)],
            env={**os.environ, **env},
            cwd=cwd,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    server = Server(f"http://127.0.0.1:{port}", process)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if process.poll() is not None:
                raise RuntimeError(f"the server stopped: {log.read_text()[-2000:]}")
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(f"{server.url}/api/health", timeout=2).status_code == 200:
                    break
            time.sleep(0.1)
        else:
            raise RuntimeError(f"the server did not answer: {log.read_text()[-2000:]}")
        yield server
    finally:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextlib.contextmanager
def attune_server(database_url: str | None, workers: int, folder: Path) -> Iterator[Server]:
    """A migrated database with the bench's clinician, and Attune serving it."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import OperationalError

    from app.accounts.service import create_clinician
    from app.db import make_engine, make_sessionmaker
    from app.migrate import upgrade

    url = database_url or f"sqlite:///{folder / 'bench.db'}"
    try:
        upgrade(url)
    except OperationalError as exc:
        shown = make_url(url).render_as_string(hide_password=True)
        raise CommandError(f"cannot open the database {shown}: {exc.orig}".strip()) from None
    engine = make_engine(url)
    with make_sessionmaker(engine)() as db, db.begin():
        from sqlalchemy import select

        from app.accounts.models import Clinician

        if db.scalar(select(Clinician).where(Clinician.username == USERNAME)) is None:
            create_clinician(db, username=USERNAME, password=PASSWORD, role="clinician")
    engine.dispose()
    env = {"ATTUNE_DATABASE_URL": url, "ATTUNE_DATA_DIR": str(folder)}
    target = ["app.main:app_from_environment", "--factory", "--workers", str(workers)]
    with _uvicorn(target, env, folder, folder / "attune.log") as server:
        yield server


@contextlib.contextmanager
def bare_server(folder: Path) -> Iterator[Server]:
    with _uvicorn(
        ["app.bench.bare:bare_app", "--factory"], {}, folder, folder / "bare.log"
    ) as server:
        yield server


# --- sessions ------------------------------------------------------------------------------


@dataclass
class Live:
    session_id: int
    scale_token: str
    started: float = 0.0  # wall-clock time its start was answered (its windows end from it)


def live_sessions(url: str, headers: dict[str, str], count: int) -> list[Live]:
    """``count`` started live sessions, each of a new patient of its own."""
    import httpx

    stamp = datetime.now(UTC).strftime("%H%M%S%f")
    sessions = []
    with httpx.Client(base_url=url, headers=headers, timeout=30) as client:
        for n in range(count):
            patient = client.post("/api/patients", json={"code": f"B{stamp}-{n}"})
            patient.raise_for_status()
            patient_id = patient.json()["id"]
            client.post(
                f"/api/patients/{patient_id}/intake",
                json={"instrument": "epi", "scores": {"E": 16, "N": 8, "L": 2}},
            ).raise_for_status()
            created = client.post(
                "/api/sessions",
                json={
                    "patient_id": patient_id,
                    "protocol": "tapus-exp1",
                    "clock": "live",
                    "settings": {"session_minutes": 60},
                },
            )
            created.raise_for_status()
            session_id = created.json()["id"]
            client.post(f"/api/sessions/{session_id}/start").raise_for_status()
            sessions.append(Live(session_id, created.json()["scale_token"], time.time()))
    return sessions


def sign_in(url: str, username: str, password: str) -> dict[str, str]:
    import httpx

    try:
        response = httpx.post(
            f"{url}/api/auth/token", data={"username": username, "password": password}, timeout=30
        )
    except httpx.TransportError as exc:
        raise CommandError(f"cannot reach {url}: {exc}") from None
    if response.status_code in (401, 403, 422):
        raise CommandError(f"{url} refused the sign-in as {username!r}: {response.text[:200]}")
    response.raise_for_status()
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


# --- load ----------------------------------------------------------------------------------


@dataclass
class Phase:
    """What one run at one rate measured."""

    target: str
    sessions: int
    rate: float
    seconds: float
    latencies: list[float] = field(default_factory=list)  # seconds, answered posts
    # (wall-clock send time, seconds taken or None if unanswered, session id), each post
    trace: list[tuple[float, float | None, int]] = field(default_factory=list)
    sent: int = 0
    accepted: int = 0
    errors: dict[str, int] = field(default_factory=dict)
    cpu_seconds: float | None = None
    wall_seconds: float = 0.0
    stream_latencies: list[float] = field(default_factory=list)
    server_total: int | None = None
    delivered_late: int = 0  # unanswered at first, answered when sent again

    @property
    def error_count(self) -> int:
        return sum(self.errors.values())

    def percentile(self, values: list[float], q: float) -> float | None:
        if not values:
            return None
        ordered = sorted(values)
        return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))] * 1000

    def summary(self) -> dict:
        answered = len(self.latencies)
        return {
            "target": self.target,
            "sessions": self.sessions,
            "rate_per_session": self.rate,
            "sent": self.sent,
            "accepted": self.accepted,
            "errors": self.error_count,
            "error_kinds": self.errors,
            "throughput_per_s": round(answered / self.wall_seconds, 1) if self.wall_seconds else 0,
            "p50_ms": self.percentile(self.latencies, 50),
            "p95_ms": self.percentile(self.latencies, 95),
            "p99_ms": self.percentile(self.latencies, 99),
            "cpu_ms_per_request": (
                round(self.cpu_seconds / answered * 1000, 2)
                if self.cpu_seconds is not None and answered
                else None
            ),
            "stream_p50_ms": self.percentile(self.stream_latencies, 50),
            "stream_p99_ms": self.percentile(self.stream_latencies, 99),
            "stream_events": len(self.stream_latencies),
            "server_total": self.server_total,
            "delivered_late": self.delivered_late,
        }


class Streams:
    """One dashboard stream per session, in a thread's event loop; times each exercise."""

    def __init__(self, url: str, headers: dict[str, str], sessions: list[Live]) -> None:
        self.url, self.headers, self.sessions = url, headers, sessions
        self.sent_at: dict[tuple[int, str], float] = {}
        self.latencies: list[float] = []
        import asyncio

        self.connected = threading.Event()
        self._open = 0
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)

    async def _follow(self, client: httpx.AsyncClient, session_id: int) -> None:
        async with client.stream("GET", f"/api/sessions/{session_id}/stream") as response:
            self._open += 1
            if self._open == len(self.sessions):
                self.connected.set()
            async for line in response.aiter_lines():
                if not line.startswith("data:"):
                    continue
                entry = json.loads(line[5:])
                if entry["type"] != "exercise_counted":
                    continue
                sent = self.sent_at.pop((session_id, entry["data"]["occurred_at"]), None)
                if sent is not None:
                    self.latencies.append(time.perf_counter() - sent)

    async def _all(self) -> None:
        import asyncio

        import httpx

        limits = httpx.Limits(max_connections=None, max_keepalive_connections=None)
        timeout = httpx.Timeout(30, read=None)
        async with httpx.AsyncClient(
            base_url=self.url, headers=self.headers, limits=limits, timeout=timeout
        ) as client:
            await asyncio.gather(
                *(self._follow(client, s.session_id) for s in self.sessions),
                return_exceptions=True,
            )

    def __enter__(self) -> Streams:
        import asyncio

        self._thread.start()
        self._task = asyncio.run_coroutine_threadsafe(self._all(), self._loop)
        self.connected.wait(timeout=60)
        return self

    def __exit__(self, *_exc: object) -> None:
        self._task.cancel()
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=10)


def drive(
    server: Server,
    sessions: list[Live],
    rate: float,
    seconds: float,
    target: str,
    streams: Streams | None = None,
) -> Phase:
    """Every session posts ``rate`` single-exercise events a second for ``seconds``."""
    from concurrent.futures import ThreadPoolExecutor

    from app.devices.common.poster import Answered
    from app.devices.scale.poster import ExercisePoster

    phase = Phase(target, len(sessions), rate, seconds)
    posters = [ExercisePoster(server.url, s.session_id, s.scale_token) for s in sessions]
    lock = threading.Lock()
    unanswered: list[tuple[int, dict]] = []
    interval = 1.0 / rate
    start = time.perf_counter() + 0.2
    jobs = sorted(
        (start + k * interval + n * interval / len(sessions), n)
        for k in range(max(1, round(seconds * rate)))
        for n in range(len(sessions))
    )

    def post(due: float, n: int) -> None:
        delay = due - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        occurred = datetime.now(UTC).isoformat()
        key = f"{target}-{sessions[n].session_id}-{time.time_ns()}"
        sent, sent_wall = time.perf_counter(), time.time()
        if streams is not None:
            streams.sent_at[(sessions[n].session_id, occurred)] = sent
        event = {"id": key, "occurred_at": occurred, "count": 1}
        outcome = posters[n].post([event])
        took = time.perf_counter() - sent
        with lock:
            phase.sent += 1
            answered = isinstance(outcome, Answered)
            phase.trace.append((sent_wall, took if answered else None, sessions[n].session_id))
            if answered:
                phase.latencies.append(took)
                phase.accepted += sum(1 for _, status, _ in outcome.results if status == "accepted")
            else:
                kind = type(outcome).__name__
                phase.errors[kind] = phase.errors.get(kind, 0) + 1
                unanswered.append((n, event))
                if streams is not None:  # timed from the send that is answered
                    streams.sent_at.pop((sessions[n].session_id, occurred), None)

    # A full collection of this process stops its posting and streaming threads: what it held
    # (its modules, the client's, the records so far) made some 0.1-0.9 s a pass, counted by
    # every post and stream entry in flight as the server's latency. Frozen, a pass scans
    # only what the phase makes.
    gc.collect()
    gc.freeze()
    cpu_before = server.cpu()
    began = time.perf_counter()
    workers = min(256, max(8, int(len(sessions) * rate * 0.5)))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for due, n in jobs:
            # Jobs are handed to the pool shortly before they are due, in time order.
            while due - time.perf_counter() > 0.5:
                time.sleep(0.05)
            pool.submit(post, due, n)
    phase.wall_seconds = time.perf_counter() - began
    if cpu_before is not None:
        phase.cpu_seconds = (server.cpu() or 0.0) - cpu_before
    # As a bridge does: what got no answer is sent again, the same event (the same id).
    for n, event in unanswered:
        for _attempt in range(20):
            if streams is not None:
                streams.sent_at[(sessions[n].session_id, event["occurred_at"])] = (
                    time.perf_counter()
                )
            outcome = posters[n].post([event])
            if isinstance(outcome, Answered):
                phase.delivered_late += 1
                break
            time.sleep(0.5)
    for poster in posters:
        poster.close()
    if streams is not None:
        time.sleep(1.0)  # the last events' way to the streams
        phase.stream_latencies = list(streams.latencies)
        streams.latencies.clear()
    return phase


def stop_sessions(url: str, headers: dict[str, str], sessions: list[Live]) -> None:
    """Stop the live sessions the bench started: left running in a database that outlives
    the run (``--database-url``, ``--server``), their windows go on closing, a cost to every
    later run on it."""
    import httpx

    with httpx.Client(base_url=url, headers=headers, timeout=30) as client:
        for session in sessions:
            answer = client.post(f"/api/sessions/{session.session_id}/stop")
            if answer.status_code != 409:  # 409: it has ended by itself (its hour is up)
                answer.raise_for_status()


def server_total(url: str, headers: dict[str, str], sessions: list[Live]) -> int:
    import httpx

    ids = {s.session_id for s in sessions}
    total, cursor = 0, None
    with httpx.Client(base_url=url, headers=headers, timeout=30) as client:
        while True:
            params = {"limit": 500, "status": ["running", "paused", "finished"]}
            if cursor:
                params["cursor"] = cursor
            page = client.get("/api/sessions", params=params).json()
            total += sum(i["exercise_total"] for i in page["items"] if i["id"] in ids)
            cursor = page["next_cursor"]
            if cursor is None:
                return total


def write_trace(path: Path, sessions: list[Live], phases: list[Phase]) -> None:
    """Every post's send time and latency, and when each session started: whether the slow
    posts bunch where the sessions' windows end (each ``window_seconds`` from its start)."""
    started = {s.session_id: s.started for s in sessions}
    with path.open("w") as out:
        json.dump(
            {
                "started": started,
                "posts": [
                    {
                        "rate": p.rate,
                        "sent": sent,
                        "ms": None if took is None else took * 1000,
                        "session": session,
                    }
                    for p in phases
                    for sent, took, session in p.trace
                ],
            },
            out,
        )


# --- the command ---------------------------------------------------------------------------


def _row(summary: dict) -> str:
    def ms(value: float | None) -> str:
        return "-" if value is None else f"{value:.1f}"

    return (
        f"{summary['target']:<7} {summary['sessions']:>4} x {summary['rate_per_session']:g}/s"
        f"  {summary['throughput_per_s']:>7.1f} req/s  p50 {ms(summary['p50_ms']):>7}"
        f"  p95 {ms(summary['p95_ms']):>7}  p99 {ms(summary['p99_ms']):>7} ms"
        f"  errors {summary['errors']:>4}  CPU {ms(summary['cpu_ms_per_request']):>6} ms/req"
        f"  stream p50 {ms(summary['stream_p50_ms']):>6} p99 {ms(summary['stream_p99_ms']):>6} ms"
    )


def _broken(phase: Phase) -> bool:
    summary = phase.summary()
    p99 = summary["p99_ms"]
    return phase.error_count > ERROR_LIMIT * max(1, phase.sent) or p99 is None or p99 > P99_LIMIT_MS


def run(args: argparse.Namespace) -> int:
    if args.server and (args.database_url or args.workers != WORKERS):
        raise CommandError(
            "--database-url and --workers are for the server it starts, not --server"
        )
    if args.server and not args.username:
        raise CommandError(
            "--server: give the account to sign in as with --username or $ATTUNE_USERNAME"
        )
    with tempfile.TemporaryDirectory(prefix="attune-bench-") as tmp:
        folder = Path(tmp)
        with contextlib.ExitStack() as stack:
            if args.server:
                password = os.environ.get("ATTUNE_PASSWORD")
                if not password:
                    print("attune: error: give the password in ATTUNE_PASSWORD", file=sys.stderr)
                    return 2
                attune, username = Server(args.server.rstrip("/")), args.username
            else:
                attune = stack.enter_context(attune_server(args.database_url, args.workers, folder))
                username, password = USERNAME, PASSWORD
            bare = stack.enter_context(bare_server(folder))
            headers = sign_in(attune.url, username, password)
            sessions = live_sessions(attune.url, headers, args.sessions)
            streams = stack.enter_context(Streams(attune.url, headers, sessions))
            rate, phases = args.rate, []
            while True:
                phase = drive(attune, sessions, rate, args.seconds, "attune", streams)
                baseline = drive(bare, sessions, rate, args.seconds, "bare")
                phases.append((phase, baseline))
                if not args.find_limit or _broken(phase) or rate >= 64 * args.rate:
                    break
                rate *= 2
            total = server_total(attune.url, headers, sessions)
            stop_sessions(attune.url, headers, sessions)
        sent = sum(p.sent for p, _ in phases)
        delivered = sum(p.accepted + p.delivered_late for p, _ in phases)
        last = phases[-1][0]
        last.server_total = total
        results = [[p.summary(), b.summary()] for p, b in phases]
        if args.trace:
            write_trace(Path(args.trace), sessions, [p for p, _ in phases])
        if args.json:
            print(json.dumps({"phases": results, "server_total": total, "sent": sent}))
        else:
            where = args.server or args.database_url or "SQLite"
            print(
                f"attune bench ingest: {args.sessions} live sessions on {where}, "
                f"{args.workers} worker(s), {args.seconds:g} s a rate"
            )
            for attune_summary, bare_summary in results:
                print(_row(attune_summary))
                print(_row(bare_summary))
                cpu, bare_cpu = (
                    attune_summary["cpu_ms_per_request"],
                    bare_summary["cpu_ms_per_request"],
                )
                if cpu and bare_cpu:
                    print(f"        CPU per request: {cpu / bare_cpu:.2f} x the bare endpoint")
            print(
                f"server totals {total} = exercises sent {sent} (those unanswered sent again, "
                f"as a bridge does: {delivered} answered): " + ("yes" if total == sent else "NO")
            )
            if args.find_limit:
                good = [p for p, _ in phases if not _broken(p)]
                if good:
                    best = good[-1]
                    print(
                        f"limit: {best.sessions * best.rate:g} events/s "
                        f"({best.sessions} sessions x {best.rate:g}/s) with p99 under "
                        f"{P99_LIMIT_MS:g} ms and under {ERROR_LIMIT:.0%} errors"
                    )
                else:
                    print(f"limit: below {args.sessions * args.rate:g} events/s")
    return 0 if total == sent else 1


def add_commands(benches: argparse._SubParsersAction) -> None:
    """`attune bench ingest`."""
    ingest = benches.add_parser(
        "ingest",
        help="live sessions posting through the bridge's poster, with their streams, "
        "beside a bare FastAPI endpoint",
    )
    ingest.add_argument("--sessions", type=positive_int, default=20, help="live sessions")
    ingest.add_argument(
        "--rate", type=positive_float, default=1.0, help="events a second per session"
    )
    ingest.add_argument("--seconds", type=positive_float, default=10.0, help="per rate")
    ingest.add_argument(
        "--database-url",
        type=database_url,
        help="the database of the server it starts (default a new SQLite)",
    )
    ingest.add_argument("--workers", type=positive_int, default=WORKERS, help="uvicorn workers")
    ingest.add_argument(
        "--server", type=server_url, help="target this running server instead of starting one"
    )
    ingest.add_argument(
        "--username", default=os.environ.get("ATTUNE_USERNAME"), help="with --server"
    )
    ingest.add_argument(
        "--find-limit", action="store_true", help="double the rate until errors or p99 break"
    )
    ingest.add_argument("--json", action="store_true", help="print JSON")
    ingest.add_argument(
        "--trace", type=output_file, help="write every post's send time and latency (JSON) here"
    )
    ingest.set_defaults(run=run)
