"""A serial line's settings and the command-line options that set them (--baud, --parity...).

Pure data: app/devices/common/serial_port.py opens a port with them.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

PARITIES = ("N", "E", "O", "M", "S")


@dataclass(frozen=True)
class SerialSettings:
    """The RS232 line settings; the defaults are the Scout Pro's factory settings (2400 7N1)."""

    baudrate: int = 2400
    bytesize: int = 7
    parity: str = "N"
    stopbits: float = 1
    timeout: float = 0.1

    def __post_init__(self) -> None:
        if self.baudrate <= 0:
            raise ValueError(f"baud rate {self.baudrate} must be positive")
        if self.bytesize not in (5, 6, 7, 8):
            raise ValueError(f"data bits {self.bytesize} must be 5, 6, 7 or 8")
        if self.parity not in PARITIES:
            raise ValueError(f"parity {self.parity!r} must be one of {', '.join(PARITIES)}")
        if self.stopbits not in (1, 1.5, 2):
            raise ValueError(f"stop bits {self.stopbits} must be 1, 1.5 or 2")
        if not self.timeout > 0:
            raise ValueError("the read timeout must be positive")


def add_serial_arguments(parser: argparse.ArgumentParser) -> None:
    """--baud, --bytesize, --parity, --stopbits, defaulting to SerialSettings' 2400 7N1."""
    defaults = SerialSettings()
    parser.add_argument(
        "--baud", type=int, default=defaults.baudrate, help="baud rate (default 2400)"
    )
    parser.add_argument(
        "--bytesize", type=int, choices=(5, 6, 7, 8), default=defaults.bytesize, help="data bits"
    )
    parser.add_argument("--parity", choices=PARITIES, default=defaults.parity, help="parity")
    parser.add_argument(
        "--stopbits", type=float, choices=(1, 1.5, 2), default=defaults.stopbits, help="stop bits"
    )


def serial_settings(args: argparse.Namespace) -> SerialSettings:
    """The line settings the --baud/--bytesize/--parity/--stopbits options give."""
    stopbits = int(args.stopbits) if args.stopbits in (1, 2) else args.stopbits
    return SerialSettings(
        baudrate=args.baud, bytesize=args.bytesize, parity=args.parity, stopbits=stopbits
    )
