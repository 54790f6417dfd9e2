"""../shared/ARCHITECTURE.md: devices import engine types, httpx and pyserial, not the database."""

import ast
import sys
from pathlib import Path

DEVICES = Path(__file__).resolve().parents[2] / "app" / "devices"
# numpy is the engine's one dependency: its random Generator passes through the closed loop.
# pylsl: the optional Lab Streaming Layer input of the motion-capture bridge, imported lazily.
ALLOWED = ("httpx", "serial", "numpy", "pylsl", "app.devices", "app.adaptation", "app.arguments")


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_devices_never_import_the_database_or_the_web_app():
    files = sorted(DEVICES.rglob("*.py"))
    assert len(files) >= 7
    offenders = [
        f"{path.relative_to(DEVICES)} imports {name}"
        for path in files
        for name in imported(path)
        if name.split(".")[0] not in sys.stdlib_module_names
        and not any(name == a or name.startswith(a + ".") for a in ALLOWED)
    ]
    assert offenders == []


def test_the_protocol_module_is_pure():
    names = imported(DEVICES / "scale" / "scout_pro.py")
    assert not names & {"serial", "httpx", "os", "socket", "time", "threading"}, names
