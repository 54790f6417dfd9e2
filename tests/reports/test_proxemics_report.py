"""A motion-capture session's report: body signals per behaviour, and what the robot learned
(the mean of the last quarter) against the patient's preference and acceptable range."""

from __future__ import annotations

import math

from report_helpers import at
from test_session_reports import pdf_text

ACCEPTABLE = {
    "intimate_distance": [0.2, 0.4],
    "personal_distance": [0.5, 1.0],
    "social_distance": [0.9, 1.5],
    "gaze_meeting_ratio": [0.0, 0.3],  # the robot keeps about 0.7: outside
    "waiting_time": [0.0, 1.0],
    "motion_speed": [0.8, 1.2],
}
PREFERRED = {
    "intimate_distance": 0.3,
    "personal_distance": 0.7,
    "social_distance": 1.2,
    "gaze_meeting_ratio": 0.2,
    "waiting_time": 0.5,
    "motion_speed": 1.0,
}


def test_the_report_of_a_motion_capture_session(client, alice, make_patient):
    created = client.post(
        "/api/sessions",
        headers=alice,
        json={"patient_id": make_patient(), "protocol": "mitsunaga-proxemics", "learner": "pgrl",
              "clock": "simulated", "settings": {"seed": 2, "session_minutes": 1}},
    )  # fmt: skip
    assert created.status_code == 201, created.text
    session = created.json()
    url = f"/api/sessions/{session['id']}"
    assert client.post(f"{url}/start", headers=alice, json={"at": at(0)}).status_code == 200
    # A patient who stands still and looks at the robot: R = 500 each behaviour.
    pose = {"x": 0.0, "y": 0.0, "heading": 0.0}
    robot = {"x": 1000.0, "y": 0.0, "heading": math.pi}
    samples = [{"t": at(k / 5), "human": pose, "robot": robot} for k in range(5 * 61)]
    posted = client.post(
        f"{url}/pose-samples",
        headers={"Authorization": f"Bearer {session['mocap_token']}"},
        json={"batch_id": "all", "samples": samples},
    )
    assert posted.status_code == 200, posted.text
    survey = {"preferred": PREFERRED, "acceptable": ACCEPTABLE}
    assert client.post(f"{url}/survey", headers=alice, json=survey).status_code == 201
    learned = client.get(f"{url}/timeline", headers=alice).json()["learned"]

    document = client.get(f"{url}/report", headers=alice, params={"format": "json"}).json()
    rows = {r["parameter"]: r for r in document["summary"]["survey_against_learned"]}
    for name, (low, high) in ACCEPTABLE.items():
        assert rows[name]["learned"] == learned[name]
        assert rows[name]["within"] == (low <= learned[name] <= high)
    assert rows["gaze_meeting_ratio"]["within"] is False

    pdf = pdf_text(client.get(f"{url}/report", headers=alice, params={"format": "pdf"}).content)
    assert "Behaviours 6 of 6 scored from motion capture (mean reward 500)" in pdf
    assert "Exercises 0" not in pdf
    assert "Body signals per behaviour" in pdf and "Exercises per window" not in pdf
    outside = [r["title"].lower() for r in rows.values() if not r["within"]]
    assert f"but not for {' and '.join(outside)}" in " ".join(pdf.split())
    gaze = learned["gaze_meeting_ratio"]
    assert f"Gaze-meeting ratio {gaze:.1f} 0.2 0.0 \u2013 0.3 no" in pdf
    html = client.get(f"{url}/report", headers=alice, params={"format": "html"}).text
    assert "Body signals per behaviour" in html and "Acceptable to them" in html
