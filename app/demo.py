"""`attune demo`: a clinic server with a demo clinician, patients and a simulated session.

The session runs through the whole path a clinic's would: a simulated patient drops pencils on
a simulated scale on a pty, the scale bridge posts them, the robot command adapts. So that a
newcomer sees it from its start, the session waits until someone opens it on the dashboard
(its live page follows the session's event stream); then the dashboard's Pause, Resume, Stop
and Abort act on the simulated patient as on a real one.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import re
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.adaptation.learners import LEARNERS, unsupported_reason
from app.adaptation.protocol import PERSONALITIES
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.arguments import (
    CommandError,
    non_negative_float,
    non_negative_int,
    port_or_zero,
    positive_float,
)
from app.devices.common.logs import configure_logging
from app.simulation.cohorts import builtin_cohort
from app.simulation.patient import SimulatedPatient

# The database stack is the demo's, not every `attune` command's: imported where it is used.
# The HTTP client and the closed loop are imported by the functions that run the demo, so
# that declaring the command costs `attune --help` nothing.
if TYPE_CHECKING:
    import httpx

    from app.devices.closed_loop import LoopResult
    from app.settings import Settings

USERNAME = "demo"
PASSWORD = "attune-demo"
PATIENTS = 3
STREAM = re.compile(r"^/api/sessions/(\d+)/stream$")


class Viewers:
    """ASGI middleware that notes the sessions someone has opened on the dashboard.

    The live page follows its session's event stream: a stream answered 200 is a viewer.
    """

    def __init__(self, app: Callable[..., Any]) -> None:
        self.app = app
        self._watched: set[int] = set()
        self._changed = threading.Condition()

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        match = STREAM.match(scope.get("path", "")) if scope["type"] == "http" else None
        if match is None:
            await self.app(scope, receive, send)
            return
        session_id = int(match.group(1))

        async def noting(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start" and message["status"] == 200:
                with self._changed:
                    self._watched.add(session_id)
                    self._changed.notify_all()
            await send(message)

        await self.app(scope, receive, noting)

    def wait_for(self, session_id: int, timeout: float | None = None) -> bool:
        """Block until someone has opened the session; False after ``timeout`` seconds."""
        with self._changed:
            return self._changed.wait_for(lambda: session_id in self._watched, timeout)


def free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def running_server(
    settings: Settings,
    host: str,
    port: int,
    *,
    wrap: Callable[[Any], Any] = lambda app: app,
) -> Iterator[str]:
    """Serve the app (through ``wrap``, an ASGI middleware) in a background thread until the
    block ends."""
    # Imported here: the web app loads when a server runs, not with every `attune` command.
    import httpx
    import uvicorn

    from app.main import create_app

    # log_config=None: uvicorn's own would bind handlers to sys.stdout and sys.stderr as they
    # are now (in a test, captured streams closed after it, which every later server's lines
    # would then hit: "Logging error"). Its records go to the root logger, set up by the
    # command (demo_main) or the test run.
    config = uvicorn.Config(
        wrap(create_app(settings)), host=host, port=port, log_level="warning", log_config=None
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://{host}:{port}"
    deadline = time.monotonic() + 20
    while True:
        with contextlib.suppress(httpx.TransportError):
            if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                break
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError(f"the demo server did not start on {url}")
        time.sleep(0.05)
    try:
        yield url
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def prepare_database(settings: Settings) -> None:
    """A fresh demo database: migrated, with the demo clinician."""
    from app.accounts.service import create_clinician
    from app.db import make_engine, make_sessionmaker
    from app.migrate import upgrade

    path = Path(settings.data_dir) / "demo.db"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)
    upgrade(settings.resolved_database_url)
    engine = make_engine(settings.resolved_database_url)
    with make_sessionmaker(engine)() as db, db.begin():
        create_clinician(db, username=USERNAME, password=PASSWORD, role="clinician")
    engine.dispose()


def sign_in(client: httpx.Client) -> None:
    response = client.post("/api/auth/token", data={"username": USERNAME, "password": PASSWORD})
    response.raise_for_status()
    client.headers["Authorization"] = f"Bearer {response.json()['access_token']}"


def add_patients(client: httpx.Client, seed: int) -> list[tuple[dict, SimulatedPatient]]:
    """Demo patients from the tapus2008 cohort, each with an EPI intake matching them."""
    cohort = builtin_cohort("tapus2008")
    result = []
    for i in range(PATIENTS):
        patient = cohort.sample(generator(np.random.SeedSequence([seed, i])))
        record = client.post(
            "/api/patients", json={"code": f"DEMO-{i + 1:03d}", "birth_year": 1950 + 7 * i}
        )
        record.raise_for_status()
        scores = {"E": round(patient.extraversion), "N": 8 + i, "L": 2}
        client.post(
            f"/api/patients/{record.json()['id']}/intake",
            json={"instrument": "epi", "scores": scores},
        ).raise_for_status()
        result.append((record.json(), patient))
    return result


def play_session(
    client: httpx.Client,
    session: dict,
    patient: SimulatedPatient,
    *,
    rng: np.random.Generator,
    speed: float,
    start: datetime,
    say=print,
) -> LoopResult:
    """A simulated patient exercises under the robot's behaviour through the whole path.

    The patient drops pencils on a simulated Scout Pro on a pty; the scale bridge reads it and
    posts each pencil; the patient reads the robot command and moves the simulated clock at
    each window's end (app/devices/closed_loop.py). With ``speed`` K, a session minute takes
    60/K s; at 0 it goes as fast as the loop can.
    """
    from app.devices.closed_loop import ClosedLoop, LoopSettings

    loop = ClosedLoop(
        client=client,
        session_id=session["id"],
        scale_token=session["scale_token"],
        robot_token=session["robot_token"],
        patient=patient,
        rng=rng,
        settings=LoopSettings(speed=speed),
        start=start,
        on_ready=lambda lp: say(
            f"  the patient drops pencils on a simulated Scout Pro on {lp.serial_port}; "
            "the scale bridge reads it and posts them"
        ),
    )
    return loop.run()


def summary(client: httpx.Client, session_id: int) -> str:
    """The finished session as the server reports it: exercises, time per level."""
    session = client.get(f"/api/sessions/{session_id}").json()
    timeline = client.get(f"/api/sessions/{session_id}/timeline").json()
    lines = [
        f"Session {session_id} {session['status']}: {session['exercise_total']} exercises in "
        f"{timeline['elapsed'] / 60:.0f} min; the robot ended at "
        + ", ".join(p["label"] for p in session["behaviour"]),
        "Time per level:",
    ]
    for parameter in timeline["parameters"]:
        seconds = timeline["seconds_at_level"][parameter["name"]]
        shares = [
            f"{b['label']} {seconds[b['key']] / timeline['elapsed']:.0%}" for b in parameter["bins"]
        ]
        lines.append(f"  {parameter['title']}: " + ", ".join(shares))
    return "\n".join(lines)


def run_demo(
    *,
    settings: Settings,
    host: str,
    port: int,
    speed: float,
    seed: int,
    learner: str,
    keep_serving: bool,
    wait_for_viewer: bool = False,
    protocol: str = "tapus-exp1",
    session_minutes: float | None = None,
    say: Callable[[str], None] = lambda text: print(text, flush=True),
) -> int:
    """Prepare, serve, play one simulated session through the API, and report it.

    ``wait_for_viewer``: the session starts when someone opens it on the dashboard.
    ``protocol`` mitsunaga-proxemics: a simulated participant seen by motion capture.
    """
    import httpx

    pose = get_protocol(protocol).reward == "pose"
    prepare_database(settings)
    viewers: Viewers | None = None

    def watched(app: Any) -> Viewers:
        nonlocal viewers
        viewers = Viewers(app)
        return viewers

    with running_server(settings, host, port or free_port(host), wrap=watched) as url:
        assert viewers is not None
        with httpx.Client(base_url=url, timeout=30) as client:
            sign_in(client)
            record, patient = add_patients(client, seed)[0]
            created = client.post(
                "/api/sessions",
                json={
                    "patient_id": record["id"],
                    "protocol": protocol,
                    "learner": learner,
                    "clock": "simulated",
                    "settings": {"seed": seed}
                    | ({} if session_minutes is None else {"session_minutes": session_minutes}),
                },
            )
            created.raise_for_status()
            session = created.json()
            say(
                f"Attune demo server: {url}\n"
                f"  sign in as {USERNAME!r} with password {PASSWORD!r}\n"
                f"  session {session['id']}: patient {record['code']} "
                f"({session['personality']}), learner {learner}, "
                f"simulated clock at {speed:g}x" + (" (as fast as it goes)" if not speed else "")
            )
            if wait_for_viewer:
                say(
                    f"  open {url}/#/sessions/{session['id']} and sign in: the simulated "
                    "session starts when someone opens it (Ctrl-C to stop)"
                )
                try:
                    viewers.wait_for(session["id"])
                except KeyboardInterrupt:
                    return 0
                say("  someone is watching: the simulated patient starts")
            start = datetime.now(UTC).replace(microsecond=0)
            if pose:
                code = play_proxemics(client, session, seed=seed, speed=speed, start=start, say=say)
            else:
                code = play_scale_demo(client, session, patient, seed, speed, start, say)
            if code:
                return code
        if keep_serving:
            say(f"Serving {url} until Ctrl-C")
            with contextlib.suppress(KeyboardInterrupt):
                while True:
                    time.sleep(3600)
    return 0


def play_scale_demo(
    client: httpx.Client,
    session: dict,
    patient: SimulatedPatient,
    seed: int,
    speed: float,
    start: datetime,
    say: Callable[[str], None],
) -> int:
    """The Tapus demo: the patient's pencils through the scale bridge, then the survey."""
    from app.devices.closed_loop import ClosedLoopError

    try:
        played = play_session(
            client, session, patient, rng=generator(seed), speed=speed, start=start, say=say
        )
    except ClosedLoopError as exc:
        print(f"attune demo: error: {exc}", file=sys.stderr)
        return 1
    if played.status == "finished":
        # As in Tapus 2008, the patient states their preferences after the session.
        space = get_protocol(session["protocol"]).space(session["personality"])
        preferred = patient.preference(space)
        client.post(
            f"/api/sessions/{session['id']}/survey",
            json={"preferred": space.as_dict(preferred)},
        ).raise_for_status()
    say(summary(client, session["id"]))
    if played.status == "finished":
        say(
            "The patient's stated preference: "
            + ", ".join(d["label"] for d in space.describe(preferred))
        )
    say(
        f"Pencils in the simulated bin: {played.pencils}; counted by the server: "
        f"{played.counted}" + ("" if played.ok else _difference(played))
    )
    return 1 if not played.ok and not played.cut_short else 0


def play_proxemics(
    client: httpx.Client,
    session: dict,
    *,
    seed: int,
    speed: float,
    start: datetime,
    say: Callable[[str], None],
) -> int:
    """The Mitsunaga demo: a participant of the built-in 12 seen by motion capture, whose
    60 Hz frames go through the mocap bridge; then their stated preferences (Fig. 4-5)."""
    from app.devices.closed_loop import ClosedLoopError
    from app.devices.closed_loop.proxemics import ProxemicsLoop, format_learned
    from app.simulation.proxemics_participant import Performer
    from app.simulation.proxemics_participant import builtin_cohort as proxemics_cohort

    _, participants = proxemics_cohort()
    participant = participants[seed % len(participants)]
    say(
        f"  participant {participant.code} of the paper-like cohort: their 60 Hz poses go "
        "through the motion-capture bridge"
    )
    loop = ProxemicsLoop(
        client=client,
        session_id=session["id"],
        mocap_token=session["mocap_token"],
        robot_token=session["robot_token"],
        perform=Performer(participant, generator(np.random.SeedSequence([seed, 2]))).frames,
        speed=speed,
        start=start,
    )
    try:
        played = loop.run()
    except ClosedLoopError as exc:
        print(f"attune demo: error: {exc}", file=sys.stderr)
        return 1
    if played.status == "finished":
        # As in Mitsunaga 2008 Sec. III-C-4, the participant states preferences afterwards.
        client.post(
            f"/api/sessions/{session['id']}/survey",
            json={"preferred": participant.preferred, "acceptable": participant.acceptable},
        ).raise_for_status()
    timeline = client.get(f"/api/sessions/{session['id']}/timeline").json()
    scored = [w for w in timeline["windows"] if w["told"]]
    mean = sum(w["reward"] for w in scored) / len(scored) if scored else 0.0
    say(
        f"Session {session['id']} {played.status}: {len(timeline['windows'])} behaviours "
        f"in {timeline['elapsed'] / 60:.0f} min, {len(scored)} scored, mean reward {mean:.0f}"
    )
    say(format_learned(timeline, participant.preferred, participant.acceptable))
    say(
        f"Frames sent: {played.frames}; taken by the server: {played.accepted}"
        + ("" if played.ok else f"; refused: {played.refused}")
    )
    return 0 if played.ok or played.status == "aborted" else 1


def _difference(played: LoopResult) -> str:
    if played.cut_short:
        ended = "stopped" if played.status == "finished" else played.status
        late = played.pencils - played.counted
        return f" ({late} fell as the session was {ended} from the dashboard)"
    return " -- they differ: the scale path lost or added some"


# attune demo ------------------------------------------------------------------------------

DESCRIPTION = (
    "Makes a fresh demo database (ATTUNE_DATA_DIR/demo.db) with a demo clinician and patients, "
    "starts the server, plays a simulated-clock session in which a simulated patient drops "
    "pencils on a simulated scale read by the scale bridge, prints the URL and credentials, and "
    "serves on. The session waits until someone opens it on the dashboard (the printed link, "
    "after signing in), so that they watch it from the start; with --speed 0 or --exit it "
    "starts at once. While it plays, the dashboard's Pause, Resume, Stop and Abort act on the "
    "simulated patient: paused, the patient rests."
)


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """``attune demo``."""
    demo = subparsers.add_parser(
        "demo",
        help="a demo clinic server with a simulated session to watch",
        description=DESCRIPTION,
    )
    demo.add_argument("--host", default="127.0.0.1", help="address to listen on")
    demo.add_argument("--port", type=port_or_zero, default=8000, help="port (0: any free one)")
    demo.add_argument(
        "--speed",
        type=non_negative_float,
        default=30.0,
        help="simulated minutes per real minute (default 30; 0: as fast as possible, at once)",
    )
    demo.add_argument("--seed", type=non_negative_int, default=7, help="random seed (default 7)")
    demo.add_argument(
        "--minutes",
        type=positive_float,
        help="session length, minutes (default: the protocol's, 15 or 30)",
    )
    demo.add_argument(
        "--protocol",
        default="tapus-exp1",
        choices=("tapus-exp1", "mitsunaga-proxemics"),
        help="tapus-exp1 (default): a patient's pencils on the scale; mitsunaga-proxemics: a "
        "participant's poses from motion capture",
    )
    demo.add_argument(
        "--learner",
        choices=sorted(set(LEARNERS) - {"oracle"}),
        help="learner (default thompson; pgrl for mitsunaga-proxemics)",
    )
    demo.add_argument(
        "--exit",
        action="store_true",
        help="start the session at once and stop when it has finished",
    )
    demo.set_defaults(run=demo_main)


def demo_main(args: argparse.Namespace) -> int:
    """Run ``attune demo``; 0 when the server counted every pencil, 1 when not."""
    from app.operations.startup import load_settings

    learner = args.learner or ("pgrl" if args.protocol == "mitsunaga-proxemics" else "thompson")
    space = get_protocol(args.protocol).space(PERSONALITIES[0])
    if reason := unsupported_reason(learner, space, args.protocol):
        raise CommandError(reason)
    configure_logging("uvicorn", logging.WARNING)  # the server's warnings, on standard error
    settings = load_settings()
    # The demo has a database of its own, made afresh each time, beside the clinic's.
    demo_db = f"sqlite:///{(settings.data_dir / 'demo.db').resolve()}"
    settings = settings.model_copy(update={"database_url": demo_db, "cookie_secure": False})
    return run_demo(
        settings=settings,
        host=args.host,
        port=args.port,
        speed=args.speed,
        seed=args.seed,
        learner=learner,
        keep_serving=not args.exit,
        wait_for_viewer=bool(args.speed) and not args.exit,
        protocol=args.protocol,
        session_minutes=args.minutes,
    )
