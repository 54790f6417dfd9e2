"""The devices name a session's statuses as the server's machine does (they may not import it)."""

from app.devices.common import session_status
from app.reports.schemas import SessionIn
from app.sessions import machine


def test_the_devices_statuses_are_the_machines():
    assert session_status.STATUSES == machine.STATUSES
    assert session_status.ENDED == machine.ENDED


def test_the_export_schema_takes_exactly_the_machines_statuses():
    schema = SessionIn.model_json_schema()["properties"]["status"]
    assert tuple(schema["enum"]) == machine.STATUSES
