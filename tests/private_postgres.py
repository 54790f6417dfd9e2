"""A PostgreSQL server of the test's own (initdb into a temporary folder, a free port), which
the test may stop and start: the machine's shared server is never touched."""

from __future__ import annotations

import contextlib
import os
import pwd
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from servers import free_ports

TIMEOUT = 120  # seconds pg_ctl waits for a start or a stop on a loaded machine


def binaries() -> Path | None:
    """The newest PostgreSQL server binaries installed (Debian's layout), if any."""
    found = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"), key=lambda p: int(p.parts[-3]))
    return found[-1].parent if found else None


@dataclass
class PrivatePostgres:
    """One running PostgreSQL cluster; ``stop()`` and ``start()`` it, as an outage would."""

    bin: Path
    data: Path
    port: int
    as_user: list[str]

    @property
    def url(self) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/postgres"

    def _pg_ctl(self, *args: str) -> None:
        command = [*self.as_user, str(self.bin / "pg_ctl"), "-D", str(self.data), "-w"]
        command += ["-t", str(TIMEOUT), *args]
        done = subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT + 30)
        if done.returncode != 0:
            log = (self.data / "server.log").read_text(errors="replace")[-3000:]
            pytest.fail(f"pg_ctl {args[-1]} failed: {done.stdout}{done.stderr}\n{log}")

    def start(self) -> None:
        options = f"-p {self.port} -k {self.data} -c listen_addresses=127.0.0.1 -c fsync=off"
        self._pg_ctl("-l", str(self.data / "server.log"), "-o", options, "start")

    def stop(self) -> None:
        """Stop at once (``fast``: open connections are cut, as when the server goes away)."""
        self._pg_ctl("-m", "fast", "stop")


@contextlib.contextmanager
def private_postgres() -> Iterator[PrivatePostgres]:
    """A fresh cluster (trust authentication, user ``postgres``), removed afterwards."""
    bin = binaries()
    if bin is None:
        pytest.skip("no PostgreSQL server binaries in /usr/lib/postgresql/*/bin (initdb, pg_ctl)")
    as_user: list[str] = []
    folder = Path(tempfile.mkdtemp(prefix="attune-pg-"))
    if os.geteuid() == 0:
        # initdb refuses to run as root: the cluster belongs to the postgres account.
        try:
            account = pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root and there is no postgres account to own the cluster")
        os.chown(folder, account.pw_uid, account.pw_gid)
        as_user = ["runuser", "-u", "postgres", "--"]
    data = folder / "data"
    try:
        init = [*as_user, str(bin / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres"]
        done = subprocess.run(
            [*init, "-E", "UTF8", "--no-sync"], capture_output=True, text=True, timeout=TIMEOUT
        )
        assert done.returncode == 0, done.stdout + done.stderr
        server = PrivatePostgres(bin, data, free_ports(1)[0], as_user)
        server.start()
        try:
            yield server
        finally:
            with contextlib.suppress(BaseException):
                server._pg_ctl("-m", "immediate", "stop")
    finally:
        shutil.rmtree(folder, ignore_errors=True)
