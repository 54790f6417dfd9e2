"""A device's spool: its events kept on disk until the server has answered for each.

A JSON-lines file, appended to (and fsynced) as things happen; it is rewritten only when it
is opened and closed, atomically (a temporary file renamed over it), keeping what is pending
and what is held. For the scale (app/devices/scale/spool.py):

    {"type": "spool", "version": 1, "bridge_id": "scale-1f2e3d4c", "session_id": 7, ...}
    {"type": "event", "seq": 1, "clock": "server", "event": {"id": "scale-1f2e3d4c-1",
                                  "occurred_at": "...", "count": 1, "weight_grams": 6.21}}
    {"type": "restamp", "id": "scale-1f2e3d4c-1", "occurred_at": "..."}
    {"type": "held", "id": "scale-1f2e3d4c-1", "reason": "HTTP 422: ...", "at": "..."}
    {"type": "done", "id": "scale-1f2e3d4c-1", "status": "accepted", "reason": null, "at": ...}
    {"type": "state", "next_seq": 2, "baseline_grams": 6.21, "pencil_grams": 6.2}

An event is stamped in the server's time (``clock`` "server"), or with the device's own
clock (``clock`` "local") while the server's time is not yet known; a local one is restamped
in server time before it is first posted. An event is pending until the server answers. One
it would not count (rejected, or refused with 409/422) is never deleted: it is ``held``, no
longer posted, until a clinician accepts or discards it on the server. It leaves the spool
when a ``done`` line names it (accepted, duplicate, discarded). Keys ``<bridge_id>-<seq>``
are never reused: the bridge id (``<device>-<8 hex digits>``) is made once per spool and
``next_seq`` survives the rewrite, so a restarted device resends what is pending under the
same keys and the server answers ``duplicate`` for those it already has. What else a device
must remember across a restart goes in the ``state`` line (``_notes``).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import secrets
import threading
from collections.abc import Callable, Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

VERSION = 1
# "rejected" and "dropped" settled events in spools written before events were held.
SETTLED = ("accepted", "duplicate", "discarded", "rejected", "dropped")
CLOCKS = ("server", "local")


class SpoolError(Exception):
    """A spool that cannot be used for this device: another session's, or not a spool at all."""


def _now() -> datetime:
    return datetime.now(UTC)


def _seq(key: str) -> int:
    return int(key.rsplit("-", 1)[1])


class EventSpool:
    """The pending events of one session's device, in the order they happened."""

    device = "device"
    """Names the spool (an Attune scale spool) and starts its bridge id ("scale-1f2e3d4c")."""

    def __init__(
        self, path: str | os.PathLike[str], *, session_id: int, now: Callable[[], datetime] = _now
    ) -> None:
        self.path = Path(path)
        self.session_id = session_id
        self._now = now
        self._lock = threading.Lock()
        self._pending: dict[str, dict[str, Any]] = {}
        self._held: dict[str, dict[str, Any]] = {}
        self._reasons: dict[str, str] = {}
        # Which clock stamped each event; None: a spool written before stamps were marked.
        self._clocks: dict[str, str | None] = {}
        self.next_seq = 1
        self.bridge_id = ""
        self.created_at = now().isoformat()
        if self.path.is_dir():
            raise SpoolError(f"{self.path} is a folder: give the spool a file's name")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # Two bridges on one spool would reuse keys: the second is refused while one runs.
            self._lockfile = self.path.with_name(f".{self.path.name}.lock").open("a")
        except OSError as exc:
            raise SpoolError(f"cannot use {self.path} as a spool: {exc.strerror}") from None
        try:
            fcntl.flock(self._lockfile, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lockfile.close()
            raise SpoolError(f"{self.path} is in use by another {self.device} bridge") from None
        try:
            self._open()
        except OSError as exc:
            self._lockfile.close()
            raise SpoolError(f"cannot use {self.path} as a spool: {exc.strerror}") from None
        except BaseException:
            self._lockfile.close()
            raise

    def _open(self) -> None:
        self.resumed = self.path.exists() and self.path.stat().st_size > 0
        if self.resumed:
            self._load()
        else:
            self.bridge_id = f"{self.device}-{secrets.token_hex(4)}"
        self._rewrite()
        self._file = self.path.open("a", encoding="utf-8")

    def _load(self) -> None:
        lines = self.path.read_text(encoding="utf-8").splitlines()
        header = None
        for number, line in enumerate(lines, start=1):
            try:
                record = json.loads(line)
                kind = record["type"]
            except (ValueError, KeyError, TypeError):
                # A torn last line (the bridge died while writing) or a damaged one: skip it.
                log = logging.getLogger(f"attune.{self.device}.spool")
                log.warning("spool %s line %d is not a spool record; skipped", self.path, number)
                continue
            if header is None:
                if kind != "spool" or record.get("version") != VERSION:
                    raise SpoolError(
                        f"{self.path} is not an Attune {self.device} spool (version {VERSION})"
                    )
                header = record
                continue
            if kind == "event":
                event = record["event"]
                self._pending[event["id"]] = event
                self._clocks[event["id"]] = record.get("clock")
                if record.get("held"):
                    self._hold(event["id"], record["held"])
                self.next_seq = max(self.next_seq, int(record["seq"]) + 1)
                self._spooled(event)
            elif kind == "restamp" and record["id"] in self._pending:
                self._pending[record["id"]]["occurred_at"] = record["occurred_at"]
                self._clocks[record["id"]] = "server"
            elif kind == "held" and record["id"] in self._pending:
                self._hold(record["id"], record["reason"])
            elif kind == "done":
                self._forget(record["id"])
            elif kind == "state":
                self.next_seq = max(self.next_seq, int(record.get("next_seq", 1)))
                self._noted(record)
        if header is None:
            raise SpoolError(f"{self.path} has no spool header")
        if header.get("session_id") != self.session_id:
            raise SpoolError(
                f"{self.path} holds session {header.get('session_id')}'s events, not session "
                f"{self.session_id}'s: give this session another --spool file"
            )
        self.bridge_id = str(header["bridge_id"])
        self.created_at = header.get("created_at", self.created_at)

    def _notes(self) -> dict[str, Any]:
        """What the device remembers besides its events, written on each state line."""
        return {}

    def _noted(self, state: dict[str, Any]) -> None:
        """Take back what ``_notes`` wrote, from a state line of the file being loaded."""

    def _spooled(self, event: dict[str, Any]) -> None:
        """An event was added (or loaded): a device may learn from it (the scale's baseline)."""

    def _state(self) -> dict[str, Any]:
        return {"type": "state", "next_seq": self.next_seq, **self._notes()}

    def _rewrite(self) -> None:
        header = {
            "type": "spool",
            "version": VERSION,
            "bridge_id": self.bridge_id,
            "session_id": self.session_id,
            "created_at": self.created_at,
        }
        records = [header, self._state()]
        kept = {**self._held, **self._pending}
        records += [
            {
                "type": "event",
                "seq": _seq(key),
                "event": event,
                "clock": self._clocks.get(key),
                **({"held": self._reasons[key]} if key in self._held else {}),
            }
            for key, event in sorted(kept.items(), key=lambda item: _seq(item[0]))
        ]
        temporary = self.path.with_name(f".{self.path.name}.tmp")
        with temporary.open("w", encoding="utf-8") as out:
            out.writelines(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, self.path)
        with contextlib.suppress(OSError):
            directory = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(directory)
            finally:
                os.close(directory)

    def _append(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def _hold(self, key: str, reason: str) -> None:
        self._held[key] = self._pending.pop(key)
        self._reasons[key] = reason

    def _forget(self, key: str) -> None:
        self._pending.pop(key, None)
        self._held.pop(key, None)
        self._reasons.pop(key, None)
        self._clocks.pop(key, None)

    def add(self, *, occurred_at: datetime, clock: str = "server", **fields: Any) -> dict:
        """Spool an event under a new key; returns the event as it will be posted.

        ``clock`` "local": stamped by the device's own clock, to be restamped before posting.
        """
        if clock not in CLOCKS:
            raise ValueError(f"clock is one of {CLOCKS}, not {clock!r}")
        with self._lock:
            seq = self.next_seq
            event = {"id": f"{self.bridge_id}-{seq}", "occurred_at": occurred_at.isoformat()}
            event.update(fields)
            self._append({"type": "event", "seq": seq, "clock": clock, "event": event})
            self.next_seq = seq + 1
            self._pending[event["id"]] = event
            self._clocks[event["id"]] = clock
            self._spooled(event)
            return dict(event)

    def pending(self, limit: int | None = None) -> list[dict[str, Any]]:
        """The oldest pending events, oldest first, as they are to be posted."""
        with self._lock:
            events = list(self._pending.values())
        return [dict(e) for e in (events if limit is None else events[:limit])]

    def __len__(self) -> int:
        with self._lock:
            return len(self._pending)

    def unstamped(self) -> list[dict[str, Any]]:
        """Pending events stamped by the bridge's own clock: never posted, to be restamped."""
        with self._lock:
            return [dict(e) for k, e in self._pending.items() if self._clocks.get(k) == "local"]

    def restamp(self, key: str, occurred_at: datetime) -> None:
        """Give a locally stamped pending event its time in the server's clock."""
        with self._lock:
            if self._clocks.get(key) != "local" or key not in self._pending:
                raise ValueError(f"event {key!r} is not a locally stamped pending event")
            stamp = occurred_at.isoformat()
            self._append({"type": "restamp", "id": key, "occurred_at": stamp})
            self._pending[key]["occurred_at"] = stamp
            self._clocks[key] = "server"

    def clock_of(self, key: str) -> str | None:
        """Which clock stamped an event: "server", "local", or None (an older spool's)."""
        with self._lock:
            return self._clocks.get(key)

    def hold(self, key: str, reason: str) -> None:
        """The server would not count this event: keep it, marked, and stop posting it."""
        with self._lock:
            if key not in self._pending:
                return
            at = self._now().isoformat()
            self._append({"type": "held", "id": key, "reason": reason, "at": at})
            self._hold(key, reason)

    def held(self) -> list[tuple[dict[str, Any], str]]:
        """The held events, oldest first, each with the reason the server gave."""
        with self._lock:
            return [(dict(e), self._reasons[k]) for k, e in self._held.items()]

    def describe(self) -> dict[str, Any]:
        """For the bridge's health: where the spool is, how many wait and how many are held."""
        return {"path": str(self.path), "pending": len(self), "held": len(self.held())}

    def settle(self, outcomes: Iterable[tuple[str, str, str | None]]) -> None:
        """Events the server answered for, as (id, status, reason), leave the spool."""
        with self._lock:
            for key, status, reason in outcomes:
                if status not in SETTLED:
                    raise ValueError(f"{status!r} does not settle an event")
                if key in self._pending or key in self._held:
                    at = self._now().isoformat()
                    self._append(
                        {"type": "done", "id": key, "status": status, "reason": reason, "at": at}
                    )
                    self._forget(key)

    def note(self) -> None:
        """Write down the device's notes as they are now, for a restarted device."""
        with self._lock:
            self._append(self._state())

    def close(self) -> None:
        """Rewrite the spool with only what is pending, and close it."""
        with self._lock:
            if self._file.closed:
                return
            self._file.close()
            self._rewrite()
            self._lockfile.close()
