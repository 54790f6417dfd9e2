"""A simulated patient on the simulated scale, read by the real bridge, in a server session.

``attune simulate session`` and ``attune demo`` use what this package exports.
"""

from app.devices.closed_loop.clock import SessionClock
from app.devices.closed_loop.loop import ClosedLoop, LoopResult, WindowRecord
from app.devices.closed_loop.output import format_window
from app.devices.closed_loop.session_client import sign_in
from app.devices.closed_loop.settings import ClosedLoopError, LoopSettings

__all__ = [
    "ClosedLoop",
    "ClosedLoopError",
    "LoopResult",
    "LoopSettings",
    "SessionClock",
    "WindowRecord",
    "format_window",
    "sign_in",
]
