"""A session's device tokens, re-issued or revoked by its clinician: a lost token costs no session.

A token is access, not part of the session's story: the log (replayed by the machine, exported,
verified) never holds one; the session row keeps only its hash, as when it was first issued.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Literal

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts.service import new_token, token_hash
from app.adaptation.protocols import get_protocol
from app.errors import Conflict, Unauthorized
from app.sessions import service
from app.sessions.entry_types import ENDINGS
from app.sessions.machine import ENDED
from app.sessions.models import SessionEvent, TherapySession

Device = Literal["scale", "robot", "mocap"]
# What must change on the device's side once its token does.
RECONFIGURE = {
    "scale": "restart the scale bridge with the new token (attune scale bridge ... --token NEW)",
    "robot": "give the robot controller the new token (attune robot simulate ... --token NEW)",
    "mocap": "give the motion-capture client the new token",
}


# A session's device tokens expire with it, but a bridge may still hold frames a clinician
# discards after the end: for this long its token may read those decisions (and nothing else),
# so that the bridge, or one run again on its spool, lets them go. A clinic day and its night.
HELD_DECISIONS_GRACE = timedelta(hours=24)


def session_for_held_decisions(
    db: Session, *, session_id: int, token: str | None, device: Device, now: datetime
) -> TherapySession:
    """The session a device token belongs to, to read what became of its held events: while
    it runs, and for HELD_DECISIONS_GRACE after it ended (by the server's clock)."""
    try:
        return service.session_for_device(db, session_id=session_id, token=token, device=device)
    except Unauthorized:
        # session_for_device checks the token before the session's end: it was this one's.
        session = db.get(TherapySession, session_id)
        if not token or session is None or session.status not in ENDED:
            raise
        ended = db.scalar(
            select(SessionEvent.recorded_at)
            .where(SessionEvent.session_id == session_id, SessionEvent.type.in_(ENDINGS))
            .order_by(SessionEvent.seq)
            .limit(1)
        )
        if ended is None or now - ended > HELD_DECISIONS_GRACE:
            raise
        return session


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
