"""The issue's own trial: each bridge run under faketime, its computer's clock 10 minutes off.

Once, 10 pencils counted by the scale bridge were 0 on the server (refused as in the future
or before the start, and dropped). libfaketime moves the wall clock of the whole bridge
process (every library in it), not only the clock a test hands the bridge; the monotonic
clock runs true, as on a computer whose clock was merely set wrong.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from device_helpers import wait_for
from test_mocap_bridge import proxemics_session, staring

from app.devices.mocap.frames import write_frames

# The library itself, preloaded: the `faketime` program would stand between the test and the
# bridge (its own process, which passes on no signal).
LIBFAKETIME = next(iter(sorted(Path("/usr/lib").glob("*/faketime/libfaketimeMT.so.1"))), None)
pytestmark = pytest.mark.skipif(LIBFAKETIME is None, reason="needs Debian's faketime (.ci/run)")
REPO = Path(__file__).resolve().parents[2]
SKEWS = pytest.mark.parametrize("skew", ["+10m", "-10m"], ids=["10-min-ahead", "10-min-behind"])


def skewed(skew: str, program: str, *argv: str) -> subprocess.Popen:
    """``python -m <program> ...`` with its wall clock ``skew`` off."""
    env = {**os.environ, "LD_PRELOAD": str(LIBFAKETIME), "FAKETIME": skew}
    env["FAKETIME_DONT_FAKE_MONOTONIC"] = "1"
    command = [sys.executable, "-m", program]
    return subprocess.Popen(
        [*command, *argv], cwd=REPO, env=env, stderr=subprocess.PIPE, text=True
    )  # fmt: skip


def said_offset(log: str) -> float:
    """How far off the bridge says its computer's clock is, from its log."""
    found = re.search(r"this computer's clock is ([-+][\d.]+) s off", log)
    assert found, log
    return float(found.group(1))


@SKEWS
def test_a_scale_bridge_whose_clock_is_10_minutes_off_counts_every_pencil(
    clinic_factory, scale, tmp_path, skew
):
    simulator, path = scale
    spool = tmp_path / "spool.jsonl"
    with clinic_factory() as clinic:
        session = clinic.new_session()
        sid = session["id"]
        process = skewed(
            skew, "app.devices.scale.cli", "bridge", "--serial", path,
            "--server", clinic_factory.url, "--session", str(sid),
            f"--token={session['scale_token']}", "--spool", str(spool),
            "--poll", "0.01", "--hold-seconds", "0",
        )  # fmt: skip
        try:

            def settled() -> bool:
                lines = spool.read_text().splitlines() if spool.exists() else []
                return any(json.loads(line).get("baseline_grams") is not None for line in lines)

            wait_for(settled, what="the bridge to settle on the empty bin")
            for n in range(1, 11):
                simulator.drop()
                wait_for(lambda n=n: clinic.total(sid) == n, what=f"pencil {n} on the server")
            held = clinic.client.get(f"/api/sessions/{sid}/held-events").json()
        finally:
            process.send_signal(signal.SIGTERM)
            _, log = process.communicate(timeout=30)
    assert process.returncode == 0, log
    assert held == []
    assert said_offset(log) == pytest.approx(600 if skew == "+10m" else -600, abs=5)


@SKEWS
def test_a_mocap_bridge_whose_clock_is_10_minutes_off_loses_no_frame(
    clinic_factory, tmp_path, skew
):
    frames, health = tmp_path / "frames.jsonl", tmp_path / "health.json"
    write_frames(frames, staring(0.0, 2.0))
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, clock="live")
        process = skewed(
            skew, "app.devices.mocap.cli", "--replay", str(frames), "--speed", "0",
            "--server", clinic_factory.url, "--session", str(session["id"]),
            f"--token={session['mocap_token']}",
            "--spool", str(tmp_path / "spool.jsonl"), "--health-file", str(health),
        )  # fmt: skip
        _, log = process.communicate(timeout=60)
        held = clinic.client.get(f"/api/sessions/{session['id']}/held-events").json()
    assert process.returncode == 0, log
    server = json.loads(health.read_text())["server"]
    assert server["samples_accepted"] == 120 and server["samples_rejected"] == 0, server
    assert held == []
    assert said_offset(log) == pytest.approx(600 if skew == "+10m" else -600, abs=5)
