"""The real server in a background thread, its log in a file, and data made through the API."""

from __future__ import annotations

import contextlib
import logging
import shutil
import signal
import socket
import subprocess
import tarfile
import tempfile
import threading
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import uvicorn
from playwright.sync_api import Page, expect
from sse_starlette.sse import AppStatus

from app.accounts.service import create_clinician
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.db import make_engine, make_sessionmaker
from app.demo import play_session
from app.main import create_app
from app.settings import Settings
from app.simulation.cohorts import builtin_cohort

HOST = "127.0.0.1"
USERNAME = "clara"
PASSWORD = "correct-horse-battery"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
LAPTOP = {"width": 1366, "height": 768}
TABLET = {"width": 768, "height": 1024}
SERVER_LOGGERS = ("uvicorn", "attune", "sqlalchemy.pool")
# How long a posted event may take to reach the page. Event to page is usually 0.4 s, but up
# to 3.4 s was seen here (also on the code before the shared feed): under investigation.
STREAM_TIMEOUT_MS = 10_000
# axe-core from the npm registry, fetched once per machine (not shipped: 700 kB of vendor code).
AXE_PACKAGE = "axe-core@4"
AXE_CACHE = Path(tempfile.gettempdir()) / "attune-axe-core-4"
# What a person would be stopped by; "moderate" and "minor" are best practice, not barriers.
AXE_BLOCKING = ("serious", "critical")


def chromium() -> str:
    """Debian's Chromium: `playwright install` cannot download here."""
    found = shutil.which("chromium") or "/usr/bin/chromium"
    return found


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def sqlite_settings(database: Path, data_dir: Path) -> Settings:
    """Settings for a migrated SQLite file, as the tests' own Settings are built."""
    return Settings(
        _env_file=None,
        database_url=f"sqlite:///{database}",
        data_dir=data_dir,
        cookie_secure=False,
        live_tick_seconds=0.2,
    )


def add_clinician(
    settings: Settings, username: str = USERNAME, password: str = PASSWORD, role: str = "clinician"
) -> None:
    engine = make_engine(settings.resolved_database_url)
    try:
        with make_sessionmaker(engine)() as db, db.begin():
            create_clinician(db, username=username, password=password, role=role)
    finally:
        engine.dispose()


@dataclass
class LiveServer:
    """uvicorn serving create_app(settings) on a loopback port; stop() and start() again."""

    settings: Settings
    log_path: Path
    port: int = field(default_factory=free_port)
    _server: uvicorn.Server | None = None
    _thread: threading.Thread | None = None
    _handler: logging.Handler | None = None

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}"

    def start(self) -> None:
        self._handler = logging.FileHandler(self.log_path, encoding="utf-8")
        self._handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s %(message)s")
        )
        for name in SERVER_LOGGERS[:2]:
            logger = logging.getLogger(name)
            logger.addHandler(self._handler)
            logger.setLevel(logging.INFO)
        config = uvicorn.Config(
            create_app(self.settings),
            host=HOST,
            port=self.port,
            log_config=None,
            log_level="info",
            access_log=True,
            # An open event stream would otherwise hold a stop (or a restart) for ever.
            timeout_graceful_shutdown=1,
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 20
        while True:
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise RuntimeError(f"the server did not start on {self.url}; see {self.log_path}")
            time.sleep(0.03)

    def stop(self) -> None:
        """Stop as on SIGTERM: sse-starlette ends the open event streams, uvicorn drains."""
        if self._server is not None:
            self._server.handle_exit(signal.SIGTERM, None)
        if self._thread is not None:
            self._thread.join(timeout=10)
        # sse-starlette's flag is process-wide; the next server here must stream again.
        AppStatus.should_exit = False
        if self._handler is not None:
            for name in SERVER_LOGGERS[:2]:
                logging.getLogger(name).removeHandler(self._handler)
            self._handler.close()
        self._server = self._thread = self._handler = None

    def log(self) -> str:
        return self.log_path.read_text(encoding="utf-8") if self.log_path.exists() else ""

    def client(self, username: str = USERNAME, password: str = PASSWORD) -> httpx.Client:
        """An API client signed in as the clinician (a bearer token, as scripts use it)."""
        client = httpx.Client(base_url=self.url, timeout=10)
        answer = client.post("/api/auth/token", data={"username": username, "password": password})
        answer.raise_for_status()
        client.headers["Authorization"] = f"Bearer {answer.json()['access_token']}"
        return client


# --- data made through the API, as a clinic would make it ---------------------------------------

EPI = {"extrovert": {"E": 19, "N": 8, "L": 2}, "introvert": {"E": 5, "N": 8, "L": 2}}


def add_patient(client: httpx.Client, code: str, personality: str | None = "extrovert") -> dict:
    answer = client.post("/api/patients", json={"code": code, "birth_year": 1950})
    answer.raise_for_status()
    patient = answer.json()
    if personality:
        client.post(
            f"/api/patients/{patient['id']}/intake",
            json={"instrument": "epi", "scores": EPI[personality]},
        ).raise_for_status()
    return patient


def create_session(client: httpx.Client, patient_id: int, **overrides: Any) -> dict:
    body = {
        "patient_id": patient_id,
        "protocol": "tapus-exp1",
        "learner": "thompson",
        "clock": "simulated",
        "settings": {"session_minutes": 3, "window_seconds": 30, "seed": 11},
    }
    body.update(overrides)
    answer = client.post("/api/sessions", json=body)
    answer.raise_for_status()
    return answer.json()


def finished_session(
    client: httpx.Client, patient_id: int, *, seed: int = 1, minutes: float = 3, survey: bool = True
) -> dict:
    """A simulated patient does a whole session through the API; then states a preference."""
    session = create_session(
        client,
        patient_id,
        settings={"session_minutes": minutes, "window_seconds": 30, "seed": seed},
    )
    space = get_protocol(session["protocol"]).space(session["personality"])
    patient = builtin_cohort("tapus2008").sample(generator(np.random.SeedSequence([seed])))
    start = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)
    play_session(client, session, patient, rng=generator(seed), speed=0, start=start)
    if survey:
        client.post(
            f"/api/sessions/{session['id']}/survey",
            json={"preferred": space.as_dict(patient.preference(space)), "ratings": {"calm": 6}},
        ).raise_for_status()
    return client.get(f"/api/sessions/{session['id']}").json()


def finished_proxemics_session(
    client: httpx.Client, patient_id: int, participant: Any, *, seed: int = 1, minutes: float = 1
) -> dict:
    """A simulated participant plays a mitsunaga-proxemics session through the mocap bridge;
    then states their preferences and acceptable intervals (Mitsunaga 2008 Sec. III-C-4)."""
    from app.devices.closed_loop.proxemics import ProxemicsLoop
    from app.simulation.proxemics_participant import Performer

    session = create_session(
        client,
        patient_id,
        protocol="mitsunaga-proxemics",
        learner="pgrl",
        settings={"session_minutes": minutes, "seed": seed},
    )
    performer = Performer(participant, generator(np.random.SeedSequence([seed, 2])))
    ProxemicsLoop(
        client=client,
        session_id=session["id"],
        mocap_token=session["mocap_token"],
        perform=performer.frames,
        speed=0,
        start=datetime(2025, 3, 3, 9, 0, tzinfo=UTC),
    ).run()
    client.post(
        f"/api/sessions/{session['id']}/survey",
        json={"preferred": participant.preferred, "acceptable": participant.acceptable},
    ).raise_for_status()
    return client.get(f"/api/sessions/{session['id']}").json()


def running_session(api, code: str = "P-RUN") -> tuple[dict, datetime]:
    patient = add_patient(api, code, "extrovert")
    session = create_session(api, patient["id"])
    start = datetime.now().astimezone().replace(microsecond=0)
    answer = api.post(f"/api/sessions/{session['id']}/start", json={"at": start.isoformat()})
    assert answer.status_code == 200, answer.text
    return session, start


def post_exercises(api, session: dict, start: datetime, *seconds: float) -> None:
    events = [
        {"id": f"x-{s}", "occurred_at": (start + timedelta(seconds=s)).isoformat()} for s in seconds
    ]
    answer = api.post(
        f"/api/sessions/{session['id']}/exercise-events",
        json={"events": events},
        headers={"Authorization": f"Bearer {session['scale_token']}"},
    )
    assert answer.status_code == 200, answer.text


def play(client: httpx.Client, session: dict, *, until: float, seed: int = 1) -> datetime:
    """Start a simulated session and let a simulated patient exercise ``until`` session seconds;
    returns the start. Like the demo's play_session, but it can stop halfway."""
    sid = session["id"]
    scale = {"Authorization": f"Bearer {session['scale_token']}"}
    space = get_protocol(session["protocol"]).space(session["personality"])
    patient = builtin_cohort("tapus2008").sample(generator(np.random.SeedSequence([seed])))
    rng = generator(seed)
    start = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)
    client.post(f"/api/sessions/{sid}/start", json={"at": start.isoformat()}).raise_for_status()
    window = session["settings"]["window_seconds"]
    t, changed_at, version, pencils = 0.0, -1e9, None, 0
    while t < until:
        now = client.get(f"/api/sessions/{sid}").json()
        if version is not None and now["behaviour_version"] != version:
            changed_at = t
        version = now["behaviour_version"]
        behaviour = tuple(p["level"] for p in now["behaviour"])
        end = min(t + window, until)
        count = patient.exercises(space, behaviour, t, end, changed_at, rng)
        events = []
        for moment in np.sort(rng.uniform(t, end, size=count)):
            pencils += 1
            occurred = start + timedelta(seconds=float(moment))
            events.append({"id": f"p-{sid}-{pencils}", "occurred_at": occurred.isoformat()})
        if events:
            client.post(
                f"/api/sessions/{sid}/exercise-events", json={"events": events}, headers=scale
            ).raise_for_status()
        client.post(
            f"/api/sessions/{sid}/clock", json={"now": (start + timedelta(seconds=end)).isoformat()}
        ).raise_for_status()
        t = end
    return start


def report_devices(
    client: httpx.Client, session: dict, *, robot: bool = True, scale: bool = True
) -> None:
    """The robot and the scale bridge report in, as they do every few seconds, with the tokens
    the session was created with: GET /api/sessions/{id} calls them ready for 15 s."""
    sid = session["id"]
    if robot:
        version = client.get(f"/api/sessions/{sid}").json()["behaviour_version"]
        client.post(
            f"/api/sessions/{sid}/robot-status",
            json={"command_version": version, "healthy": True, "detail": None},
            headers={"Authorization": f"Bearer {session['robot_token']}"},
        ).raise_for_status()
    if scale:
        client.post(
            f"/api/sessions/{sid}/scale-health",
            json={"status": "ok"},
            headers={"Authorization": f"Bearer {session['scale_token']}"},
        ).raise_for_status()


# --- the browser ----------------------------------------------------------------------------------


def sign_in(
    page: Page, username: str = USERNAME, password: str = PASSWORD, lands_on: str = "Sessions"
) -> None:
    page.goto("/")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name=lands_on, exact=True)).to_be_visible()


def open_advanced(page: Page) -> None:
    """Open the new-session page's advanced settings (learner, window, gate, clock, seed)."""
    page.get_by_text("Advanced settings").click()
    expect(page.get_by_label("Learner")).to_be_visible()


def unlabelled(page: Page) -> list[str]:
    """Form controls on the page without an accessible name (label, aria-label or -labelledby)."""
    return page.evaluate(
        """() => [...document.querySelectorAll('input, select, textarea')]
            .filter(el => el.type !== 'hidden' && el.offsetParent !== null)
            .filter(el => !(el.labels && el.labels.length) && !el.getAttribute('aria-label')
                          && !el.getAttribute('aria-labelledby'))
            .map(el => el.outerHTML.slice(0, 120))"""
    )


def overflowing(page: Page) -> int:
    """How many pixels the page is wider than the window (0: no sideways scrolling)."""
    return page.evaluate("document.documentElement.scrollWidth - window.innerWidth")


# --- accessibility: axe-core ----------------------------------------------------------------------


def axe_source() -> str:
    """axe.min.js, from `npm pack axe-core@4` the first time; fails loudly if npm cannot get it."""
    script = AXE_CACHE / "axe.min.js"
    if script.exists():
        return script.read_text(encoding="utf-8")
    AXE_CACHE.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=AXE_CACHE.parent) as tmp:
        try:
            packed = subprocess.run(
                ["npm", "pack", AXE_PACKAGE, "--pack-destination", tmp, "--silent"],
                capture_output=True,
                text=True,
                timeout=180,
                check=True,
            )
        except (OSError, subprocess.SubprocessError) as exc:
            detail = getattr(exc, "stderr", "") or exc
            raise RuntimeError(
                f"the accessibility tests need {AXE_PACKAGE} from the npm registry, and "
                f"`npm pack {AXE_PACKAGE}` failed: {detail}"
            ) from exc
        tarball = Path(tmp) / packed.stdout.strip().splitlines()[-1]
        with tarfile.open(tarball) as archive:
            member = archive.extractfile("package/axe.min.js")
            assert member is not None, f"{tarball.name} has no package/axe.min.js"
            source = member.read().decode("utf-8")
        staged = Path(tmp) / "axe.min.js"
        staged.write_text(source, encoding="utf-8")
        AXE_CACHE.mkdir(exist_ok=True)
        staged.replace(script)  # atomic: parallel runs never read half a file
    return source


def axe_violations(page: Page) -> list[dict]:
    """axe-core's violations on the page as it is now (WCAG 2.x A and AA, and best practice)."""
    if not page.evaluate("typeof window.axe === 'object'"):
        # Evaluated, not a <script> tag: the dashboard's CSP refuses inline scripts.
        page.evaluate(axe_source())
    return page.evaluate(
        """async () => (await axe.run(document, {resultTypes: ['violations']})).violations
            .map(v => ({id: v.id, impact: v.impact, help: v.help,
                        nodes: v.nodes.map(n => n.target.join(' ') + ': ' + n.failureSummary)}))"""
    )


def assert_accessible(page: Page) -> None:
    """Fail on any serious or critical axe-core violation, naming the rule and the elements."""
    blocking = [v for v in axe_violations(page) if v["impact"] in AXE_BLOCKING]
    report = "\n".join(
        f"- {v['id']} ({v['impact']}): {v['help']}\n    " + "\n    ".join(v["nodes"][:5])
        for v in blocking
    )
    assert not blocking, f"axe-core found on {page.url}:\n{report}"
