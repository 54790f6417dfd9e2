"""PostgreSQL stopped under load: requests answer 503 with Retry-After, the scale bridge keeps
its pencils in the spool and says so, and once the database is back every acknowledged event
is there exactly once and the streams resume where they stopped.

The database is a private PostgreSQL (tests/private_postgres.py): stopping the shared one
would break every other test running meanwhile.
"""

from __future__ import annotations

import argparse
import threading
import time
from collections import Counter
from collections.abc import Iterator

import httpx
import pytest
from private_postgres import PrivatePostgres, private_postgres
from servers import add_clinician, live_session, sign_in
from sqlalchemy import create_engine, text
from workers import Follower, Served, attune_serve, wait_for

from app.db import utcnow
from app.devices.common.poster import classify
from app.devices.scale.bridge import ScaleBridge
from app.devices.scale.cli import add_bridge_arguments, open_bridge
from app.devices.scale.poster import ExercisePoster
from app.devices.scale.simulator import ScaleSimulator
from app.migrate import upgrade

WAIT = 120.0  # generous: two cores shared by many
LOADED_SESSIONS = 3


@pytest.fixture
def database() -> Iterator[PrivatePostgres]:
    with private_postgres() as server:
        upgrade(server.url)
        add_clinician(server.url)
        yield server


class Load(threading.Thread):
    """One session's stream of single pencils through the bridge's poster, each sent again
    until answered (as a bridge does): what the server acknowledged, and its 503s."""

    def __init__(self, url: str, session_id: int, token: str) -> None:
        super().__init__(daemon=True)
        self.poster = ExercisePoster(url, session_id, token, timeout=10)
        self.session_id = session_id
        self.acknowledged: list[str] = []
        self.retry_after: list[str | None] = []  # each 503's Retry-After
        self.stopping = threading.Event()

    def run(self) -> None:
        n = 0
        while not self.stopping.is_set():
            event = {"id": f"s{self.session_id}-{n}", "occurred_at": utcnow().isoformat()}
            while True:  # the same event until it is answered
                answer = self.poster.send(
                    self.poster.events_url, {"events": [{**event, "count": 1}]}
                )
                if isinstance(answer, httpx.Response) and classify(answer) is None:
                    [result] = answer.json()["results"]
                    assert result["status"] in ("accepted", "duplicate"), result
                    self.acknowledged.append(event["id"])
                    break
                if isinstance(answer, httpx.Response) and answer.status_code == 503:
                    self.retry_after.append(answer.headers.get("retry-after"))
                time.sleep(0.2)
            n += 1
            time.sleep(0.05)
        self.poster.close()


def bridge_on(url: str, session_id: int, token: str, serial: str, spool) -> ScaleBridge:
    parser = argparse.ArgumentParser()
    add_bridge_arguments(parser)
    where = ["--serial", serial, "--server", url, "--session", str(session_id)]
    fast = ["--poll", "0.01", "--hold-seconds", "0", "--retry-seconds", "0.05"]
    args = parser.parse_args([*where, f"--token={token}", "--spool", str(spool), *fast])
    return open_bridge(args)


def counted_keys(url: str) -> dict[int, Counter]:
    """Per session, how many times each idempotency key was counted."""
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            rows = connection.execute(
                text(
                    "SELECT session_id, idempotency_key FROM session_event "
                    "WHERE type = 'exercise_counted'"
                )
            )
            counted: dict[int, Counter] = {}
            for session_id, key in rows:
                counted.setdefault(session_id, Counter())[key] += 1
            return counted
    finally:
        engine.dispose()


def total(client: httpx.Client, clinician: dict, session_id: int) -> int | None:
    answer = client.get(f"/api/sessions/{session_id}", headers=clinician)
    return answer.json()["exercise_total"] if answer.status_code == 200 else None


def test_postgresql_stopped_under_load_loses_no_acknowledged_event(database, scale, tmp_path):
    simulator, serial = scale
    with (
        attune_serve(database.url, tmp_path, workers=2) as served,
        httpx.Client(base_url=served.url, timeout=30) as client,
    ):
        clinician = sign_in(client)
        sessions = [live_session(client, clinician, f"P-{n}") for n in range(LOADED_SESSIONS)]
        loads = [Load(served.url, sid, token) for sid, token in sessions]
        watched = sessions[0][0]
        follower = Follower(f"{served.url}/api/sessions/{watched}/stream", clinician)
        bridged, token = live_session(client, clinician, "P-bridge")
        bridge = bridge_on(served.url, bridged, token, serial, tmp_path / "spool.jsonl")
        stop_bridge = threading.Event()
        bridging = threading.Thread(target=bridge.run, args=(stop_bridge,), daemon=True)
        for thread in (*loads, follower, bridging):
            thread.start()
        try:
            outage(database, served, client, clinician, loads, bridge, simulator, bridged)
            for load in loads:
                load.stopping.set()
            for load in loads:
                load.join(timeout=WAIT)
                assert not load.is_alive(), "a poster never got its last event answered"
            wait_for(lambda: bridge.health()["spool"]["pending"] == 0, WAIT, "the spool to empty")
            wait_for(lambda: bridge.health()["ok"], WAIT, "the bridge to say it is well again")
            assert total(client, clinician, bridged) == bridge.exercises_counted == 5
            # The stream resumes: one more entry, and it has every entry once, in order.
            seq = client.get(f"/api/sessions/{watched}", headers=clinician).json()["last_seq"]
            follower.until = seq + 1
            note = {"text": "after the outage"}
            answer = client.post(f"/api/sessions/{watched}/notes", headers=clinician, json=note)
            assert answer.status_code == 201, answer.text
            follower.join(timeout=WAIT)
            assert not follower.is_alive(), f"the stream stopped at {follower.received[-1:]}"
            answer = client.get(
                f"/api/sessions/{watched}/events", headers=clinician, params={"limit": 5000}
            )
            assert answer.status_code == 200, answer.text
            log = answer.json()
        finally:
            follower.stopping.set()
            stop_bridge.set()
            for load in loads:
                load.stopping.set()
            bridging.join(timeout=30)
            bridge.close()
    assert [int(e["id"]) for e in follower.received] == [e["seq"] for e in log]
    assert follower.entries() == log
    counted = counted_keys(database.url)
    for load in loads:
        keys = counted[load.session_id]
        assert set(keys) == set(load.acknowledged)  # every acknowledged event is there
        assert max(keys.values()) == 1  # once
        assert load.retry_after and all(r is not None for r in load.retry_after)
    assert sum(counted[bridged].values()) == len(counted[bridged])


def outage(
    database: PrivatePostgres,
    served: Served,
    client: httpx.Client,
    clinician: dict,
    loads: list[Load],
    bridge: ScaleBridge,
    simulator: ScaleSimulator,
    bridged: int,
) -> None:
    """Pencils before, during and after a few seconds without the database."""
    wait_for(
        lambda: (
            bridge.counter.baseline is not None
            and abs(bridge.counter.baseline - simulator.net_grams) < 0.5
        ),
        WAIT,
        "the bridge to settle on the bin's weight",
    )
    drop(bridge, simulator, 2)
    wait_for(lambda: total(client, clinician, bridged) == 2, WAIT, "the first pencils")
    wait_for(lambda: all(load.acknowledged for load in loads), WAIT, "the load to run")

    database.stop()
    health = client.get("/api/health")
    assert health.status_code == 503 and health.headers["retry-after"], health.text
    wait_for(lambda: all(load.retry_after for load in loads), WAIT, "503s under the load")
    drop(bridge, simulator, 2)
    wait_for(lambda: bridge.health()["spool"]["pending"] >= 1, WAIT, "the spool to hold them")
    wait_for(
        lambda: "503" in problems(bridge).get("server", ""),
        WAIT,
        "the bridge's health to show the server's 503",
    )

    database.start()
    drop(bridge, simulator, 1)


def drop(bridge: ScaleBridge, simulator: ScaleSimulator, pencils: int) -> None:
    before = bridge.exercises_counted
    for n in range(1, pencils + 1):
        simulator.drop(1)
        wait_for(
            lambda n=n: bridge.exercises_counted >= before + n, WAIT, "the bridge to count a pencil"
        )
    assert bridge.exercises_counted == before + pencils


def problems(bridge: ScaleBridge) -> dict[str, str]:
    health = bridge.health()
    return {p.split(" ", 1)[0]: p for p in health["problems"]}
