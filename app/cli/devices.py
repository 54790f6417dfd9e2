"""``attune scale`` and ``attune robot``: the devices' own commands, registered here."""

from __future__ import annotations

import argparse

from app.arguments import command_group
from app.devices.bridge import add_bridge_arguments, bridge_main
from app.devices.robot_simulator import add_robot_arguments, robot_main
from app.devices.scale_simulator import add_simulator_arguments, simulator_main


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune scale simulate|bridge`` and ``attune robot simulate``."""
    scales = command_group(commands, "scale", "the weighing scale: a simulator and the bridge")
    simulator = scales.add_parser(
        "simulate",
        help="behave like an OHAUS Scout Pro on a serial port (a pty or a pyserial URL)",
    )
    add_simulator_arguments(simulator)
    simulator.set_defaults(run=simulator_main)
    bridge = scales.add_parser(
        "bridge",
        help="read a balance on a serial port and post its exercises to a session",
    )
    add_bridge_arguments(bridge)
    bridge.set_defaults(run=bridge_main)

    robots = command_group(commands, "robot", "the robot: a simulator that follows a session")
    robot_simulator = robots.add_parser(
        "simulate",
        help="follow a session's robot command and log what the robot would do",
    )
    add_robot_arguments(robot_simulator)
    robot_simulator.set_defaults(run=robot_main)
