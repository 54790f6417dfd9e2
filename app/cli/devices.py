"""``attune scale`` and ``attune robot``: each device registers its own commands."""

from __future__ import annotations

import argparse

from app.devices.mocap.cli import add_commands as add_mocap_commands
from app.devices.robot.cli import add_commands as add_robot_commands
from app.devices.scale.cli import add_commands as add_scale_commands


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune scale simulate|bridge``, ``attune robot simulate`` and ``attune mocap bridge``."""
    add_scale_commands(commands)
    add_robot_commands(commands)
    add_mocap_commands(commands)
