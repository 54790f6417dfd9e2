"""The motion-capture bridge posts frames to a real server, which scores each behaviour."""

from __future__ import annotations

import argparse
import math
import time
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from device_helpers import Running, wait_for

from app.devices.common.poster import Unreachable
from app.devices.common.server_clock import ServerClock
from app.devices.mocap.bridge import EXIT_OK, EXIT_REFUSED, EXIT_SOURCE, BridgeSettings, MocapBridge
from app.devices.mocap.cli import EXIT_USAGE, add_bridge_arguments, main, open_bridge
from app.devices.mocap.frames import Frame, FrameError, read_frames, write_frames
from app.devices.mocap.poster import PosePoster
from app.devices.mocap.sources import LslSource, QueueSource, SourceError
from app.devices.mocap.spool import MocapSpool

STARE = ((0.0, 0.0, 0.0), (1000.0, 0.0, math.pi))  # the person looks at the robot 1 m away


def staring(start: float, end: float, hz: int = 60) -> list[Frame]:
    """Frames of a person standing still and looking at the robot: R = 500 a behaviour."""
    return [Frame(k / hz, *STARE) for k in range(round(start * hz), round(end * hz))]


def proxemics_session(clinic, *, clock: str) -> dict[str, Any]:
    """A mitsunaga-proxemics session, started now by the server's clock."""
    session = clinic.new_proxemics_session(clock=clock, seed=4)
    body = {}
    if clock == "simulated":
        body = {"at": clinic.client.get("/api/time").json()["now"]}
    clinic.client.post(f"/api/sessions/{session['id']}/start", json=body).raise_for_status()
    return session


def replay_args(tmp_path: Path, url: str, session: dict, frames: list[Frame], *extra: str):
    path = tmp_path / "frames.jsonl"
    write_frames(path, frames)
    parser = argparse.ArgumentParser()
    add_bridge_arguments(parser)
    return parser.parse_args(
        ["--replay", str(path), "--server", url, "--session", str(session["id"]),
         f"--token={session['mocap_token']}", "--spool", str(tmp_path / "spool.jsonl"),
         "--speed", "0", *extra]
    )  # fmt: skip


def spooled_bridge(tmp_path: Path, session: dict, poster: Any, settings: BridgeSettings, **kw):
    """A bridge from a queue of frames to the session, through a spool file."""
    source = QueueSource()
    bridge = MocapBridge(
        source=source,
        poster=poster,
        spool=MocapSpool(tmp_path / "spool.jsonl", session_id=session["id"]),
        server_clock=ServerClock(),
        settings=settings,
        **kw,
    )
    return source, bridge


def timeline(clinic, session: dict) -> dict[str, Any]:
    response = clinic.client.get(f"/api/sessions/{session['id']}/timeline")
    response.raise_for_status()
    return response.json()


def pose_batches(clinic, session: dict) -> list[str]:
    events = clinic.client.get(f"/api/sessions/{session['id']}/events", params={"limit": 5000})
    return [e["data"]["batch_id"] for e in events.json() if e["type"] == "pose_sampled"]


@pytest.mark.parametrize("skew_minutes", [0, 10, -10])
def test_replayed_frames_are_scored_behaviour_by_behaviour_whatever_this_clock_says(
    clinic_factory, tmp_path, skew_minutes
):
    """Stamped by a wall clock 10 minutes off, the frames would be before the start or far
    ahead; stamped in the server's time, every behaviour is scored from them."""
    skew = timedelta(minutes=skew_minutes)
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        bridge = open_bridge(replay_args(tmp_path, clinic.url, session, staring(0.0, 25.0)))
        bridge.server_clock = ServerClock(wall=lambda: datetime.now(UTC) + skew)
        try:
            assert bridge.run() == EXIT_OK
            health = bridge.health()
        finally:
            bridge.close()
        windows = timeline(clinic, session)["windows"]
    # The first frame is the server's now when the replay starts, a moment after the start.
    assert len(windows) >= 2 and all(w["reward"] == 500.0 for w in windows), windows
    assert windows[1]["pose_points"] in (50, 51) and windows[1]["told"]
    assert health["server"]["samples_rejected"] == 0 and health["spool"]["pending"] == 0
    assert health["server"]["samples_accepted"] == 25 * 60
    assert health["server"]["clock"]["offset_seconds"] == pytest.approx(
        -skew.total_seconds(), abs=2
    )
    assert health["ok"] and health["source"]["ended"]


@pytest.mark.parametrize("skew_minutes", [10, -10])
def test_a_live_session_takes_frames_from_a_bridge_whose_clock_is_10_minutes_off(
    clinic_factory, tmp_path, skew_minutes
):
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="live")
        bridge = open_bridge(replay_args(tmp_path, clinic.url, session, staring(0.0, 1.0)))
        bridge.server_clock = ServerClock(
            wall=lambda: datetime.now(UTC) + timedelta(minutes=skew_minutes)
        )
        try:
            assert bridge.run() == EXIT_OK
        finally:
            bridge.close()
        health = bridge.health()
        # Recorded within a second of the server's own time: stamped in it.
        events = clinic.client.get(f"/api/sessions/{session['id']}/events").json()
    assert health["server"]["samples_accepted"] == 60, health
    assert health["server"]["samples_rejected"] == 0
    posed = [e for e in events if e["type"] == "pose_sampled"]
    for entry in posed:
        lag = datetime.fromisoformat(entry["recorded_at"]) - datetime.fromisoformat(entry["at"])
        assert abs(lag.total_seconds()) < 5, entry


def test_frames_spooled_through_an_outage_are_delivered_once(clinic_factory, tmp_path):
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        began = datetime.fromisoformat(
            clinic.client.get(f"/api/sessions/{session['id']}").json()["started_at"]
        )
    source = QueueSource()
    source, bridge = spooled_bridge(
        tmp_path,
        session,
        PosePoster(clinic_factory.url, session["id"], session["mocap_token"]),
        BridgeSettings(flush_seconds=0.01, retry_seconds=0.05, max_retry_seconds=0.2),
    )

    def put(start: float, end: float) -> None:
        source.put([(began + timedelta(seconds=f.t), f) for f in staring(start, end)])

    try:
        with clinic_factory() as clinic:
            running = Running(bridge.run)
            put(0.0, 5.0)
            wait_for(lambda: bridge.delivered() and bridge.health()["source"]["frames_read"])
        # The server is down: the frames of the next 7 s wait in the spool.
        put(5.0, 12.0)
        wait_for(lambda: bridge.health()["server"]["reachable"] is False, what="the outage")
        wait_for(lambda: len(bridge.spool) >= 10, what="batches waiting in the spool")
        assert any("server unreachable" in p for p in bridge.health()["problems"])
        with clinic_factory() as clinic:
            wait_for(bridge.delivered, what="the spool delivered")
            put(12.0, 21.0)
            source.end()
            assert running.exit_code() == EXIT_OK
            windows = timeline(clinic, session)["windows"]
            batches = pose_batches(clinic, session)
            verify = clinic.client.get(f"/api/sessions/{session['id']}/verify").json()
    finally:
        bridge.close()
    assert [w["reward"] for w in windows] == [500.0, 500.0]
    assert all(w["pose_points"] in (50, 51) for w in windows), windows
    # Each batch logged once, under the bridge's keys, in order.
    keys = [f"{bridge.spool.bridge_id}-{n}" for n in range(1, bridge.spool.next_seq)]
    assert batches == keys
    assert verify["consistent"] is True


class FlakyPoster(PosePoster):
    """A poster whose first ``failures`` batches find the server unreachable."""

    def __init__(self, *args: Any, failures: int) -> None:
        super().__init__(*args)
        self.failures = failures

    def post_batch(self, batch: dict[str, Any]) -> Any:
        if self.failures > 0:
            self.failures -= 1
            return Unreachable("connection refused (a simulated outage)")
        return super().post_batch(batch)


class DeafPoster(PosePoster):
    """A poster whose first ``lost`` batches reach the server but whose answers time out."""

    def __init__(self, *args: Any, lost: int) -> None:
        super().__init__(*args)
        self.lost = lost

    def post_batch(self, batch: dict[str, Any]) -> Any:
        answer = super().post_batch(batch)
        if self.lost > 0:
            self.lost -= 1
            return Unreachable("ReadTimeout: timed out (a simulated lost answer)")
        return answer


def test_frames_whose_answer_was_lost_count_as_taken_once_the_retry_says_duplicate(
    clinic_factory, tmp_path
):
    """Under load the demo said 1 740 of 1 800 frames were taken: the server had stored a
    batch whose answer timed out, and the retry's 'duplicate' was not counted."""
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        sid = session["id"]
        began = datetime.fromisoformat(
            clinic.client.get(f"/api/sessions/{sid}").json()["started_at"]
        )
        poster = DeafPoster(clinic.url, sid, session["mocap_token"], lost=2)
        source, bridge = spooled_bridge(
            tmp_path,
            session,
            poster,
            BridgeSettings(flush_seconds=0.01, retry_seconds=0.05, silent_seconds=math.inf),
        )
        try:
            running = Running(bridge.run)
            source.put([(began + timedelta(seconds=f.t), f) for f in staring(0.0, 5.0)])
            wait_for(lambda: bridge.delivered(5 * 60), what="the frames delivered")
            source.end()
            assert running.exit_code() == EXIT_OK
            batches = pose_batches(clinic, session)
        finally:
            bridge.close()
    server = bridge.health()["server"]
    assert (server["samples_accepted"], server["samples_rejected"]) == (5 * 60, 0)
    assert len(batches) == len(set(batches))  # each stored once


def test_the_dashboard_is_told_the_spool_drained_before_delivery_is_reported(
    clinic_factory, tmp_path
):
    """The live page showed a finished session "waiting to send" batches: the last health it
    was given predated the final flush, and after the end the token cannot send another."""
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        sid = session["id"]
        began = datetime.fromisoformat(
            clinic.client.get(f"/api/sessions/{sid}").json()["started_at"]
        )
        poster = FlakyPoster(clinic.url, sid, session["mocap_token"], failures=3)
        source, bridge = spooled_bridge(
            tmp_path,
            session,
            poster,
            # No periodic report: only the outage's start and end, and the drained spool's.
            BridgeSettings(
                flush_seconds=0.01,
                retry_seconds=0.05,
                health_every_seconds=3600,
                silent_seconds=math.inf,  # the source waits between puts
            ),
            on_health=poster.post_health,
        )
        try:
            running = Running(bridge.run)
            source.put([(began + timedelta(seconds=f.t), f) for f in staring(0.0, 12.0)])
            wait_for(lambda: bridge.delivered(12 * 60), what="the frames delivered")
            shown = clinic.client.get(f"/api/sessions/{sid}").json()["mocap_health"]
            events = clinic.client.get(f"/api/sessions/{sid}/events", params={"limit": 5000})
            reported = [e["data"]["spool"] for e in events.json() if e["type"] == "mocap_health"]
            source.end()
            assert running.exit_code() == EXIT_OK
        finally:
            bridge.close()
    assert max(reported) > 0  # the dashboard was told batches waited through the outage
    assert shown["spool"] == 0


def test_late_frames_are_held_until_a_clinician_discards_them(clinic_factory, tmp_path, caplog):
    """Frames delivered after their behaviour closed stay in the spool, on the dashboard's
    list and in the health the live page shows, until a clinician discards them."""
    caplog.set_level("INFO", logger="attune.mocap")
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        sid, url = session["id"], f"/api/sessions/{session['id']}"
        began = datetime.fromisoformat(clinic.client.get(url).json()["started_at"])
        poster = PosePoster(clinic_factory.url, sid, session["mocap_token"])
        source, bridge = spooled_bridge(
            tmp_path,
            session,
            poster,
            BridgeSettings(flush_seconds=0.01, health_every_seconds=0.05, held_report_seconds=0.05),
            on_health=poster.post_health,
        )

        def put(start: float, end: float) -> None:
            source.put([(began + timedelta(seconds=f.t), f) for f in staring(start, end)])

        try:
            running = Running(bridge.run)
            put(0.0, 5.0)
            put(25.0, 26.0)  # the first behaviours close: their frames are scored
            wait_for(lambda: bridge.delivered(6 * 60), what="the frames delivered")
            put(3.0, 4.0)  # a second of the first behaviour, delivered too late
            wait_for(lambda: len(bridge.spool.held()) == 2, what="the late frames held")
            wait_for(lambda: len(clinic.client.get(f"{url}/held-events").json()) == 2)
            listed = clinic.client.get(f"{url}/held-events").json()
            wait_for(lambda: (clinic.client.get(url).json()["mocap_health"] or {}).get("held"))
            view = clinic.client.get(url).json()
            key = listed[0]["id"]
            accepted = clinic.client.post(f"{url}/held-events/{key}/accept")
            discarded = [clinic.client.post(f"{url}/held-events/{e['id']}/discard") for e in listed]
            wait_for(lambda: not bridge.spool.held(), what="the discarded frames let go")
            source.end()
            assert running.exit_code() == EXIT_OK
            health = bridge.health()
            verify = clinic.client.get(f"{url}/verify").json()
        finally:
            bridge.close()
    # Two half-second batches of the late second, each held with the server's reason.
    assert [(e["kind"], e["frames"], e["status"]) for e in listed] == [("pose", 30, "held")] * 2
    assert all("late: its behaviour closed" in e["reason"] for e in listed)
    assert datetime.fromisoformat(listed[0]["occurred_at"]) == began + timedelta(seconds=3)
    assert view["mocap_health"]["held"] >= 1 and view["devices"]["mocap"]["state"] == "ready"
    assert any("held for a clinician" in p for p in view["mocap_health"]["problems"])
    assert accepted.status_code == 409 and "discard them" in accepted.json()["detail"]
    assert [d.json()["status"] for d in discarded] == ["discarded"] * 2
    assert f"held event {key} was discarded" in caplog.text
    assert health["spool"] == {**health["spool"], "pending": 0, "held": 0}
    assert verify["consistent"] is True


def test_a_bridge_learns_of_a_discard_made_after_the_session_ended(
    clinic_factory, tmp_path, caplog
):
    """The mocap token expires with the session, yet still reads what became of the held
    frames for a day: a bridge that held frames lets go of those discarded after the end."""
    caplog.set_level("INFO", logger="attune.mocap")
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        sid, url = session["id"], f"/api/sessions/{session['id']}"
        began = datetime.fromisoformat(clinic.client.get(url).json()["started_at"])
        poster = PosePoster(clinic_factory.url, sid, session["mocap_token"])
        source, bridge = spooled_bridge(
            tmp_path, session, poster, BridgeSettings(flush_seconds=0.01, held_report_seconds=0.05)
        )

        def put(start: float, end: float) -> None:
            source.put([(began + timedelta(seconds=f.t), f) for f in staring(start, end)])

        try:
            running = Running(bridge.run)
            put(0.0, 5.0)
            put(25.0, 26.0)  # the first behaviours close
            wait_for(lambda: bridge.delivered(6 * 60), what="the frames delivered")
            put(3.0, 4.0)  # too late for its behaviour: held
            wait_for(lambda: len(clinic.client.get(f"{url}/held-events").json()) == 2)
            clinic.client.post(f"{url}/stop").raise_for_status()
            for event in clinic.client.get(f"{url}/held-events").json():
                clinic.client.post(f"{url}/held-events/{event['id']}/discard").raise_for_status()
            writes = clinic.client.post(
                f"{url}/mocap-health",
                headers={"Authorization": f"Bearer {session['mocap_token']}"},
                json={"status": "ok"},
            )
            source.end()
            assert running.exit_code() == EXIT_OK
            held = bridge.spool.held()
        finally:
            bridge.close()
    assert writes.status_code == 401  # the token writes nothing once the session has ended
    assert held == []
    assert caplog.text.count("was discarded by a clinician") == 2


def test_the_mocap_token_reads_held_decisions_for_a_day_after_the_end(clinic_factory):
    from app.db import make_engine, make_sessionmaker, utcnow
    from app.errors import Unauthorized
    from app.sessions.tokens import HELD_DECISIONS_GRACE, session_for_held_decisions

    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        clinic.client.post(f"/api/sessions/{session['id']}/stop").raise_for_status()
        engine = make_engine(clinic.settings.resolved_database_url)
        try:
            with make_sessionmaker(engine)() as db:

                def read(hours_after: float):
                    now = utcnow() + timedelta(hours=hours_after)
                    return session_for_held_decisions(
                        db, session_id=session["id"], token=session["mocap_token"],
                        device="mocap", now=now,
                    )  # fmt: skip

                assert read(1).id == session["id"]
                with pytest.raises(Unauthorized, match="expired"):
                    read(HELD_DECISIONS_GRACE.total_seconds() / 3600 + 1)
        finally:
            engine.dispose()


def test_a_wrong_token_stops_the_bridge(clinic_factory, tmp_path, caplog):
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        wrong = {**session, "mocap_token": session["scale_token"]}
        bridge = open_bridge(replay_args(tmp_path, clinic.url, wrong, staring(0.0, 1.0)))
        try:
            assert bridge.run() == EXIT_REFUSED
        finally:
            bridge.close()
    assert bridge.fatal is not None and bridge.fatal.status == 403
    assert "not the session's mocap token" in caplog.text


class FakeInlet:
    """What LslSource needs of pylsl's StreamInlet: chunks of (samples, LSL times)."""

    def __init__(self, chunks: list[tuple[list[list[float]], list[float]]]) -> None:
        self.chunks = chunks
        self.closed = False

    def pull_chunk(self, timeout: float, max_samples: int):
        return self.chunks.pop(0) if self.chunks else ([], [])

    def close_stream(self) -> None:
        self.closed = True


def fake_pylsl(channels: int, inlet: FakeInlet | None, local: float = 500.0) -> Any:
    info = SimpleNamespace(channel_count=lambda: channels)
    return SimpleNamespace(
        resolve_byprop=lambda prop, value, minimum, timeout: [info] if inlet else [],
        StreamInlet=lambda info, max_buflen, processing_flags: inlet,
        proc_clocksync=1,
        local_clock=lambda: local,
    )


class KnownClock(ServerClock):
    def __init__(self, now: datetime) -> None:
        super().__init__()
        self.fixed = now

    def now(self) -> datetime:
        return self.fixed


def test_lsl_frames_are_stamped_as_far_before_the_servers_now_as_they_were_captured():
    inlet = FakeInlet([([[1.0, 2.0, 0.1, 1000.0, 0.0, 3.1]], [499.75])])
    source = LslSource("poses", pylsl=fake_pylsl(6, inlet, local=500.0))
    now = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)
    [(at, frame)] = source.read(KnownClock(now))
    assert at == now - timedelta(seconds=0.25)
    assert frame.human == (1.0, 2.0, 0.1) and frame.robot == (1000.0, 0.0, 3.1)
    assert source.read(KnownClock(now)) == []
    source.close()
    assert inlet.closed
    with pytest.raises(SourceError, match="no LSL stream named 'poses'"):
        LslSource("poses", pylsl=fake_pylsl(6, None))
    with pytest.raises(SourceError, match="has 3 channels"):
        LslSource("poses", pylsl=fake_pylsl(3, FakeInlet([])))


def test_a_real_lsl_stream_reaches_the_session(clinic_factory, tmp_path):
    """pylsl (the mocap extra) on loopback: an outlet as a capture system's, the bridge's inlet."""
    pylsl = pytest.importorskip("pylsl")
    name = f"attune-test-{uuid.uuid4().hex[:8]}"
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "Mocap", 6, 60, pylsl.cf_double64, name))
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="live")
        parser = argparse.ArgumentParser()
        add_bridge_arguments(parser)
        args = parser.parse_args(
            ["--lsl-stream", name, "--server", clinic.url, "--session", str(session["id"]),
             f"--token={session['mocap_token']}", "--spool", str(tmp_path / "spool.jsonl")]
        )  # fmt: skip
        bridge = open_bridge(args)
        running = Running(bridge.run)
        try:
            wait_for(lambda: bridge.server_clock.synced, what="the server clock")
            time.sleep(0.5)  # the inlet connects to the outlet
            for _ in range(60):
                outlet.push_sample([0.0, 0.0, 0.0, 1000.0, 0.0, math.pi])
            wait_for(lambda: bridge.health()["server"]["samples_accepted"] >= 60, timeout=20)
            assert running.finish() == EXIT_OK
        finally:
            bridge.close()
        health = bridge.health()
    assert health["server"]["samples_rejected"] == 0
    assert health["source"]["kind"] == "lsl"


class LostInlet(FakeInlet):
    """An inlet whose capture system went away: pylsl raises its LostError (a RuntimeError)."""

    def pull_chunk(self, timeout: float, max_samples: int):
        raise RuntimeError("the stream has been lost.")


def test_the_exit_codes_are_the_ones_the_help_and_docs_give(
    clinic_factory, tmp_path, monkeypatch, caplog
):
    # 0 delivered, 1 the source failed, 2 cannot start (arguments, or a source that cannot
    # be opened), 3 refused: what a supervisor (systemd, a script) decides on.
    import app.devices.mocap.sources as sources

    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="simulated")
        where = ["--server", clinic.url, "--session", str(session["id"])]
        token = [f"--token={session['mocap_token']}", "--spool", str(tmp_path / "spool.jsonl")]
        path = tmp_path / "frames.jsonl"
        write_frames(path, staring(0.0, 1.0))
        replay = ["--replay", str(path), "--speed", "0"]
        assert main([*replay, *where, *token]) == EXIT_OK
        monkeypatch.setattr(sources, "load_pylsl", lambda: fake_pylsl(6, None))
        assert main(["--lsl-stream", "poses", "--lsl-timeout", "0.1", *where, *token]) == 2
        # A capture system that stops (LSL cannot recover a stream without a source id)
        # used to end the bridge in pylsl's traceback.
        monkeypatch.setattr(sources, "load_pylsl", lambda: fake_pylsl(6, LostInlet([])))
        assert main(["--lsl-stream", "poses", *where, *token]) == EXIT_SOURCE
        assert "the frame source failed: LSL stream 'poses': the stream has been lost" in (
            caplog.text
        )
        wrong = [f"--token={session['scale_token']}", "--spool", str(tmp_path / "other.jsonl")]
        assert main([*replay, *where, *wrong]) == EXIT_REFUSED


def test_replay_files_are_read_as_json_lines_or_csv_and_bad_ones_say_where(tmp_path):
    csv = tmp_path / "frames.csv"
    csv.write_text(
        "robot_x,robot_y,robot_heading,t,human_x,human_y,human_heading\n"
        "1000,0,3.14,0.0,0,0,0\n1000,0,3.14,0.0167,1,0,0\n"
    )
    frames = read_frames(csv)
    assert [f.t for f in frames] == [0.0, 0.0167] and frames[1].human == (1.0, 0.0, 0.0)
    jsonl = tmp_path / "frames.jsonl"
    write_frames(jsonl, frames)
    assert read_frames(jsonl) == frames
    bad = {
        "t,human_x\n0,1\n": "lacks human_heading",
        '{"t": 0, "human": {"x": 0, "y": 0}, "robot": {"x": 0, "y": 0, "heading": 0}}\n': (
            ":1: human needs exactly x, y and heading"
        ),
        '{"t": 1, "human": {"x": 0, "y": 0, "heading": 0}, '
        '"robot": {"x": 0, "y": 0, "heading": 0}}\n'
        '{"t": 0.5, "human": {"x": 0, "y": 0, "heading": 0}, '
        '"robot": {"x": 0, "y": 0, "heading": 0}}\n': "t 0.5 follows t 1",
        "{not json\n": "not JSON",
        "": "holds no frame",
    }
    for text, message in bad.items():
        path = tmp_path / "bad.txt"
        path.write_text(text)
        with pytest.raises(FrameError, match=message):
            read_frames(path)


def test_bad_arguments_exit_2_with_a_message(capsys, tmp_path, monkeypatch):
    monkeypatch.delenv("ATTUNE_MOCAP_TOKEN", raising=False)
    replay = tmp_path / "frames.jsonl"
    write_frames(replay, staring(0.0, 0.1))
    base = ["--server", "http://127.0.0.1:9", "--session", "1"]
    cases = [
        ([*base, "--token", "t"], "one of the arguments --lsl-stream --replay is required"),
        ([*base, "--token", "t", "--replay", str(replay), "--lsl-stream", "x"], "not allowed"),
        (["--replay", str(replay), "--session", "1"], "--server"),
        ([*base, "--replay", str(replay), "--token", "t", "--speed", "-1"], "--speed"),
        ([*base, "--replay", str(replay), "--token", "t", "--batch-seconds", "0"], "positive"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == EXIT_USAGE, argv
        assert message in capsys.readouterr().err, argv
    spool = ["--spool", str(tmp_path / "spool.jsonl")]
    found_later = [
        ([*base, *spool, "--replay", str(replay)], "mocap token"),
        ([*base, *spool, "--replay", str(tmp_path / "none.jsonl"), "--token", "t"], "cannot read"),
        ([*base, *spool, "--lsl-stream", "x", "--token", "t", "--speed", "2"], "--replay only"),
    ]
    for argv, message in found_later:
        assert main(argv) == EXIT_USAGE, argv
        assert message in capsys.readouterr().err, argv
