"""The layers of ARCHITECTURE.md: the engine imports numpy and the standard library only."""

import ast
import sys
from pathlib import Path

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
    # It converts the times it is given (datetime) but never reads a clock.
    names = imports(path) - {"datetime"}
    assert all(allowed(n, {"numpy", "app.adaptation"}) for n in names), names
    assert ".now(" not in path.read_text() and "time.time" not in path.read_text()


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
