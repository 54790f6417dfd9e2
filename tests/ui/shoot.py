"""Screenshots of every page at laptop and tablet size, to look at before calling the UI done.

    /tmp/venv/bin/python tests/ui/shoot.py [/tmp/ui-shots]

Starts its own server over a fresh SQLite database, makes a clinic's worth of data through the
API (patients, finished sessions with surveys, one session running), and saves full-page PNGs.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from harness import (
    CHROMIUM_ARGS,
    LAPTOP,
    TABLET,
    LiveServer,
    add_clinician,
    add_patient,
    chromium,
    create_session,
    finished_session,
    play,
    sign_in,
    sqlite_settings,
)
from playwright.sync_api import sync_playwright

from app.migrate import upgrade


def make_data(server: LiveServer) -> dict[str, str]:
    """Routes worth a picture, by name."""
    api = server.client()
    cohort = [("P-0101", "extrovert"), ("P-0102", "extrovert"), ("P-0103", "introvert"),
              ("P-0104", "introvert"), ("P-0105", "extrovert")]  # fmt: skip
    patients = [add_patient(api, code, personality) for code, personality in cohort]
    for i, patient in enumerate(patients):
        finished_session(api, patient["id"], seed=40 + i, minutes=10)
    history = patients[0]
    finished_session(api, history["id"], seed=50, minutes=10)
    finished_session(api, history["id"], seed=51, minutes=10)
    no_survey = finished_session(api, patients[1]["id"], seed=52, minutes=6, survey=False)
    running = create_session(
        api, patients[2]["id"], settings={"session_minutes": 15, "window_seconds": 30, "seed": 9}
    )
    play(api, running, until=330, seed=9)
    api.post(f"/api/sessions/{running['id']}/notes", json={"text": "Patient tired after 5 min"})
    api.post(
        f"/api/sessions/{running['id']}/scale-health",
        json={"status": "warning", "problems": ["scale silent for 12 s"], "spool": 2,
              "last_reading_grams": 412.5, "seconds_since_reading": 12},
        headers={"Authorization": f"Bearer {running['scale_token']}"},
    )  # fmt: skip
    fresh = add_patient(api, "P-0199", None)
    with_survey = api.get(f"/api/sessions?patient_id={patients[3]['id']}").json()["items"][0]
    return {
        "overview": "/",
        "patients": "/patients",
        "patient-history": f"/patients/{history['id']}",
        "patient-intake": f"/patients/{fresh['id']}",
        "new-session": f"/sessions/new?patient={patients[0]['id']}",
        "new-session-blank": "/sessions/new",
        "new-session-no-intake": f"/sessions/new?patient={fresh['id']}",
        "overview-filtered": "/?status=finished",
        "live-running": f"/sessions/{running['id']}",
        "live-survey-form": f"/sessions/{no_survey['id']}",
        "live-with-cross": f"/sessions/{with_survey['id']}",
        "study": "/study",
    }


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        database = Path(tmp) / "attune.db"
        upgrade(f"sqlite:///{database}")
        settings = sqlite_settings(database, Path(tmp))
        add_clinician(settings)
        server = LiveServer(settings, Path(tmp) / "server.log")
        server.start()
        try:
            routes = make_data(server)
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path=chromium(), args=CHROMIUM_ARGS)
                for size, viewport in (("laptop", LAPTOP), ("tablet", TABLET)):
                    page = browser.new_context(viewport=viewport, base_url=server.url).new_page()
                    page.on("console", lambda m: m.type == "error" and print("console:", m.text))
                    page.route("**/api/**", lambda route: route.abort())
                    page.goto("/")
                    page.get_by_text("The server cannot be reached").wait_for()
                    page.screenshot(path=out / f"{size}-unreachable.png")
                    page.unroute("**/api/**")
                    page.reload()
                    page.get_by_label("Username").wait_for()
                    page.screenshot(path=out / f"{size}-sign-in.png")
                    sign_in(page)
                    for name, route in routes.items():
                        page.goto(f"/#{route}")
                        page.wait_for_timeout(1500)  # data, plotly.js and the charts
                        page.screenshot(path=out / f"{size}-{name}.png", full_page=True)
                        if name == "live-running":
                            page.screenshot(path=out / f"{size}-{name}-first-screen.png")
                    # The researcher's options, opened.
                    page.goto(f"/#{routes['new-session']}")
                    page.get_by_text("Advanced settings").click()
                    page.screenshot(path=out / f"{size}-new-session-advanced.png", full_page=True)
                    # The tokens, shown once after creating a session.
                    page.goto(f"/#{routes['new-session']}")
                    page.get_by_role("button", name="Create session").click()
                    page.get_by_text("Shown only now").wait_for()
                    page.screenshot(path=out / f"{size}-new-session-tokens.png", full_page=True)
                    page.context.close()
                browser.close()
        finally:
            server.stop()
    print(f"screenshots in {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/ui-shots"))
