"""The bridge reads the simulated balance over a real pty and the server counts what it posts."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import httpx
import pytest
from device_helpers import Running, wait_for

from app.devices.common.server_clock import ServerClock
from app.devices.scale.bridge import EXIT_OK, EXIT_REFUSED, EXIT_SERIAL, ScaleBridge
from app.devices.scale.cli import (
    EXIT_USAGE,
    add_bridge_arguments,
    bridge_main,
    open_bridge,
    run_bridge,
)
from app.devices.scale.links import TcpListenLink
from app.devices.scale.simulator import ScaleSimulator, SimulatorSettings, pty_simulator
from app.devices.scale.spool import ScaleSpool

PENCIL = 6.2


def arguments(
    serial: str, server: str, session: int, token: str, spool: Path, *extra: str
) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_bridge_arguments(parser)
    fast = ["--poll", "0.01", "--hold-seconds", "0", "--retry-seconds", "0.02"]
    where = ["--serial", serial, "--server", server, "--session", str(session)]
    # A token may start with '-': given as --token=TOKEN it is not taken for an option.
    return parser.parse_args([*where, f"--token={token}", "--spool", str(spool), *fast, *extra])


def start(
    args: argparse.Namespace, *, server_clock: ServerClock | None = None, **tweaks: Any
) -> tuple[ScaleBridge, Running]:
    """Open a bridge as the command line would, retrying fast, and run it in a thread."""
    bridge = open_bridge(args)
    if server_clock is not None:
        bridge.server_clock = server_clock
    bridge.settings = dataclasses.replace(
        bridge.settings, max_retry_seconds=0.1, held_report_seconds=0.05, **tweaks
    )

    def run(stop):
        try:
            return bridge.run(stop)
        finally:
            bridge.close()

    return bridge, Running(run)


def step(bridge: ScaleBridge, action: Callable[[], Any], kind: str) -> None:
    """Do something to the bin and wait until the bridge has decided what it was."""
    before = len(bridge.decisions)
    action()
    wait_for(
        lambda: any(d.kind == kind for d in list(bridge.decisions)[before:]),
        what=f"a {kind!r} decision",
    )


def settled(bridge: ScaleBridge, simulator: ScaleSimulator) -> None:
    """Wait until the bridge's baseline is what the bin holds."""
    wait_for(
        lambda: (
            bridge.counter.baseline is not None
            and abs(bridge.counter.baseline - simulator.net_grams) < 0.5
        ),
        what="the bridge to settle on the bin's weight",
    )


def lines_later(bridge: ScaleBridge, count: int = 30) -> None:
    """Wait until the bridge has read ``count`` more lines (to see that nothing else happens)."""
    seen = bridge.health()["scale"]["lines_read"]
    wait_for(lambda: bridge.health()["scale"]["lines_read"] >= seen + count, what="more lines")


def spool_records(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_counts_pencils_and_ignores_tare_removal_noise_and_swaying(clinic_factory, scale, tmp_path):
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid = session["id"]
        bridge, running = start(
            arguments(path, clinic.url, sid, session["scale_token"], tmp_path / "spool.jsonl")
        )
        settled(bridge, simulator)
        step(bridge, simulator.drop, "counted")
        step(bridge, lambda: simulator.drop(2), "counted")
        assert bridge.exercises_counted == 3
        step(bridge, lambda: simulator.put(1.8), "noise")  # a shaving, a touch: not a pencil
        step(bridge, simulator.tare, "tare")
        step(bridge, lambda: simulator.drop(2), "counted")
        step(bridge, simulator.remove, "removed")
        step(bridge, simulator.drop, "counted")  # put back: moving it again is an exercise
        assert bridge.exercises_counted == 6
        # A long sway: readings jump around by grams, marked unstable, for 0.4 s.
        simulator.settings = dataclasses.replace(simulator.settings, settle_seconds=0.4)
        simulator.drop()
        wait_for(lambda: bridge.health()["scale"]["last_reading"]["stable"] is False, what="a sway")
        assert bridge.exercises_counted == 6
        wait_for(lambda: bridge.exercises_counted == 7, what="the settled pencil")
        lines_later(bridge)
        assert bridge.exercises_counted == 7
        wait_for(lambda: clinic.total(sid) == 7, what="the server's count")
        counted = clinic.counted(sid)
        assert sum(e["data"]["count"] for e in counted) == 7
        assert [e["data"]["count"] for e in counted] == [1, 2, 2, 1, 1]
        assert running.finish() == EXIT_OK
    assert bridge.health()["spool"]["pending"] == 0


def test_noise_alone_never_counts(clinic_factory, tmp_path):
    simulator, path = pty_simulator(SimulatorSettings(noise_sd=0.15, settle_seconds=0.0, seed=5))
    with simulator, clinic_factory() as clinic:
        session = clinic.new_session()
        bridge, running = start(
            arguments(
                path,
                clinic.url,
                session["id"],
                session["scale_token"],
                tmp_path / "s",
                "--poll",
                "0.003",
            )
        )
        settled(bridge, simulator)
        lines_later(bridge, 200)
        assert bridge.exercises_counted == 0
        step(bridge, simulator.drop, "counted")
        assert running.finish() == EXIT_OK
    assert bridge.exercises_counted == 1


def test_garbage_partial_lines_wrong_units_overload_and_negatives_count_nothing(
    clinic_factory, scale, tmp_path, caplog
):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid = session["id"]
        bridge, running = start(
            arguments(path, clinic.url, sid, session["scale_token"], tmp_path / "spool.jsonl")
        )
        settled(bridge, simulator)
        step(bridge, simulator.drop, "counted")
        junk = [
            b"\xff\xfe\x80\x00\x13garbage\r\n",
            b"       12",  # a partial line: the balance's next line runs into it
            b"\r\n       18.60 g",  # another partial line
            b"\r\n" + b"      100.00 kg    \r\n" * 5,  # not a Scout Pro unit
            b"          OL\r\n" * 5,
            b"         -OL\r\n" * 5,
            b"Err 3\r\n" * 3,
            b"x" * 400,  # no line end at all
            b"\r\n",
        ]
        for raw in junk:
            simulator.inject(raw)
        wait_for(lambda: bridge.health()["scale"]["malformed_lines"] >= 15, what="junk seen")
        # The bin lifted off a tared pan reads negative; put back unchanged, nothing counts.
        step(bridge, simulator.tare, "tare")
        step(bridge, lambda: simulator.put(-150.0), "off_pan")
        step(bridge, lambda: simulator.put(150.0), "noise")
        simulator.settings = dataclasses.replace(simulator.settings, capacity_grams=100.0)
        simulator.put(120.0)  # overloaded for real
        wait_for(lambda: "overload" in (bridge.health()["scale"]["last_malformed"] or ""))
        simulator.put(-120.0)
        simulator.settings = dataclasses.replace(simulator.settings, capacity_grams=2000.0)
        lines_later(bridge)
        assert bridge.exercises_counted == 1
        assert running.alive
        step(bridge, simulator.drop, "counted")  # and it still counts
        wait_for(lambda: clinic.total(sid) == 2, what="the server's count")
        assert running.finish() == EXIT_OK
    assert "ignored a line from the balance" in caplog.text


def test_ounces_count_and_parts_counting_is_refused_clearly(
    clinic_factory, scale, tmp_path, caplog
):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        bridge, running = start(
            arguments(path, clinic.url, session["id"], session["scale_token"], tmp_path / "s")
        )
        settled(bridge, simulator)
        simulator.handle("1M")  # as if someone pressed the unit key: ounces
        step(bridge, simulator.drop, "counted")
        simulator.handle("4M")
        wait_for(lambda: any(d.kind == "unit_ignored" for d in bridge.decisions))
        wait_for(lambda: any("PCS" in p for p in bridge.health()["problems"]))
        simulator.drop()
        lines_later(bridge)
        assert bridge.exercises_counted == 1
        step(bridge, lambda: simulator.handle("0M"), "counted")  # the pencil shows in grams
        assert bridge.exercises_counted == 2
        assert running.finish() == EXIT_OK
    assert "set the balance to grams (0M)" in caplog.text


def test_the_spool_keeps_every_exercise_through_a_server_outage(
    clinic_factory, scale, tmp_path, caplog
):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    spool = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
    sid = session["id"]
    # The server is down: its port has nobody listening.
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{clinic_factory.url}/api/health")
    bridge, running = start(arguments(path, clinic_factory.url, sid, session["scale_token"], spool))
    settled(bridge, simulator)
    for pencils in (1, 1, 3, 1):
        step(bridge, lambda n=pencils: simulator.drop(n), "counted")
    wait_for(lambda: bridge.health()["server"]["reachable"] is False, what="the outage")
    health = bridge.health()
    assert health["spool"]["pending"] == 4
    assert not health["ok"] and any("server unreachable" in p for p in health["problems"])
    with clinic_factory() as clinic:
        wait_for(lambda: bridge.health()["spool"]["pending"] == 0, what="the spool to empty")
        assert clinic.total(sid) == 6
        assert len(clinic.counted(sid)) == 4
        wait_for(lambda: bridge.health()["ok"], what="the bridge to recover")
        assert running.finish() == EXIT_OK
    assert "cannot reach the server" in caplog.text
    assert "the server is reachable again" in caplog.text


def test_a_restarted_bridge_resends_its_spool_exactly_once(clinic_factory, scale, tmp_path):
    simulator, path = scale
    spool = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid, token = session["id"], session["scale_token"]
        args = arguments(path, clinic.url, sid, token, spool)
        first, running = start(args)
        settled(first, simulator)
        step(first, simulator.drop, "counted")
        wait_for(lambda: clinic.total(sid) == 1, what="the first pencil")
    # Server down: two more pencils wait in the spool when the bridge is stopped.
    step(first, simulator.drop, "counted")
    step(first, lambda: simulator.drop(2), "counted")
    assert running.finish() == EXIT_OK
    pending = [r for r in spool_records(spool) if r["type"] == "event"]
    assert [r["event"]["count"] for r in pending] == [1, 2]
    # A pencil dropped while no bridge runs counts when the next one comes back.
    simulator.drop()
    with clinic_factory() as clinic:
        second, running = start(args)
        assert second.spool.bridge_id == first.spool.bridge_id
        wait_for(lambda: clinic.total(sid) == 5, what="the spool and the missed pencil")
        step(second, lambda: simulator.drop(2), "counted")
        wait_for(lambda: clinic.total(sid) == 7, what="the new pencils")
        assert running.finish() == EXIT_OK
        counted = clinic.counted(sid)
    assert [e["data"]["count"] for e in counted] == [1, 1, 2, 1, 2]
    ids = [r["event"]["id"] for r in pending]
    assert len(set(ids)) == len(ids) and all(i.startswith(first.spool.bridge_id) for i in ids)


def test_events_the_server_had_already_come_back_as_duplicates(clinic_factory, scale, tmp_path):
    """The bridge died after the server stored its events, before it wrote that down."""
    _, path = scale
    spool_path = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid, token = session["id"], session["scale_token"]
        spool = ScaleSpool(spool_path, session_id=sid)
        events = [
            spool.add(occurred_at=datetime.now(UTC), count=1, weight_grams=PENCIL * (i + 1))
            for i in range(3)
        ]
        posted = clinic.client.post(
            f"/api/sessions/{sid}/exercise-events",
            json={"events": events},
            headers={"Authorization": f"Bearer {token}"},
        )
        assert [r["status"] for r in posted.json()["results"]] == ["accepted"] * 3
        spool.close()  # ... and nothing settled: all three are still pending
        bridge, running = start(arguments(path, clinic.url, sid, token, spool_path))
        wait_for(lambda: bridge.health()["spool"]["pending"] == 0, what="the resend")
        assert clinic.total(sid) == 3
        assert running.finish() == EXIT_OK
    done = [r for r in spool_records(spool_path) if r["type"] == "done"]
    assert done == []  # rewritten on close: nothing pending, nothing kept


def test_a_killed_bridge_process_loses_nothing(clinic_factory, scale, tmp_path):
    simulator, path = scale
    spool = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
    sid, token = session["id"], session["scale_token"]
    command = [
        sys.executable,
        "-m",
        "app.devices.scale.cli",
        "bridge",
        "--serial",
        path,
        "--server",
        clinic_factory.url,
        "--session",
        str(sid),
        f"--token={token}",
        "--spool",
        str(spool),
        "--poll",
        "0.01",
        "--hold-seconds",
        "0",
    ]
    process = subprocess.Popen(
        command, cwd=Path(__file__).resolve().parents[2], stderr=subprocess.PIPE, text=True
    )
    try:

        def events() -> list[dict]:
            if not spool.exists():
                return []
            return [r for r in spool_records(spool) if r["type"] in ("event", "state")]

        wait_for(lambda: any(r.get("baseline_grams") is not None for r in events()), what="base")
        for n in (1, 2):
            before = len([r for r in events() if r["type"] == "event"])
            simulator.drop(n)
            wait_for(lambda b=before: len([r for r in events() if r["type"] == "event"]) > b)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
        process.stderr.close()
    with clinic_factory() as clinic:
        bridge, running = start(arguments(path, clinic.url, sid, token, spool))
        wait_for(lambda: clinic.total(sid) == 3, what="the dead bridge's events")
        step(bridge, simulator.drop, "counted")
        wait_for(lambda: clinic.total(sid) == 4, what="the next pencil")
        assert running.finish() == EXIT_OK
        assert [e["data"]["count"] for e in clinic.counted(sid)] == [1, 2, 1]


def test_a_wrong_token_stops_the_bridge_with_a_clear_error(clinic_factory, scale, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        args = arguments(path, clinic.url, session["id"], "not-the-token", tmp_path / "s.jsonl")
        running = Running(lambda stop: bridge_main(args, stop=stop))
        wait_for(lambda: "baseline set" in caplog.text, what="the baseline")
        simulator.drop()
        assert running.exit_code() == EXIT_REFUSED
        assert clinic.total(session["id"]) == 0
    assert "HTTP 403" in caplog.text and "not the session's scale token" in caplog.text
    assert "1 event(s) stay in" in caplog.text
    pending = [r for r in spool_records(tmp_path / "s.jsonl") if r["type"] == "event"]
    assert len(pending) == 1  # kept: a bridge with the right token sends it


def test_an_expired_token_stops_the_bridge(clinic_factory, scale, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        clinic.client.post(f"/api/sessions/{session['id']}/stop").raise_for_status()
        args = arguments(path, clinic.url, session["id"], session["scale_token"], tmp_path / "s")
        running = Running(lambda stop: bridge_main(args, stop=stop))
        wait_for(lambda: "baseline set" in caplog.text, what="the baseline")
        simulator.drop()
        assert running.exit_code() == EXIT_REFUSED
    assert "HTTP 401" in caplog.text and "expired" in caplog.text


def test_refused_events_are_held_until_a_clinician_decides(clinic_factory, scale, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    spool_path = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid, token = session["id"], session["scale_token"]
        spool = ScaleSpool(spool_path, session_id=sid)
        now = datetime.now(UTC)
        conflicting = spool.add(occurred_at=now, count=1, weight_grams=6.2)
        spool.add(occurred_at=now, count=1, weight_grams=12.4)
        # Ahead of the server's clock by hours (a wrong computer clock): 422.
        ahead = spool.add(occurred_at=now + timedelta(hours=2), count=1, weight_grams=18.6)
        spool.add(occurred_at=now, count=1, weight_grams=24.8)
        spool.close()
        # Someone else used the first key for another event: the server has it (409 for ours).
        clinic.client.post(
            f"/api/sessions/{sid}/exercise-events",
            json={"events": [{**conflicting, "weight_grams": 99.0}]},
            headers={"Authorization": f"Bearer {token}"},
        ).raise_for_status()
        bridge, running = start(arguments(path, clinic.url, sid, token, spool_path))
        wait_for(lambda: bridge.health()["spool"]["pending"] == 0, what="the spool to empty")
        assert clinic.total(sid) == 1 + 2
        # Nothing refused is lost: both wait in the spool, and the dashboard shows them.
        assert bridge.health()["spool"]["held"] == 2
        assert any("held for a clinician" in p for p in bridge.health()["problems"])
        held_url = f"/api/sessions/{sid}/held-events"
        wait_for(lambda: len(clinic.client.get(held_url).json()) == 2, what="the held report")
        held = {e["id"]: e for e in clinic.client.get(held_url).json()}
        assert "different body" in held[conflicting["id"]]["reason"]
        assert "ahead of the server's clock" in held[ahead["id"]]["reason"]
        # The clock of the bridge that wrote these was its own: no better estimate known.
        assert held[ahead["id"]]["status"] == "held"
        refused = clinic.client.post(f"{held_url}/{conflicting['id']}/accept")
        assert refused.status_code == 409 and "discard" in refused.json()["detail"]
        discarded = clinic.client.post(f"{held_url}/{conflicting['id']}/discard")
        assert discarded.json()["status"] == "discarded"
        assert discarded.json()["resolved_by"] == "therapist"
        accepted = clinic.client.post(f"{held_url}/{ahead['id']}/accept")
        assert accepted.status_code == 200, accepted.text
        assert clinic.total(sid) == 4
        again = clinic.client.post(f"{held_url}/{ahead['id']}/accept")
        assert again.status_code == 409 and "already accepted" in again.json()["detail"]
        wait_for(lambda: bridge.health()["spool"]["held"] == 0, what="the bridge to let go")
        settled(bridge, simulator)
        step(bridge, simulator.drop, "counted")
        wait_for(lambda: clinic.total(sid) == 5, what="the next pencil")
        assert running.finish() == EXIT_OK
    assert "HTTP 409" in caplog.text and "HTTP 422" in caplog.text
    assert caplog.text.count("held in the spool") == 2
    assert f"held event {ahead['id']} was accepted" in caplog.text
    assert spool_records(spool_path)[2:] == []  # rewritten on close: nothing kept


@pytest.mark.parametrize("skew_minutes", [10, -10], ids=["10-min-ahead", "10-min-behind"])
def test_a_bridge_clock_10_minutes_off_loses_no_pencil(
    clinic_factory, scale, tmp_path, caplog, skew_minutes
):
    """Once 10 pencils counted by the bridge were 0 on the server: refused as future or past."""
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    skew = timedelta(minutes=skew_minutes)

    def skewed() -> datetime:
        return datetime.now(UTC) + skew

    with clinic_factory() as clinic:
        session = clinic.new_session()
    sid, token = session["id"], session["scale_token"]
    bridge, running = start(arguments(path, clinic_factory.url, sid, token, tmp_path / "s"))
    bridge.wall = skewed
    bridge.server_clock = ServerClock(wall=skewed)
    settled(bridge, simulator)
    # The server is down: the server's time is unknown, so these are stamped locally (wrong).
    for _ in range(4):
        step(bridge, simulator.drop, "counted")
    assert bridge.health()["server"]["clock"]["offset_seconds"] is None
    with clinic_factory() as clinic:
        wait_for(lambda: clinic.total(sid) == 4, what="the pencils counted while it was down")
        for _ in range(6):
            step(bridge, simulator.drop, "counted")
        wait_for(lambda: clinic.total(sid) == 10, what="every pencil")
        assert bridge.exercises_counted == 10
        health = bridge.health()
        assert health["spool"] == {**health["spool"], "pending": 0, "held": 0}
        assert health["server"]["clock"]["offset_seconds"] == pytest.approx(
            -skew.total_seconds(), abs=2
        )
        counted = clinic.counted(sid)
        assert running.finish() == EXIT_OK
    # Each stamped in the server's time: within seconds of when the server stored it.
    for entry in counted:
        occurred = datetime.fromisoformat(entry["data"]["occurred_at"])
        recorded = datetime.fromisoformat(entry["recorded_at"])
        assert abs((recorded - occurred).total_seconds()) < 30, entry
    assert "not counted by the server" not in caplog.text
    said = re.search(r"this computer's clock is ([-+][\d.]+) s off", caplog.text)
    assert said and float(said.group(1)) == pytest.approx(skew.total_seconds(), abs=2)


def test_an_old_bridges_events_stamped_10_minutes_ahead_are_accepted_at_the_corrected_time(
    clinic_factory, scale, tmp_path
):
    """The spool of a bridge that trusted its own clock: held, then counted when it happened."""
    _, path = scale
    skew = timedelta(minutes=10)
    spool_path = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid, token = session["id"], session["scale_token"]
        spool = ScaleSpool(spool_path, session_id=sid)
        wrong = datetime.now(UTC) + skew
        old = spool.add(occurred_at=wrong, count=3, weight_grams=18.6)
        spool.close()
        # Written before stamps were marked: which clock made it is unknown.
        records = spool_records(spool_path)
        for record in records:
            record.pop("clock", None)
        spool_path.write_text("".join(json.dumps(r) + "\n" for r in records))
        this_computer = ServerClock(wall=lambda: datetime.now(UTC) + skew)
        bridge, running = start(
            arguments(path, clinic.url, sid, token, spool_path), server_clock=this_computer
        )
        held_url = f"/api/sessions/{sid}/held-events"
        wait_for(lambda: clinic.client.get(held_url).json(), what="the held report")
        held = clinic.client.get(held_url).json()[0]
        estimate = datetime.fromisoformat(held["estimated_at"])
        assert abs((estimate - (wrong - skew)).total_seconds()) < 5
        clinic.client.post(f"{held_url}/{old['id']}/accept").raise_for_status()
        assert clinic.total(sid) == 3
        wait_for(lambda: bridge.health()["spool"]["held"] == 0, what="the bridge to let go")
        counted = clinic.counted(sid)[0]
        assert datetime.fromisoformat(counted["data"]["occurred_at"]) == estimate
        assert running.finish() == EXIT_OK


def test_calibration_learns_the_pencil_weight(clinic_factory, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = pty_simulator(SimulatorSettings(pencil_grams=9.0, settle_seconds=0.02))
    with simulator, clinic_factory() as clinic:
        session = clinic.new_session()
        sid, token = session["id"], session["scale_token"]
        args = arguments(path, clinic.url, sid, token, tmp_path / "spool.jsonl", "--calibrate", "5")
        bridge, running = start(args)
        lines_later(bridge, 10)  # the empty bin does not calibrate
        assert not bridge.calibrated.is_set()
        simulator.drop(5)
        wait_for(bridge.calibrated.is_set, what="the calibration")
        assert bridge.counter.pencil_grams == pytest.approx(9.0, abs=0.02)
        step(bridge, lambda: simulator.drop(2), "counted")  # 18 g: 3 pencils of 6.2 g
        assert bridge.decisions[-1].pencils == 2
        wait_for(lambda: clinic.total(sid) == 2, what="the count")
        assert running.finish() == EXIT_OK
        # A restarted bridge keeps the calibration it wrote into the spool.
        again = open_bridge(arguments(path, clinic.url, sid, token, tmp_path / "spool.jsonl"))
        assert again.counter.pencil_grams == pytest.approx(9.0, abs=0.02)
        again.close()
    assert "calibrated: 8.99" in caplog.text or "calibrated: 9.0" in caplog.text


def test_health_reports_a_silent_and_a_swaying_scale(clinic_factory, scale, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sent: list[dict] = []
        bridge = open_bridge(
            arguments(path, clinic.url, session["id"], session["scale_token"], tmp_path / "s")
        )
        bridge.settings = dataclasses.replace(
            bridge.settings, silent_seconds=0.2, unstable_seconds=0.2, health_every_seconds=0
        )
        bridge.on_health = sent.append
        running = Running(bridge.run)
        settled(bridge, simulator)
        assert bridge.health()["ok"]
        simulator.stop()  # the cable is pulled
        wait_for(lambda: any("silent" in p for p in bridge.health()["problems"]), what="silence")
        wait_for(lambda: "health: scale silent" in caplog.text, what="silence logged")
        simulator.start()
        wait_for(lambda: bridge.health()["ok"], what="the scale back")
        simulator.settings = dataclasses.replace(simulator.settings, settle_seconds=0.6)
        simulator.drop()
        wait_for(lambda: "health: scale unstable" in caplog.text, what="the sway logged")
        assert any("unstable" in p for p in bridge.health()["problems"])
        wait_for(lambda: bridge.exercises_counted == 1, what="the pencil")
        wait_for(lambda: bridge.health()["ok"], what="stability")
        assert running.finish() == EXIT_OK
        bridge.close()
    health = bridge.health()
    assert health["scale"]["last_reading"]["unit"] == "g"
    assert health["counting"]["exercises_counted"] == 1
    assert set(health) >= {"ok", "problems", "scale", "server", "spool", "counting"}
    assert sent and all(h["session_id"] == session["id"] for h in sent)
    assert "health: scale silent" in caplog.text
    assert "health: scale unstable" in caplog.text
    assert "health: resolved" in caplog.text


def test_it_reads_a_continuously_printing_balance_on_a_socket_url(clinic_factory, tmp_path):
    link = TcpListenLink("127.0.0.1", 0)
    settings = SimulatorSettings(
        settle_seconds=0.03, continuous_seconds=0.005, auto_print="continuous"
    )
    with ScaleSimulator(link, settings) as simulator, clinic_factory() as clinic:
        session = clinic.new_session()
        args = arguments(
            link.url,
            clinic.url,
            session["id"],
            session["scale_token"],
            tmp_path / "s",
            "--poll",
            "0",
        )
        bridge, running = start(args)
        settled(bridge, simulator)
        step(bridge, lambda: simulator.drop(3), "counted")
        wait_for(lambda: clinic.total(session["id"]) == 3, what="the count")
        assert running.finish() == EXIT_OK


def test_bad_arguments_exit_2_with_a_message(capsys, tmp_path):
    base = ["--serial", "/dev/null", "--server", "http://127.0.0.1:9", "--session", "1"]
    cases = [
        ([], "--serial"),
        ([*base[:2], "--session", "1"], "--server"),
        ([*base, "--token", "t", "--pencil-grams", "-3"], "positive number"),
        ([*base, "--token", "t", "--max-pencils", "80"], "more than 50"),
        ([*base, "--token", "t", "--pencil-grams", "6", "--calibrate", "5"], "not allowed"),
        ([*base, "--token", "t", "--calibrate", "0"], "at least 1"),
        (["--serial", "x", "--server", "ftp://h", "--session", "1", "--token", "t"], "http"),
        ([*base[:4], "--session", "one", "--token", "t"], "whole number"),
        ([*base, "--token", "t", "--parity", "Q"], "invalid choice"),
        ([*base, "--token", "t", "--bytesize", "9"], "invalid choice"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) as exit_:
            run_bridge(argv)
        assert exit_.value.code == EXIT_USAGE, argv
        assert message in capsys.readouterr().err, argv


def test_usage_errors_found_after_parsing_exit_2(capsys, tmp_path, monkeypatch):
    monkeypatch.delenv("ATTUNE_SCALE_TOKEN", raising=False)
    spool = tmp_path / "spool.jsonl"
    base = ["--serial", "/dev/null", "--server", "http://127.0.0.1:9", "--spool", str(spool)]
    assert run_bridge([*base, "--session", "1"]) == EXIT_USAGE
    assert "scale token" in capsys.readouterr().err
    ScaleSpool(spool, session_id=7).close()
    assert run_bridge([*base, "--session", "1", "--token", "t"]) == EXIT_USAGE
    assert "session 7" in capsys.readouterr().err


def test_a_serial_path_that_does_not_exist_is_a_usage_error(tmp_path, capsys):
    missing = tmp_path / "no-such-tty"
    where = ["--serial", str(missing), "--server", "http://127.0.0.1:9", "--session", "1"]
    code = run_bridge([*where, "--token", "t", "--spool", str(tmp_path / "s.jsonl")])
    assert code == EXIT_USAGE
    err = capsys.readouterr().err
    assert f"--serial {missing}: no such device" in err and "Traceback" not in err
    assert not (tmp_path / "s.jsonl").exists()  # nothing left behind by a mistyped path


def test_a_serial_port_that_exists_but_cannot_open_exits_1(tmp_path, caplog):
    # /dev/null is there but is no serial line: the port fails, not the arguments.
    where = ["--serial", "/dev/null", "--server", "http://127.0.0.1:9", "--session", "1"]
    code = run_bridge([*where, "--token", "t", "--spool", str(tmp_path / "s.jsonl")])
    assert code == EXIT_SERIAL
    assert "cannot open the balance's serial port" in caplog.text


def test_the_token_can_come_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ATTUNE_SCALE_TOKEN", "from-env")
    parser = argparse.ArgumentParser()
    add_bridge_arguments(parser)
    args = parser.parse_args(["--serial", "x", "--server", "http://h", "--session", "1"])
    assert args.token == "from-env"
    assert os.environ["ATTUNE_SCALE_TOKEN"] == "from-env"


def test_a_session_that_does_not_exist_stops_the_bridge(clinic_factory, scale, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="attune.scale")
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        args = arguments(path, clinic.url, 999, session["scale_token"], tmp_path / "s")
        running = Running(lambda stop: bridge_main(args, stop=stop))
        wait_for(lambda: "baseline set" in caplog.text, what="the baseline")
        simulator.drop()
        assert running.exit_code() == EXIT_REFUSED
    # A missing session answers as a wrong token does (issue 9: ids are not discoverable).
    assert "HTTP 403" in caplog.text and "this is not session 999's scale token" in caplog.text


def test_health_reaches_the_dashboard(clinic_factory, scale, tmp_path):
    simulator, path = scale
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid = session["id"]

        def latest() -> dict:
            return clinic.client.get(f"/api/sessions/{sid}").json()["scale_health"] or {}

        args = arguments(path, clinic.url, sid, session["scale_token"], tmp_path / "s")
        bridge = open_bridge(args)
        bridge.settings = dataclasses.replace(bridge.settings, silent_seconds=0.2)
        running = Running(bridge.run)
        settled(bridge, simulator)
        step(bridge, lambda: simulator.drop(2), "counted")
        wait_for(lambda: latest().get("status") == "ok", what="an ok report")
        simulator.stop()
        wait_for(lambda: latest().get("status") == "error", what="the silence reported")
        report = latest()
        assert any("scale silent" in p for p in report["problems"])
        assert report["last_reading_grams"] == pytest.approx(12.4, abs=0.2)
        assert report["spool"] == 0
        simulator.start()
        wait_for(lambda: latest().get("status") == "ok", what="the recovery reported")
        assert running.finish() == EXIT_OK
        bridge.close()
        assert latest()["problems"] == ["scale bridge stopped"]
