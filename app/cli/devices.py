"""``attune scale`` and ``attune robot``: the devices' own commands, registered here."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from app.arguments import command_group
from app.devices.bridge import add_bridge_arguments, bridge_main
from app.devices.robot_simulator import add_robot_arguments, robot_main
from app.devices.scale_simulator import add_simulator_arguments, simulator_main


def _add(
    actions: argparse._SubParsersAction,
    name: str,
    help: str,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], int],
) -> None:
    """One device command: its module gives the arguments and the function that runs it."""
    parser = actions.add_parser(name, help=help)
    add_arguments(parser)
    parser.set_defaults(run=run)


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune scale simulate|bridge`` and ``attune robot simulate``."""
    scales = command_group(commands, "scale", "the weighing scale: a simulator and the bridge")
    _add(
        scales,
        "simulate",
        "behave like an OHAUS Scout Pro on a serial port (a pty or a pyserial URL)",
        add_simulator_arguments,
        simulator_main,
    )
    _add(
        scales,
        "bridge",
        "read a balance on a serial port and post its exercises to a session",
        add_bridge_arguments,
        bridge_main,
    )
    robots = command_group(commands, "robot", "the robot: a simulator that follows a session")
    _add(
        robots,
        "simulate",
        "follow a session's robot command and log what the robot would do",
        add_robot_arguments,
        robot_main,
    )
