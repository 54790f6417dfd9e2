"""``attune serve --workers N`` in a process of its own, and which worker holds a connection.

uvicorn's workers share one listening socket: a connection is accepted by whichever worker
gets to it first. The tests find the worker behind a connection from /proc (the server-side
socket of the connection, and the worker process that holds it), so no test hook is needed.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
from servers import HEALTH_TIMEOUT, free_ports

ATTUNE = str(Path(sys.executable).with_name("attune"))


def sse_messages(lines: Iterable[str]) -> Iterator[dict[str, str]]:
    """A Server-Sent Events stream's messages that have an id, each as its id/event/data."""
    current: dict[str, str] = {}
    for line in lines:
        if line.startswith(("id:", "event:", "data:")):
            key, _, value = line.partition(":")
            current[key] = value.strip()
        elif not line and "id" in current:
            yield current
            current = {}


@dataclass
class Served:
    """A running ``attune serve --workers N``: its URL, its supervisor and its workers."""

    url: str
    port: int
    process: subprocess.Popen
    log: Path
    count: int

    def workers(self) -> list[int]:
        """The worker processes alive now (uvicorn's supervisor restarts a dead one)."""
        pid = self.process.pid
        with contextlib.suppress(OSError):
            children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
            return [int(c) for c in children if _is_worker(int(c))]
        return []

    def worker_of(self, client_port: int) -> int | None:
        """The worker holding the server side of the connection from ``client_port``."""
        inodes = _server_sockets(self.port, client_port)
        for worker in self.workers():
            with contextlib.suppress(OSError):
                for fd in Path(f"/proc/{worker}/fd").iterdir():
                    with contextlib.suppress(OSError):
                        if os.readlink(fd) in inodes:
                            return worker
        return None

    def connections(self) -> dict[int, int]:
        """The open connections to the server: {client port: the worker holding it}."""
        found = {}
        for client_port in _client_ports(self.port):
            worker = self.worker_of(client_port)
            if worker is not None:
                found[client_port] = worker
        return found

    def worker_of_response(self, response: httpx.Response) -> int | None:
        """The worker that answered ``response`` (its connection is still open in the pool)."""
        stream = response.extensions.get("network_stream")
        sock = stream.get_extra_info("socket") if stream is not None else None
        return None if sock is None else self.worker_of(sock.getsockname()[1])


def _is_worker(pid: int) -> bool:
    """A live worker (not multiprocessing's resource tracker, nor a dead one not yet reaped)."""
    with contextlib.suppress(OSError):
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        command = Path(f"/proc/{pid}/cmdline").read_bytes()
        return state not in ("Z", "X") and b"spawn_main" in command
    return False


def _server_sockets(server_port: int, client_port: int) -> set[str]:
    """The inodes, as /proc/PID/fd links name them, of server_port's side towards client_port."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, remote, inode = fields[1], fields[2], fields[9]
        if int(local.split(":")[1], 16) == server_port and int(remote.split(":")[1], 16) == (
            client_port
        ):
            found.add(f"socket:[{inode}]")
    return found


def _client_ports(server_port: int) -> list[int]:
    """The remote ports of server_port's established connections."""
    ports = []
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, remote, state = fields[1], fields[2], fields[3]
        if state == "01" and int(local.split(":")[1], 16) == server_port:
            ports.append(int(remote.split(":")[1], 16))
    return ports


@contextlib.contextmanager
def attune_serve(
    database_url: str, tmp_path: Path, workers: int, settings: dict[str, str] | None = None
) -> Iterator[Served]:
    """``attune serve --workers N`` on a free port, until every worker has answered once."""
    port = free_ports(1)[0]
    env = {
        **os.environ,
        "ATTUNE_DATABASE_URL": database_url,
        "ATTUNE_DATA_DIR": str(tmp_path),
        "ATTUNE_COOKIE_SECURE": "false",
        **(settings or {}),
    }
    log = tmp_path / "attune-serve.log"
    with log.open("wb") as out:
        # A session of its own: the supervisor and its workers are stopped together.
        process = subprocess.Popen(
            [ATTUNE, "serve", "--workers", str(workers), "--port", str(port)],
            env=env,
            cwd=tmp_path,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    served = Served(f"http://127.0.0.1:{port}", port, process, log, workers)
    try:
        with Connections(served) as connections:
            connections.every_worker()
        yield served
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        stop_serving(served)


def stop_serving(served: Served) -> None:
    """Until the supervisor exits; killed once its workers have (it may sit waiting up to its
    60 s ping for a worker it was still starting in place of a killed one), or after 20 s."""
    deadline = time.monotonic() + 20
    workers_gone = None
    while served.process.poll() is None and time.monotonic() < deadline:
        if served.workers():
            workers_gone = None
        elif workers_gone is None:
            workers_gone = time.monotonic()
        elif time.monotonic() - workers_gone > 2:
            break
        time.sleep(0.1)
    if served.process.poll() is None:
        os.killpg(served.process.pid, signal.SIGKILL)
        served.process.wait()


class Connections:
    """A connection held by each worker, opened again when the server has closed it (uvicorn
    closes one idle for 5 s): ``to(worker)`` is a client whose next request that worker takes."""

    def __init__(self, served: Served) -> None:
        self.served = served
        self._held: dict[int, tuple[httpx.Client, int]] = {}  # worker -> (client, its port)

    def __enter__(self) -> Connections:
        return self

    def __exit__(self, *_exc: object) -> None:
        for client, _ in self._held.values():
            client.close()

    def every_worker(self) -> list[int]:
        """Once each of the served workers has answered (they all run): their pids."""
        self._until(lambda: self._missing() == set(), "every worker to answer")
        return sorted(self.served.workers())

    def to(self, worker: int) -> httpx.Client:
        self._until(lambda: worker not in self._missing(), f"worker {worker} to take a connection")
        return self._held[worker][0]

    def _missing(self) -> set[int]:
        workers = self.served.workers()
        for worker, (client, port) in list(self._held.items()):
            if self.served.worker_of(port) != worker:  # closed meanwhile
                client.close()
                del self._held[worker]
        missing = set(workers) - set(self._held)
        if len(workers) < self.served.count:
            missing.add(-1)  # one is still starting
        return missing

    def _until(self, done, what: str) -> None:
        deadline = time.monotonic() + HEALTH_TIMEOUT
        while not done():
            if time.monotonic() > deadline:
                pytest.fail(
                    f"timed out waiting for {what} (held: {sorted(self._held)}, alive: "
                    f"{self.served.workers()}):\n{self.served.log.read_text()[-5000:]}"
                )
            if self.served.process.poll() is not None:
                pytest.fail(f"attune serve stopped:\n{self.served.log.read_text()}")
            self._open_one()

    def _open_one(self) -> None:
        client = httpx.Client(
            base_url=self.served.url,
            timeout=60,
            limits=httpx.Limits(max_connections=1, max_keepalive_connections=1),
        )
        try:
            response = client.get("/api/health")
            stream = response.extensions["network_stream"]
            port = stream.get_extra_info("socket").getsockname()[1]
        except httpx.TransportError:
            client.close()
            time.sleep(0.1)
            return
        worker = self.served.worker_of(port)
        if response.status_code == 200 and worker is not None and worker not in self._held:
            self._held[worker] = (client, port)
        else:
            client.close()


class Follower(threading.Thread):
    """Follows a session's stream as a browser does: on a broken connection it reconnects
    with Last-Event-ID, until it has received seq ``until`` (set once known)."""

    def __init__(self, url: str, headers: dict[str, str]) -> None:
        super().__init__(daemon=True)
        self.url, self.headers = url, headers
        self.until: int | None = None
        self.received: list[dict] = []
        self.client_ports: list[int] = []  # each connection's, in order
        self.failures: list[str] = []
        self.stopping = threading.Event()

    def last(self) -> int:
        return int(self.received[-1]["id"]) if self.received else 0

    def done(self) -> bool:
        return self.until is not None and self.last() >= self.until

    def run(self) -> None:
        while not self.done() and not self.stopping.is_set():
            headers = {**self.headers, "Last-Event-ID": str(self.last())}
            try:
                with (
                    httpx.Client(timeout=httpx.Timeout(60, read=60)) as client,
                    client.stream("GET", self.url, headers=headers) as response,
                ):
                    if response.status_code != 200:
                        self.failures.append(f"{response.status_code}: {response.read()[:200]}")
                        time.sleep(0.5)
                        continue
                    sock = response.extensions["network_stream"].get_extra_info("socket")
                    self.client_ports.append(sock.getsockname()[1])
                    self._read(response)
            except httpx.TransportError as exc:
                self.failures.append(repr(exc))
                time.sleep(0.2)

    def _read(self, response: httpx.Response) -> None:
        for message in sse_messages(response.iter_lines()):
            self.received.append(message)
            if self.done() or self.stopping.is_set():
                return

    def entries(self) -> list[dict]:
        return [json.loads(e["data"]) for e in self.received]


def wait_for(condition, timeout: float, what: str) -> None:
    """Until ``condition()`` is true; fails saying ``what`` was awaited."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.05)
