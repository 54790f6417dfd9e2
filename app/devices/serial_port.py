"""Opening the balance's line: a serial device, a pyserial URL, or a pty pair for the simulator."""

from __future__ import annotations

import os
import tty

import serial

from app.devices.scout_pro import SerialSettings


def open_port(target: str, settings: SerialSettings | None = None) -> serial.SerialBase:
    """A pyserial port for a device path (``/dev/ttyUSB0``, a pty) or URL (``socket://h:p``)."""
    settings = settings or SerialSettings()
    port = serial.serial_for_url(
        target,
        baudrate=settings.baudrate,
        bytesize=settings.bytesize,
        parity=settings.parity,
        stopbits=settings.stopbits,
        timeout=settings.timeout,
        write_timeout=max(settings.timeout, 1.0),
    )
    return port


def open_pty_pair() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path): the simulator holds the master, the bridge the slave.

    The slave is put in raw mode at once: a cooked pty would echo the balance's output back as
    if it were commands and turn CR into LF before any client has opened it.
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)
