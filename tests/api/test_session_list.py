"""The list of sessions: a paged summary whose totals are the sessions' own."""

from __future__ import annotations

from sqlalchemy import select

from app.sessions.models import SessionEvent, TherapySession
from app.sessions.summary import summary_of_log


def page(client, headers, **params):
    response = client.get("/api/sessions", headers=headers, params=params)
    assert response.status_code == 200, response.text
    return response.json()


def played(make_patient, make_session, code, events=0, until=None, stop=False):
    """A simulated session of a new patient with ``events`` exercises, clocked to ``until``."""
    session = make_session(make_patient(code), clock="simulated", settings={"seed": 4})
    session.control("start", at=session.at(0))
    if events:
        session.exercises(*(session.event(f"{code}-{n}", 1 + n) for n in range(events)))
    if until is not None:
        session.clock(until)
    if stop:
        session.control("stop", at=session.at(until or events + 1))
    return session


def test_the_list_totals_equal_the_sessions(app, client, alice, make_patient, make_session):
    sessions = [
        played(make_patient, make_session, "P-0001", events=12, until=95),
        played(make_patient, make_session, "P-0002", events=3, until=40, stop=True),
        make_session(make_patient("P-0003")),
    ]
    listed = page(client, alice)
    assert listed["total"] == 3 and listed["next_cursor"] is None
    assert [i["id"] for i in listed["items"]] == [s.id for s in reversed(sessions)]
    for item, session in zip(listed["items"], reversed(sessions), strict=True):
        read = session.read()
        for key in ("status", "exercise_total", "patient_id", "created_at", "last_seq"):
            assert item[key] == read[key], key
        assert item["windows_closed"] == len(read["windows"])
        assert item["started_at"] == read["started_at"]
        assert item["behaviour"] == (None if read["status"] == "created" else read["behaviour"])
    assert [i["patient_code"] for i in listed["items"]] == ["P-0003", "P-0002", "P-0001"]
    assert listed["items"][1]["ended_at"] is not None and listed["items"][2]["ended_at"] is None
    # The columns the service keeps are what the migration computes from a log.
    with app.state.sessionmaker() as db:
        for row in db.scalars(select(TherapySession)):
            log = db.scalars(
                select(SessionEvent).where(SessionEvent.session_id == row.id).order_by("seq")
            )
            expected = summary_of_log(row.state, ((e.type, e.at, e.data) for e in log))
            assert {k: getattr(row, k) for k in expected} == expected


def test_pages_follow_the_cursor_to_the_end(client, alice, make_patient, make_session):
    ids = [make_session(make_patient(f"P-{n:04d}")).id for n in range(7)]
    seen, cursor, pages = [], None, 0
    while True:
        params = {"limit": 3} | ({"cursor": cursor} if cursor else {})
        listed = page(client, alice, **params)
        assert listed["total"] == 7
        seen += [i["id"] for i in listed["items"]]
        pages += 1
        cursor = listed["next_cursor"]
        if cursor is None:
            break
    assert pages == 3 and seen == sorted(ids, reverse=True)
    bad = client.get("/api/sessions", headers=alice, params={"cursor": "not-a-cursor"})
    assert bad.status_code == 422 and "cursor" in bad.json()["detail"]
    too_many = client.get("/api/sessions", headers=alice, params={"limit": 501})
    assert too_many.status_code == 422 and "limit" in too_many.json()["detail"]


def test_filters_combine(client, alice, make_patient, make_session):
    running = played(make_patient, make_session, "WARD-1", events=2)
    stopped = played(make_patient, make_session, "WARD-2", events=1, until=5, stop=True)
    created = make_session(make_patient("HOME-1"))

    def ids(**params):
        return [i["id"] for i in page(client, alice, **params)["items"]]

    assert ids(status=["running", "finished"]) == [stopped.id, running.id]
    assert ids(status="created") == [created.id]
    ended = {i["id"]: i["ended"] for i in page(client, alice)["items"]}
    assert ended == {stopped.id: True, running.id: False, created.id: False}
    assert ids(q="ward") == [stopped.id, running.id]
    assert ids(q="ward", status="running") == [running.id]
    assert ids(patient_id=created.created["patient_id"]) == [created.id]
    today = created.read()["created_at"][:10]
    assert ids(created_from=today, created_to=today) == [created.id, stopped.id, running.id]
    assert ids(created_to="2000-01-01") == []
    assert page(client, alice, q="%")["total"] == 0  # a literal, not a wildcard
    bad = client.get("/api/sessions", headers=alice, params={"status": "sleeping"})
    assert bad.status_code == 422 and "sleeping" in bad.json()["detail"]
    backwards = client.get(
        "/api/sessions", headers=alice, params={"created_from": today, "created_to": "2000-01-01"}
    )
    assert backwards.status_code == 422
