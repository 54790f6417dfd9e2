"""A session's statuses as the server names them (app/sessions/machine.py, tested equal)."""

STATUSES = ("created", "running", "paused", "finished", "aborted")
# A session in one of these has ended: its device tokens expire, a device stops.
ENDED = ("finished", "aborted")
