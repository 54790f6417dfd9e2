"""Live sessions follow the server's clock: a background tick closes windows on time."""

import time
from datetime import datetime, timedelta

import pytest

from app.db import utcnow
from app.sessions import machines, service
from app.sessions.machine import SessionMachine
from app.sessions.service import tick_live_sessions


def live_session(client, headers, window_seconds=30, code="LIVE-1"):
    patient = client.post("/api/patients", json={"code": code}, headers=headers).json()
    client.post(
        f"/api/patients/{patient['id']}/intake",
        json={"instrument": "epi", "scores": {"E": 6, "N": 10, "L": 1}},
        headers=headers,
    ).raise_for_status()
    created = client.post(
        "/api/sessions",
        json={
            "patient_id": patient["id"],
            "protocol": "tapus-exp1",
            "learner": "pgrl",
            "clock": "live",
            "settings": {"window_seconds": window_seconds, "seed": 2},
        },
        headers=headers,
    )
    assert created.status_code == 201, created.text
    session = created.json()
    started = client.post(f"/api/sessions/{session['id']}/start", headers=headers)
    assert started.status_code == 200, started.text
    return session


def test_a_tick_closes_exactly_the_windows_whose_time_has_passed(app, client, alice):
    session = live_session(client, alice)
    factory = app.state.sessionmaker
    assert tick_live_sessions(factory, now=utcnow() + timedelta(seconds=5)) == []
    later = utcnow() + timedelta(seconds=65)
    assert tick_live_sessions(factory, now=later) == [session["id"]]
    assert tick_live_sessions(factory, now=later) == []  # nothing more has ended
    read = client.get(f"/api/sessions/{session['id']}", headers=alice).json()
    assert [w["index"] for w in read["windows"]] == [0, 1]
    assert all(w["exercises"] == 0 for w in read["windows"])  # empty windows are zeros
    verify = client.get(f"/api/sessions/{session['id']}/verify", headers=alice).json()
    assert verify["consistent"], verify


def test_a_tick_loads_only_the_sessions_whose_window_has_ended(app, client, alice, monkeypatch):
    short = live_session(client, alice, window_seconds=10, code="LIVE-1")
    long = live_session(client, alice, window_seconds=60, code="LIVE-2")
    rebuilt = []
    real = service.machine_to_change
    monkeypatch.setattr(service, "machine_to_change", lambda s: rebuilt.append(s.id) or real(s))
    factory = app.state.sessionmaker
    assert tick_live_sessions(factory, now=utcnow() + timedelta(seconds=5)) == []
    assert rebuilt == []  # nothing was due: no session's machine loaded
    assert tick_live_sessions(factory, now=utcnow() + timedelta(seconds=15)) == [short["id"]]
    assert rebuilt == [short["id"]]
    read = client.get(f"/api/sessions/{long['id']}", headers=alice).json()
    assert read["windows"] == []
    assert read["window"]["ends_at"] is not None


def test_a_tick_leaves_a_window_to_the_worker_keeping_its_machine_for_a_second(app, client, alice):
    """A window whose machine another worker keeps (its device posts there) is closed here
    only KEEPER_SECONDS late: closed here at once, it would cost a rebuild, and there a
    catch-up running the learner again."""
    kept = live_session(client, alice, code="LIVE-1")
    elsewhere = live_session(client, alice, code="LIVE-2")
    machines._kept.pop((str(app.state.engine.url), elsewhere["id"]))  # the other worker's
    ends_at = max(
        datetime.fromisoformat(
            client.get(f"/api/sessions/{s['id']}", headers=alice).json()["window"]["ends_at"]
        )
        for s in (kept, elsewhere)
    )
    factory = app.state.sessionmaker
    assert tick_live_sessions(factory, now=ends_at + timedelta(seconds=0.5)) == [kept["id"]]
    later = ends_at + timedelta(seconds=service.KEEPER_SECONDS + 0.1)
    assert tick_live_sessions(factory, now=later) == [elsewhere["id"]]
    for session in (kept, elsewhere):
        read = client.get(f"/api/sessions/{session['id']}", headers=alice).json()
        assert [w["index"] for w in read["windows"]] == [0]
        verify = client.get(f"/api/sessions/{session['id']}/verify", headers=alice).json()
        assert verify["consistent"], verify


def test_paused_live_sessions_are_not_ticked(app, client, alice):
    session = live_session(client, alice)
    client.post(f"/api/sessions/{session['id']}/pause", headers=alice).raise_for_status()
    assert tick_live_sessions(app.state.sessionmaker, now=utcnow() + timedelta(hours=1)) == []


def test_the_server_ticks_by_itself(client, alice):
    # The test settings tick every 0.2 s; the shortest window is 5 s.
    session = live_session(client, alice, window_seconds=5)
    deadline = time.monotonic() + 15
    windows = []
    while time.monotonic() < deadline and not windows:
        time.sleep(0.2)
        windows = client.get(f"/api/sessions/{session['id']}", headers=alice).json()["windows"]
    assert [w["index"] for w in windows] == [0]


def test_a_window_the_server_closes_reaches_an_open_stream_without_a_read(app, client, alice):
    """The tick's commit hands the close's entries to this worker's streams (notify.py):
    nothing is left for the feed to read from the log."""
    session = live_session(client, alice, window_seconds=5)
    seq = client.get(f"/api/sessions/{session['id']}", headers=alice).json()["last_seq"]
    reads = []

    async def read(session_id: int, after: int) -> list[dict]:
        reads.append(after)
        return []

    async def latest(ids: list[int]) -> dict[int, int]:
        return {}

    async def join():
        return app.state.hub.join(session["id"], seq, read, latest)

    feed = client.portal.call(join)  # a stream's feed, in the server's event loop
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and feed.seq == seq:
        time.sleep(0.1)
    time.sleep(0.5)  # time for a read to be asked for
    assert feed.seq > seq and "window_closed" in [e.type for e in feed.after(seq)]
    assert reads == []

    async def leave():
        app.state.hub.leave(feed)

    client.portal.call(leave)


def test_a_post_while_a_window_closes_is_neither_kept_waiting_nor_lost(
    app, client, alice, monkeypatch
):
    """On SQLite the tick closes a window before it takes the write turn: a post that comes
    in meanwhile is answered at once, and the close is then made again with it counted."""
    if app.state.engine.dialect.name != "sqlite":
        pytest.skip("PostgreSQL closes a window under its session's row lock")
    session = live_session(client, alice)
    scale = {"Authorization": f"Bearer {session['scale_token']}"}
    answers = []
    real_tick = SessionMachine.tick

    def tick_with_a_post_meanwhile(machine, at, *, source):
        entries = real_tick(machine, at, source=source)
        if not answers:  # the scale posts while the learner computes the close
            event = {"id": "meanwhile", "occurred_at": utcnow().isoformat(), "count": 2}
            answers.append(
                client.post(
                    f"/api/sessions/{session['id']}/exercise-events",
                    json={"events": [event]},
                    headers=scale,
                )
            )
        return entries

    monkeypatch.setattr(SessionMachine, "tick", tick_with_a_post_meanwhile)
    later = utcnow() + timedelta(seconds=35)
    assert tick_live_sessions(app.state.sessionmaker, now=later) == [session["id"]]
    assert answers[0].status_code == 200, answers[0].text
    assert answers[0].json()["results"][0]["status"] == "accepted"
    read = client.get(f"/api/sessions/{session['id']}", headers=alice).json()
    assert [w["exercises"] for w in read["windows"]] == [2]  # counted in the window it closed
    verify = client.get(f"/api/sessions/{session['id']}/verify", headers=alice).json()
    assert verify["consistent"], verify


def test_the_ticker_sleeps_until_the_next_window_ends(app, client, alice):
    session = live_session(client, alice, window_seconds=10)
    ends = client.get(f"/api/sessions/{session['id']}", headers=alice).json()["window"]
    ends_at = datetime.fromisoformat(ends["ends_at"])
    factory = app.state.sessionmaker
    before = ends_at - timedelta(seconds=0.3)
    assert service.seconds_to_next_window_end(factory, before, 1.0) == pytest.approx(0.3)
    assert service.seconds_to_next_window_end(factory, before, 0.2) == 0.2  # at most the tick
    # Due but not yet closed (another worker holds it): the next tick, not a busy loop.
    assert service.seconds_to_next_window_end(factory, ends_at, 1.0) == 1.0


def test_a_pencil_weighed_before_a_pause_and_posted_after_it_is_counted(client, alice):
    session = live_session(client, alice)
    sid, scale = session["id"], {"Authorization": f"Bearer {session['scale_token']}"}
    weighed = utcnow()
    client.post(f"/api/sessions/{sid}/pause", headers=alice).raise_for_status()
    rested = utcnow() + timedelta(milliseconds=10)
    events = [
        {"id": "before", "occurred_at": weighed.isoformat(), "count": 1},
        {"id": "during", "occurred_at": rested.isoformat(), "count": 1},
    ]
    response = client.post(
        f"/api/sessions/{sid}/exercise-events", json={"events": events}, headers=scale
    )
    results = response.json()["results"]
    assert [r["status"] for r in results] == ["accepted", "rejected"]
    assert results[1]["reason"] == "not counted: the session is paused"
    read = client.get(f"/api/sessions/{sid}", headers=alice).json()
    assert read["status"] == "paused" and read["window"]["exercises"] == 1
