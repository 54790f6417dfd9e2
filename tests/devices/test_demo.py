"""`attune demo` waits for its first viewer: a newcomer watches the session from its start."""

from __future__ import annotations

import re
import threading

import httpx
import pytest
from device_helpers import demo_settings, wait_for

from app.demo import PASSWORD, USERNAME, run_demo


def test_the_demo_session_starts_when_someone_opens_it_on_the_dashboard(tmp_path):
    settings = demo_settings(tmp_path)
    said: list[str] = []
    codes: list[int] = []
    demo = threading.Thread(
        target=lambda: codes.append(
            run_demo(
                settings=settings,
                host="127.0.0.1",
                port=0,
                speed=0,
                seed=4,
                learner="thompson",
                keep_serving=False,
                wait_for_viewer=True,
                say=said.append,
            )
        ),
        daemon=True,
    )
    demo.start()
    link = wait_for(
        lambda: next(
            (m for t in said if (m := re.search(r"open (\S+)/#/sessions/(\d+)", t))), None
        ),
        timeout=60,
        what="the demo's link",
    )
    url, session_id = link.group(1), link.group(2)
    with httpx.Client(base_url=url, timeout=10) as client:
        token = client.post("/api/auth/token", data={"username": USERNAME, "password": PASSWORD})
        client.headers["Authorization"] = f"Bearer {token.json()['access_token']}"
        # Nobody has opened it: it has not started, whatever the time.
        assert client.get(f"/api/sessions/{session_id}").json()["status"] == "created"
        assert not any("someone is watching" in t for t in said)
        with client.stream("GET", f"/api/sessions/{session_id}/stream") as stream:
            assert stream.status_code == 200  # the live page's event stream: a viewer
    demo.join(timeout=120)
    assert codes == [0]
    assert any("someone is watching: the simulated patient starts" in t for t in said)
    assert any(re.search(r"Session \d+ finished", t) for t in said)
    total = re.search(
        r"Pencils in the simulated bin: (\d+); counted by the server: (\d+)", said[-1]
    )
    assert total and total.group(1) == total.group(2) != "0"


def test_the_demos_help_says_it_waits_for_a_viewer(capsys):
    from app.cli import main

    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "waits until someone opens it on the dashboard" in help_text
    assert "Pause, Resume, Stop and Abort" in help_text
