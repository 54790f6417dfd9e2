"""The layers of ../shared/ARCHITECTURE.md: the engine imports numpy and the standard library
only, and the session machine never reads a clock."""

import ast
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, date, datetime, timedelta
from pathlib import Path

from app.sessions.entry_types import replay
from app.sessions.machine import ENDED, Entry, machine_for

APP = Path(__file__).resolve().parents[1] / "app"
ALLOWED = {
    # app.errors is the domain errors' base, the standard library only (checked below).
    "adaptation": {"numpy", "app.adaptation", "app.errors"},
    "simulation": {"numpy", "app.adaptation", "app.simulation", "app.errors"},
}


def imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def allowed(name: str, prefixes: set[str]) -> bool:
    top = name.split(".")[0]
    if top in sys.stdlib_module_names and top != "app":
        return top not in {"socket", "sqlite3", "http", "urllib", "time", "datetime"}
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_engine_and_simulation_stay_pure():
    offenders = []
    for layer, prefixes in ALLOWED.items():
        files = sorted((APP / layer).rglob("*.py"))
        assert files, layer
        for path in files:
            for name in imports(path):
                if not allowed(name, prefixes):
                    offenders.append(f"{path.relative_to(APP)} imports {name}")
    assert offenders == []


def test_the_errors_base_is_pure():
    assert all(allowed(n, set()) for n in imports(APP / "errors.py"))


def test_the_session_machine_is_pure():
    path = APP / "sessions" / "machine.py"
    # It converts the times it is given (datetime); test_the_session_machine_never_reads_a_clock
    # shows it never asks datetime for the time.
    names = imports(path) - {"datetime"}
    assert all(allowed(n, {"numpy", "app.adaptation"}) for n in names), names


# Who each clock belongs to: time.time() is the time module's, datetime.now() the class's.
CLOCKS = {
    **{name: (time,) for name in ("time", "time_ns", "monotonic", "monotonic_ns", "perf_counter")},
    "now": (datetime,),
    "utcnow": (datetime,),
    "today": (datetime, date),
}


@contextmanager
def clocks_read() -> Iterator[list[str]]:
    """The clocks read by the code run inside, however it reaches them (a profile hook)."""
    seen: list[str] = []

    def hook(frame, event, function) -> None:
        owners = CLOCKS.get(function.__name__, ()) if event == "c_call" else ()
        if any(getattr(function, "__self__", None) is owner for owner in owners):
            seen.append(f"{function.__qualname__} from {frame.f_code.co_filename}")

    sys.setprofile(hook)
    try:
        yield seen
    finally:
        sys.setprofile(None)


def test_the_session_machine_never_reads_a_clock():
    with clocks_read() as seen:
        datetime.now(UTC)
    assert seen, "the hook must see a clock being read"
    t0 = datetime(2026, 3, 2, 9, 0, tzinfo=UTC)
    created = {
        "protocol": "tapus-exp1",
        "personality": "introvert",
        "learner": "thompson",
        "learner_options": {},
        "seed": 3,
        "settings": {
            "window_seconds": 30.0,
            "session_minutes": 3.0,
            "gate": "auto",
            "threshold": None,
            "gate_fraction": 0.9,
        },
    }
    with clocks_read() as seen:
        machine = machine_for(created)
        log = [Entry("created", t0, created, True), *machine.start(t0)]
        for second in range(1, 100, 4):
            at = t0 + timedelta(seconds=second)
            log += machine.exercise(at, 1, None, f"e-{second}")[0]
        log += machine.pause(t0 + timedelta(seconds=101))
        log += machine.resume(t0 + timedelta(seconds=130))
        log += machine.override(t0 + timedelta(seconds=131), {"distance": 2})
        log += machine.tick(t0 + timedelta(seconds=170), source="server")
        log += machine.stop(t0 + timedelta(seconds=175), "done")
        replayed, _ = replay(log)
    assert replayed.to_json() == machine.to_json() and machine.status in ENDED
    assert seen == []


def test_domain_services_never_import_the_web_framework():
    services = [*APP.glob("*/service.py"), APP / "errors.py", APP / "sessions" / "timeline.py"]
    offenders = [
        f"{path.relative_to(APP)} imports {name}"
        for path in services
        for name in imports(path)
        if name.split(".")[0] in {"fastapi", "starlette", "uvicorn"}
    ]
    assert len(services) >= 5
    assert offenders == []
