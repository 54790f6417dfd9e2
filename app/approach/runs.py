"""Approach experiments run from the clinic: one at a time, in a background thread, on disk.

Each run is a folder under ``<data dir>/approach/<id>/`` with ``run.json`` (what was asked,
status, progress) and, once finished, the results JSON and figures the CLI writes.
"""

from __future__ import annotations

import json
import os
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from app.approach.cli import write_results
from app.approach.experiments import grid_experiment, train_experiment
from app.approach.robot import Approach
from app.errors import Conflict, NotFound

RUN_FILE = "run.json"


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


class RunStore:
    """Runs on disk; at most one runs at a time (the machine is a clinic's, not a cluster)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running_id: int | None = None

    def _path(self, run_id: int) -> Path:
        return self.root / str(run_id) / RUN_FILE

    def _write(self, run: dict[str, Any]) -> None:
        path = self._path(run["id"])
        partial = path.with_suffix(".partial")
        partial.write_text(json.dumps(run, indent=1))
        os.replace(partial, path)

    def _read(self, path: Path) -> dict[str, Any] | None:
        try:
            run = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        if run.get("status") == "running" and run.get("id") != self._running_id:
            run["status"] = "interrupted"  # the server stopped while it ran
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
            if self._thread is not None and self._thread.is_alive():
                raise Conflict(
                    f"approach run {self._running_id} is still running; wait for it to finish"
                )
            self.root.mkdir(parents=True, exist_ok=True)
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
            }
            self._write(run)
            self._running_id = run_id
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
            self._running_id = None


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
