"""A session's device tokens, re-issued or revoked by its clinician: a lost token costs no session.

A token is access, not part of the session's story: the log (replayed by the machine, exported,
verified) never holds one; the session row keeps only its hash, as when it was first issued.
"""

from __future__ import annotations

from typing import Literal

from sqlalchemy.orm import Session

from app.accounts.service import new_token, token_hash
from app.adaptation.protocols import get_protocol
from app.errors import Conflict
from app.sessions.machine import ENDED
from app.sessions.models import TherapySession

Device = Literal["scale", "robot", "mocap"]
# What must change on the device's side once its token does.
RECONFIGURE = {
    "scale": "restart the scale bridge with the new token (attune scale bridge ... --token NEW)",
    "robot": "give the robot controller the new token (attune robot simulate ... --token NEW)",
    "mocap": "give the motion-capture client the new token",
}


def _changeable(session: TherapySession, device: Device) -> None:
    if session.status in ENDED:
        raise Conflict(
            f"session {session.id} is {session.status}: its device tokens have expired with it"
        )
    if device == "mocap" and get_protocol(session.protocol).reward != "pose":
        raise Conflict(
            f"session {session.id}'s protocol {session.protocol!r} is not scored by motion "
            "capture: it has no mocap token"
        )


def reissue(db: Session, *, session: TherapySession, device: Device) -> str:
    """A new token for the session's ``device``; the old one stops working with this commit."""
    _changeable(session, device)
    token = new_token()
    setattr(session, f"{device}_token_hash", token_hash(token))
    db.flush()
    return token


def revoke(db: Session, *, session: TherapySession, device: Device) -> None:
    """No token works for the session's ``device`` until one is re-issued."""
    _changeable(session, device)
    setattr(session, f"{device}_token_hash", None)
    db.flush()


def reissued_message(device: Device) -> str:
    return f"the old {device} token no longer works; {RECONFIGURE[device]}"


def revoked_message(device: Device) -> str:
    return (
        f"the {device} token no longer works and the session has none: the {device} is "
        "refused until you issue a new token"
    )
