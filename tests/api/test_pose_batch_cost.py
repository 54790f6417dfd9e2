"""A pose batch takes the session's kept machine and hashes its samples cheaply, and still:
a batch sent again is a duplicate, also one stored with the earlier digest; the log replays."""

from __future__ import annotations

import test_exercise_batches
import test_pose_samples
from sqlalchemy import update

from app.sessions import mocap, service, views
from app.sessions.models import SessionEvent
from app.sessions.schemas import PoseBatchIn

# The motion-capture tests' session (learner pgrl, seed 3, started), frames and poster.
proxemics = test_pose_samples.proxemics
frames, post = test_pose_samples.frames, test_pose_samples.post


def test_batches_without_a_rebuild_replay_to_the_stored_state(proxemics, monkeypatch):
    s = proxemics
    rebuilt = []
    monkeypatch.setattr(service, "machine_of", lambda row: rebuilt.append(row.id) or None)
    for second in range(25):  # across two behaviours of 10 s and their closing
        assert post(s, f"b{second}", frames(second, second + 1))["status"] == "accepted"
        if second % 10 == 9:
            s.clock(second + 3.5)
    assert post(s, "b25", frames(25.0, 25.1))["points"] == 1
    inside = post(s, "inside-a-step", frames(25.1, 25.18))  # no new 5 Hz point
    assert (inside["status"], inside["points"]) == ("accepted", 0)
    assert post(s, "b25-rest", frames(25.2, 26))["points"] == 4
    assert rebuilt == []  # every batch and clock took the machine the one before kept
    monkeypatch.undo()
    check = s.client.get(s.url("/verify"), headers=s.clinician).json()
    assert check["consistent"] is True, check
    assert [w["pose_points"] for w in s.timeline()["windows"]][:2] == [50, 50]


def test_a_batch_sent_again_is_a_duplicate_also_when_stored_with_the_earlier_digest(app, proxemics):
    s = proxemics
    sent = frames(0.0, 1.0)
    first = post(s, "b0", sent)
    assert post(s, "b0", sent) == {**first, "status": "duplicate"}
    earlier = mocap._digest_before(PoseBatchIn.model_validate({"batch_id": "b0", "samples": sent}))
    with app.state.sessionmaker() as db, db.begin():  # as a server before this one stored it
        db.execute(
            update(SessionEvent)
            .where(SessionEvent.idempotency_key == "pose:b0")
            .values(body_hash=earlier)
        )
    assert post(s, "b0", sent) == {**first, "status": "duplicate"}
    other = post(s, "b0", frames(0.0, 0.9), expect=409)
    assert "already received with other samples" in other["detail"]


def test_the_session_and_its_timeline_read_alike_without_the_motion_capture_points(
    proxemics, monkeypatch
):
    s = proxemics
    for second in range(12):
        post(s, f"b{second}", frames(second, second + 1))
    s.clock(12.5)
    s.control("pause", at=s.at(13))
    fast = s.read(), s.timeline()
    monkeypatch.setattr(views, "_read", lambda db, row: service.events_of(db, session_id=row.id))
    whole = s.read(), s.timeline()
    for read in (fast[0], whole[0]):
        read["devices"].pop("checked_at")
    assert fast == whole and fast[1]["windows"][0]["pose_points"] == 50


def test_a_batch_writes_the_session_row_once_and_the_device_reads_as_heard(app, proxemics):
    s = proxemics
    writes = test_exercise_batches.written(app.state.engine)
    assert post(s, "b0", frames(0.0, 1.0))["status"] == "accepted"
    # The entry and the time motion capture was heard, with the row's one UPDATE.
    assert dict(writes) == test_exercise_batches.appended(app.state.engine)
    first = s.read()["devices"]["mocap"]["last_seen"]
    writes.clear()
    assert post(s, "b0", frames(0.0, 1.0))["status"] == "duplicate"
    assert dict(writes) == {("UPDATE", "therapy_session"): 1, "statements": 1}  # heard only
    assert s.read()["devices"]["mocap"]["last_seen"] > first
