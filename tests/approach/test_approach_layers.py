"""The approach package's environments and agents import numpy, gymnasium and each other only."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "attune_layers", Path(__file__).resolve().parents[1] / "test_layers.py"
)
layers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(layers)

PURE = ["grid", "steering", "robot", "envs", "qlearning", "a2c", "__init__"]
PACKAGE = Path(__file__).resolve().parents[2] / "app" / "approach"


def test_environments_and_agents_stay_pure():
    offenders = [
        f"{name}.py imports {module}"
        for name in PURE
        if (PACKAGE / f"{name}.py").exists()
        for module in layers.imports(PACKAGE / f"{name}.py")
        if not layers.allowed(module, {"numpy", "gymnasium", "app.approach"})
    ]
    assert offenders == []
    assert len([n for n in PURE if (PACKAGE / f"{n}.py").exists()]) >= 5
