"""The Approach API: background runs with progress, their figures, and a patient's own radii."""

import time

import pytest
from conftest import at

GRID = {"experiment": "grid", "scenario": "S3", "agents": 3, "steps": 300, "seed": 2}


def finished(client, headers, run_id, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        run = client.get(f"/api/approach/runs/{run_id}", headers=headers).json()
        if run["status"] != "running":
            return run
        time.sleep(0.1)
    raise AssertionError(f"run {run_id} still running after {timeout} s")


def test_a_grid_run_in_the_background_lists_and_serves_its_figures(client, alice, bob):
    response = client.post("/api/approach/runs", headers=alice, json=GRID)
    assert response.status_code == 202, response.text
    run = response.json()
    assert run["status"] == "running" and run["spec"]["scenario"] == "S3"
    done = finished(client, alice, run["id"])
    assert done["status"] == "finished" and done["progress"] == 1.0
    assert set(done["figures"]) == {"max_q", "q_actions", "ping"}
    figure = client.get(
        f"/api/approach/runs/{run['id']}/figures/{done['figures']['ping']}", headers=bob
    )
    assert figure.status_code == 200 and figure.content[:4] == b"\x89PNG"
    assert [r["id"] for r in client.get("/api/approach/runs", headers=bob).json()] == [run["id"]]
    missing = client.get(f"/api/approach/runs/{run['id']}/figures/run.json", headers=alice)
    assert missing.status_code == 404


def test_one_run_at_a_time(client, alice, app):
    first = client.post("/api/approach/runs", headers=alice, json={**GRID, "steps": 3000})
    second = client.post("/api/approach/runs", headers=alice, json=GRID)
    assert second.status_code == 409 and "still running" in second.json()["detail"]
    finished(client, alice, first.json()["id"])


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"experiment": "grid"}, "needs a scenario"),
        ({"experiment": "train"}, "needs an env"),
        ({**GRID, "agents": 0}, "Agents must be at least 1 (got 0)"),
        ({**GRID, "scenario": "S4"}, "S1"),
        ({"experiment": "dance"}, "grid"),
    ],
)
def test_bad_runs_are_refused_with_a_message(client, alice, body, message):
    response = client.post("/api/approach/runs", headers=alice, json=body)
    assert response.status_code == 422 and message in response.text
    assert client.get("/api/approach/runs", headers=alice).json() == []


def test_runs_need_a_sign_in(client):
    assert client.get("/api/approach/runs").status_code == 401


def test_a_patients_approach_takes_the_distance_their_sessions_settled_on(
    client, alice, bob, running
):
    patient = running.created["patient_id"]
    before = client.get(f"/api/approach/patients/{patient}", headers=alice).json()
    assert before["session_id"] is None
    refused = client.post(f"/api/approach/patients/{patient}/runs", headers=alice, json={})
    assert refused.status_code == 422 and "no finished session" in refused.json()["detail"]

    stopped = running.control("stop", at=at(90))
    distance = next(p["value"] for p in stopped["behaviour"] if p["name"] == "distance")
    plan = client.get(f"/api/approach/patients/{patient}", headers=alice).json()
    assert plan["distance_m"] == distance and plan["session_id"] == running.id
    assert plan["radii"]["uncomfortable_radius"] == pytest.approx(distance / 0.05)
    assert plan["radii"]["target_radius"] == pytest.approx(distance / 0.05 + 10)
    assert client.get(f"/api/approach/patients/{patient}", headers=bob).status_code == 404

    response = client.post(
        f"/api/approach/patients/{patient}/runs",
        headers=alice,
        json={"agents": 2, "episodes": 2, "episode_steps": 60, "seed": 1},
    )
    assert response.status_code == 202, response.text
    done = finished(client, alice, response.json()["id"])
    assert done["status"] == "finished", done["error"]
    assert done["spec"]["radii"] == plan["radii"] and done["patient"]["distance_m"] == distance
    assert 0 <= done["summary"]["compliance"] <= 1 and "compliance" in done["figures"]
    # Another clinician's patient's plan is not theirs to see.
    assert client.get("/api/approach/runs", headers=bob).json() == []
    assert client.get(f"/api/approach/runs/{done['id']}", headers=bob).status_code == 404


def test_two_workers_sharing_the_data_dir_see_the_same_runs(client, alice, settings):
    """A run started by one worker shows as running in another, which refuses a second."""
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(settings)) as other:
        first = client.post("/api/approach/runs", headers=alice, json={**GRID, "steps": 3000})
        run_id = first.json()["id"]
        seen = other.get(f"/api/approach/runs/{run_id}", headers=alice).json()
        assert seen["status"] in ("running", "finished")  # never "interrupted"
        if seen["status"] == "running":
            refused = other.post("/api/approach/runs", headers=alice, json=GRID)
            assert refused.status_code == 409
            assert f"approach run {run_id} is still running" in refused.json()["detail"]
        done = finished(other, alice, run_id)
        assert done["status"] == "finished" and done["progress"] == 1.0
        # Once it finished, the other worker may start the next one.
        second = other.post("/api/approach/runs", headers=alice, json=GRID)
        assert second.status_code == 202
        assert finished(client, alice, second.json()["id"])["status"] == "finished"


def test_a_run_shows_interrupted_only_once_its_process_is_gone(client, alice, settings):
    import json
    import subprocess
    import sys

    from app.approach.runs import this_process

    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        check=True,
        capture_output=True,
        text=True,
    )
    owners = {
        1: this_process(),  # this very process: still running
        2: {**this_process(), "pid": int(gone.stdout)},  # a process that ended
        3: {**this_process(), "started": "1"},  # our pid, but reused: another start time
    }
    for run_id, owner in owners.items():
        folder = settings.data_dir / "approach" / str(run_id)
        folder.mkdir(parents=True)
        run = {
            "id": run_id,
            "status": "running",
            "progress": 0.5,
            "spec": GRID,
            "patient": None,
            "clinician_id": 1,
            "figures": {},
            "owner": owner,
        }
        (folder / "run.json").write_text(json.dumps(run))
    runs = {r["id"]: r["status"] for r in client.get("/api/approach/runs", headers=alice).json()}
    assert runs == {1: "running", 2: "interrupted", 3: "interrupted"}
