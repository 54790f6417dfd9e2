"""Opening a device's line: a serial device, a pyserial URL, or a pty pair for a simulator."""

from __future__ import annotations

import dataclasses
import os
import termios
import tty

import serial

from app.devices.common.serial_settings import SerialSettings

PTY_SLAVE_MAJORS = range(136, 144)  # Linux Unix98 pty slaves, /dev/pts/N


def is_pty(target: str) -> bool:
    """Whether ``target`` is a pty slave: it has no baud rate, data bits or parity of its own."""
    try:
        return os.major(os.stat(target).st_rdev) in PTY_SLAVE_MAJORS
    except (OSError, ValueError):
        return False


def check_device_exists(option: str, target: str) -> None:
    """ValueError naming ``target`` if it is a device path (no pyserial URL) that is not there."""
    # A path that does not exist is a mistyped argument or an unplugged adapter, which the
    # user fixes (exit 2); a port that exists but fails is the bridge's exit 1.
    if "://" not in target and not os.path.exists(target):
        raise ValueError(
            f"{option} {target}: no such device (give a serial device such as /dev/ttyUSB0, "
            "a pty, or a pyserial URL such as socket://HOST:PORT)"
        )


def open_port(target: str, settings: SerialSettings | None = None) -> serial.SerialBase:
    """A pyserial port for a device path (``/dev/ttyUSB0``, a pty) or URL (``socket://h:p``)."""
    settings = settings or SerialSettings()

    def attempt(s: SerialSettings) -> serial.SerialBase:
        return serial.serial_for_url(
            target,
            baudrate=s.baudrate,
            bytesize=s.bytesize,
            parity=s.parity,
            stopbits=s.stopbits,
            timeout=s.timeout,
            write_timeout=max(s.timeout, 1.0),
        )

    try:
        return attempt(settings)
    except termios.error:
        # Some kernels refuse 7 data bits or parity on a pty, which carries bytes as they are.
        if not is_pty(target):
            raise
        return attempt(dataclasses.replace(settings, bytesize=8, parity="N", stopbits=1))


def open_pty_pair() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path): the simulator holds the master, the bridge the slave."""
    # Raw at once: a cooked pty would echo the balance's output back as if it were commands
    # and turn CR into LF before any client has opened it.
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)
