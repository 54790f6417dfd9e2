"""The simulated balance's RS232 port: a pty, a pyserial port, or a TCP port to listen on."""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
from typing import Protocol


class Link(Protocol):
    """Bytes in and out of the simulated balance's RS232 port."""

    def read(self, timeout: float) -> bytes: ...

    def write(self, data: bytes) -> None: ...

    def close(self) -> None: ...


class PtyLink:
    """The master side of a pty; the bridge opens the slave path as if it were the balance."""

    def __init__(self, master: int, slave: int | None = None) -> None:
        self.master = master
        self.slave = slave  # held open so the master never reads EIO while no bridge is there

    def read(self, timeout: float) -> bytes:
        ready, _, _ = select.select([self.master], [], [], timeout)
        if not ready:
            return b""
        try:
            return os.read(self.master, 1024)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(self.master, view) :]
            except BlockingIOError:
                # Nobody is reading and the pty is full: as on a real line, the bytes are lost.
                return

    def close(self) -> None:
        for fd in (self.master, self.slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)


class SerialLink:
    """A pyserial port (a device, a pty slave, a ``socket://`` or other pyserial URL)."""

    def __init__(self, port) -> None:
        self.port = port

    def read(self, timeout: float) -> bytes:
        # The port's own timeout bounds the wait; ``timeout`` is only a hint here.
        return self.port.read(self.port.in_waiting or 1)

    def write(self, data: bytes) -> None:
        self.port.write(data)

    def close(self) -> None:
        self.port.close()


class TcpListenLink:
    """A TCP port the bridge reaches as ``socket://HOST:PORT``; one connection at a time."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self.server = socket.create_server((host, port))
        self.server.setblocking(False)
        self.address = self.server.getsockname()[:2]
        self.client: socket.socket | None = None

    @property
    def url(self) -> str:
        return f"socket://{self.address[0]}:{self.address[1]}"

    def read(self, timeout: float) -> bytes:
        watched = [self.server] + ([self.client] if self.client else [])
        ready, _, _ = select.select(watched, [], [], timeout)
        if self.server in ready:
            client, _ = self.server.accept()
            client.setblocking(False)
            self._drop_client()
            self.client = client
        if self.client is not None and self.client in ready:
            try:
                data = self.client.recv(1024)
            except (BlockingIOError, InterruptedError):
                return b""
            except OSError:
                data = b""
            if not data:
                self._drop_client()
            return data
        return b""

    def write(self, data: bytes) -> None:
        if self.client is None:
            return
        try:
            self.client.sendall(data)
        except OSError:
            self._drop_client()

    def _drop_client(self) -> None:
        if self.client is not None:
            with contextlib.suppress(OSError):
                self.client.close()
            self.client = None

    def close(self) -> None:
        self._drop_client()
        self.server.close()
