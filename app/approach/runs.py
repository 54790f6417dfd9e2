"""Approach experiments run from the clinic: one at a time, in a background thread, on disk.

Each run is a folder under ``<data dir>/approach/<id>/`` with ``run.json`` (what was asked,
status, progress, the process that runs it) and, once finished, the results JSON and figures
the CLI writes. Every worker of the server reads the same files, so any of them reports a
run; one "running" is shown as interrupted only once the process that owns it is gone.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from app.approach.cli import write_results
from app.approach.experiments import grid_experiment, train_experiment
from app.approach.robot import Approach
from app.errors import Conflict, NotFound

RUN_FILE = "run.json"
# Held by the process whose run is running: one run at a time across workers, and the
# operating system lets it go when that process dies.
LOCK_FILE = "running.lock"
# A run owned on another host (a shared data dir) counts as gone when not written for this
# long; on this host the owner's process is looked up instead.
STALE_SECONDS = 600.0


def _process_start(pid: int) -> str | None:
    """When process ``pid`` started (clock ticks since boot), or None if there is none."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # Field 22 of proc(5), counted after the command name, which may hold spaces.
    return stat[stat.rindex(")") + 2 :].split()[19]


def this_process() -> dict[str, Any]:
    """Who owns a run: host, pid and the pid's start time (a reused pid has another)."""
    pid = os.getpid()
    return {"host": socket.gethostname(), "pid": pid, "started": _process_start(pid)}


def owner_alive(owner: dict[str, Any] | None, updated_at: float | None) -> bool:
    """Whether the process that owns a running run is still there."""
    if not owner:
        return False
    if owner.get("host") != socket.gethostname():
        return updated_at is not None and time.time() - updated_at < STALE_SECONDS
    if owner.get("started") is None:  # no /proc here: whether the pid exists at all
        try:
            os.kill(int(owner["pid"]), 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    return _process_start(int(owner["pid"])) == owner["started"]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


class RunStore:
    """Runs on disk; at most one runs at a time (the machine is a clinic's, not a cluster)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._held: int | None = None  # the lock file's descriptor while a run of ours runs

    def _path(self, run_id: int) -> Path:
        return self.root / str(run_id) / RUN_FILE

    def _write(self, run: dict[str, Any]) -> None:
        path = self._path(run["id"])
        # Unique per writer: two workers never share a half-written file.
        partial = path.with_name(f"{RUN_FILE}.{os.getpid()}.{threading.get_ident()}.partial")
        partial.write_text(json.dumps({**run, "updated_at": time.time()}, indent=1))
        os.replace(partial, path)

    def _read(self, path: Path) -> dict[str, Any] | None:
        try:
            run = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        if run.get("status") == "running" and not owner_alive(
            run.get("owner"), run.get("updated_at")
        ):
            run["status"] = "interrupted"  # the process that ran it stopped
        return run

    def list(self) -> list[dict[str, Any]]:
        """Every run, newest first."""
        if not self.root.is_dir():
            return []
        runs = [self._read(p) for p in self.root.glob(f"*/{RUN_FILE}")]
        return sorted((r for r in runs if r), key=lambda r: r["id"], reverse=True)

    def get(self, run_id: int) -> dict[str, Any]:
        run = self._read(self._path(run_id))
        if run is None:
            raise NotFound(f"approach run {run_id} not found")
        return run

    def figure(self, run_id: int, name: str) -> Path:
        run = self.get(run_id)
        if name not in (run.get("figures") or {}).values():
            raise NotFound(f"approach run {run_id} has no figure {name!r}")
        return self.root / str(run_id) / name

    def start(self, spec: dict[str, Any], *, clinician_id: int, patient: dict | None = None):
        """Record the run and start it; Conflict while another one runs."""
        with self._lock:
            self.root.mkdir(parents=True, exist_ok=True)
            held = os.open(self.root / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(held)
                running = [r["id"] for r in self.list() if r["status"] == "running"]
                which = f"approach run {running[0]}" if running else "another approach run"
                raise Conflict(f"{which} is still running; wait for it to finish") from None
            self._held = held
            try:
                return self._begin(spec, clinician_id=clinician_id, patient=patient)
            except BaseException:
                self._release()
                raise

    def _release(self) -> None:
        if self._held is not None:
            os.close(self._held)  # lets the next run start, in any worker
            self._held = None

    def _begin(self, spec: dict[str, Any], *, clinician_id: int, patient: dict | None):
        ids = [int(p.name) for p in self.root.iterdir() if p.name.isdigit()]
        run_id = max(ids, default=0) + 1
        (self.root / str(run_id)).mkdir()
        run = {
            "id": run_id,
            "status": "running",
            "progress": 0.0,
            "spec": spec,
            "patient": patient,
            "clinician_id": clinician_id,
            "created_at": _now(),
            "finished_at": None,
            "error": None,
            "figures": {},
            "summary": None,
            "owner": this_process(),
        }
        self._write(run)
        self._thread = threading.Thread(
            target=self._execute, args=(run,), name=f"approach-run-{run_id}", daemon=True
        )
        self._thread.start()
        return dict(run)  # the thread goes on changing its own

    def wait(self, timeout: float | None = None) -> None:
        """For tests and shutdown: let the running run finish."""
        if self._thread is not None:
            self._thread.join(timeout)

    def _execute(self, run: dict[str, Any]) -> None:
        spec = run["spec"]

        def progress(done: int, total: int) -> None:
            run["progress"] = round(done / total, 4)
            self._write(run)

        try:
            if spec["experiment"] == "grid":
                summary, _ = grid_experiment(
                    spec["scenario"],
                    agents=spec["agents"],
                    steps=spec["steps"],
                    seed=spec["seed"],
                    on_progress=progress,
                )
                name, draw = f"grid-{spec['scenario']}", _grid_drawing(summary)
            else:
                summary, arrays = train_experiment(
                    spec["env"],
                    agents=spec["agents"],
                    episodes=spec["episodes"],
                    steps=spec["episode_steps"],
                    seed=spec["seed"],
                    approach=Approach(**spec.get("radii", {})),
                    on_progress=progress,
                )
                if run["patient"]:
                    summary["patient"] = run["patient"]
                name, draw = f"train-{spec['env']}", _train_drawing(summary, arrays)
            write_results(self.root / str(run["id"]), name, summary, draw)
            run.update(status="finished", figures=summary["figures"], summary=_headline(summary))
        except Exception as exc:  # a failed run says why on the page; the server goes on
            run.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        finally:
            run["finished_at"] = _now()
            self._write(run)
            self._release()


def _grid_drawing(summary):
    from app.approach.figures import grid_figures

    return lambda folder: grid_figures(summary, folder)


def _train_drawing(summary, arrays):
    from app.approach.figures import train_figures

    return lambda folder: train_figures(summary, arrays, folder)


def _headline(summary: dict[str, Any]) -> dict[str, Any]:
    """The few numbers the runs list shows."""
    if summary["experiment"] == "grid":
        return {
            "ping_only_in_target": summary["ping"]["only_in_target"],
            "ping_above_zero_outside_target": summary["ping"]["above_zero_outside_target"],
            "success_share": summary["success_share"],
        }
    r = summary["rollouts"]
    return {
        "final_validation_return": summary["returns"]["validation"]["mean"][-1],
        "best_agent": summary["best_agent"],
        "successes": r["successes"],
        "starts": r["starts"],
        "signal_radius": r["signal_radius"],
        "zone_radius": r["zone_radius"],
        "compliance": r["compliance"],
    }
