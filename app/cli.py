"""The ``attune`` command line."""

from __future__ import annotations

import argparse
import getpass
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from sqlalchemy.engine import make_url

from app.accounts.service import create_clinician
from app.adaptation.errors import AdaptationError
from app.adaptation.gate import GATE_MODES
from app.adaptation.learners import LEARNERS
from app.adaptation.protocols import PROTOCOLS, get_protocol
from app.adaptation.rng import generator
from app.approach.cli import add_commands as add_approach_commands
from app.arguments import (
    non_negative_float,
    non_negative_int,
    port,
    positive_float,
    positive_int,
    server_url,
)
from app.bench.adaptation import (
    add_course_options,
    add_paper_check,
    course_arguments,
    format_per_patient,
    format_table,
    patient_seeds,
    run_benchmark,
    simulate,
)
from app.bench.approach import add_bench as add_approach_bench
from app.bench.ingest import add_commands as add_ingest_bench
from app.bench.listing import add_commands as add_list_bench
from app.bench.proxemics import bench_main as proxemics_bench_main
from app.bench.proxemics import simulate_local_main as proxemics_simulate_local
from app.db import make_engine, make_sessionmaker
from app.demo import add_commands as add_demo_commands
from app.devices.robot.cli import add_commands as add_robot_commands
from app.devices.scale.cli import add_commands as add_scale_commands
from app.devices.scale.cli import pencils_per_step as _max_pencils
from app.errors import DomainError
from app.migrate import DatabaseNotMigrated, check_migrated, head_revision, upgrade
from app.operations import commands as operations
from app.operations.production import ProductionRefused, check_production
from app.settings import Settings
from app.simulation.cohorts import BUILTIN, Cohort, builtin_cohort, load_cohort_file
from app.simulation.patient import SimulatedPatient
from app.simulation.report import format_session
from app.simulation.session import SessionSettings


class CommandError(Exception):
    """A command that cannot run as asked; printed without a traceback, exit code 2."""


def _add_cohort_options(parser: argparse.ArgumentParser) -> None:
    cohort = parser.add_mutually_exclusive_group()
    cohort.add_argument("--cohort", choices=BUILTIN, help="built-in cohort (default tapus2008)")
    cohort.add_argument("--cohort-file", metavar="FILE", help="cohort described in a JSON file")


def _add_session_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--protocol", default="tapus-exp1", choices=sorted(PROTOCOLS), help="protocol to run"
    )
    parser.add_argument("--seed", type=non_negative_int, default=7, help="random seed (default 7)")
    parser.add_argument(
        "--minutes", type=positive_float, default=15.0, help="session length (default 15)"
    )
    parser.add_argument(
        "--window",
        type=positive_float,
        default=30.0,
        metavar="SECONDS",
        help="adaptation window length in seconds (default 30)",
    )
    parser.add_argument(
        "--gate", choices=GATE_MODES, default="auto", help="adaptation gate (default auto)"
    )
    parser.add_argument(
        "--threshold",
        type=positive_float,
        help="exercises per minute at or above which a fixed gate holds the behaviour",
    )
    _add_cohort_options(parser)


def _cohort(args: argparse.Namespace) -> Cohort:
    if args.cohort_file:
        return load_cohort_file(args.cohort_file)
    return builtin_cohort(args.cohort or "tapus2008")


def _settings(args: argparse.Namespace) -> SessionSettings:
    if args.gate == "fixed" and args.threshold is None:
        raise CommandError("--gate fixed needs --threshold (exercises per minute)")
    if args.gate != "fixed" and args.threshold is not None:
        raise CommandError("--threshold only applies with --gate fixed")
    return SessionSettings(
        minutes=args.minutes,
        window_seconds=args.window,
        gate_mode=args.gate,
        threshold=args.threshold,
    )


def cmd_simulate_local(args: argparse.Namespace) -> int:
    if get_protocol(args.protocol).reward == "pose":  # a participant seen by motion capture
        return proxemics_simulate_local(args)
    cohort = _cohort(args)
    cohort.check_protocol(get_protocol(args.protocol))
    seeds = patient_seeds(args.seed, 1)[0]
    patient = cohort.sample(generator(seeds.patient))
    session = simulate(args.protocol, args.learner, patient, seeds, _settings(args))
    print(format_session(session))
    return 0


def _password() -> str:
    password = os.environ.get("ATTUNE_PASSWORD")
    if password is not None:
        return password
    if not sys.stdin.isatty():
        raise CommandError("give the clinician's password in ATTUNE_PASSWORD, or run in a terminal")
    return getpass.getpass("password: ")


def _patient_for(cohort: Cohort, seed: int, personality: str) -> tuple[SimulatedPatient, int]:
    """The first patient the seed draws from the cohort with the session's personality."""
    rng = generator(np.random.SeedSequence([seed, 0]))
    for draw in range(1, 1001):
        patient = cohort.sample(rng)
        if patient.personality == personality:
            return patient, draw
    raise CommandError(f"cohort {cohort.name} gives no {personality} in 1000 patients")


def _configure_device_logging(verbose: bool) -> None:
    import logging

    if not logging.getLogger().handlers:
        logging.basicConfig(format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("attune.simulate").setLevel(logging.INFO)
    logging.getLogger("attune.scale").setLevel(logging.INFO if verbose else logging.WARNING)


def cmd_simulate_session(args: argparse.Namespace) -> int:
    from app.devices.closed_loop import (
        ClosedLoop,
        ClosedLoopError,
        LoopSettings,
        format_window,
        sign_in,
    )

    if not args.token:
        raise CommandError("give the session's scale token with --token or $ATTUNE_SCALE_TOKEN")
    if not args.username:
        raise CommandError("give the clinician's username with --username or $ATTUNE_USERNAME")
    cohort = _cohort(args)
    password = _password()
    _configure_device_logging(args.verbose)
    try:
        client = sign_in(args.server, args.username, password)
    except ClosedLoopError as exc:
        raise CommandError(str(exc)) from None
    try:
        response = client.get(f"/api/sessions/{args.session}")
        if response.status_code != 200:
            detail = response.json().get("detail") if response.content else response.reason_phrase
            raise CommandError(f"session {args.session}: {detail}")
        session = response.json()
        if session["clock"] != "simulated":
            raise CommandError(
                f"session {args.session} follows the live clock; attune simulate session needs "
                "a simulated-clock session (a live one takes attune scale simulate and attune "
                "scale bridge in real time)"
            )
        if session["status"] in ("paused", "finished", "aborted"):
            hint = ": resume it first" if session["status"] == "paused" else ""
            raise CommandError(f"session {args.session} is {session['status']}{hint}")
        cohort.check_protocol(get_protocol(session["protocol"]))
        patient, draw = _patient_for(cohort, args.patient_seed, session["personality"])
        pace = "as fast as it goes" if not args.speed else f"{args.speed:g}x"
        minutes = session["session_seconds"] / 60
        print(
            f"Session {args.session} ({session['protocol']}, {session['personality']}, learner "
            f"{session['learner']}, {session['clock']} clock) on {args.server} at {pace}"
            + (
                f": {minutes:g} min in about {minutes * 60 / args.speed:.0f} s"
                if args.speed
                else ""
            )
        )
        print(
            f"  simulated patient {draw} of cohort {cohort.name} with seed {args.patient_seed}: "
            f"E={patient.extraversion:.0f}, {patient.rate:.0f} exercises/min fresh, "
            f"pencils of {patient.pencil_grams:.2f} g",
            flush=True,
        )
        loop = ClosedLoop(
            client=client,
            session_id=args.session,
            scale_token=args.token,
            robot_token=args.robot_token,
            patient=patient,
            rng=generator(np.random.SeedSequence([args.patient_seed, 1])),
            settings=LoopSettings(speed=args.speed, max_pencils=args.max_pencils),
            on_ready=lambda lp: print(
                f"  simulated Scout Pro on {lp.serial_port}; scale bridge "
                f"{lp.bridge.spool.bridge_id} posts its pencils",
                flush=True,
            ),
            on_window=lambda record: print(format_window(record), flush=True),
        )
        try:
            result = loop.run()
        except ClosedLoopError as exc:
            print(f"attune: error: {exc}", file=sys.stderr)
            return 1
    finally:
        client.close()
    verdict = "equal" if result.ok else "NOT EQUAL"
    replay = {True: "; the log replays consistently", False: "; the log does NOT replay"}
    print(
        f"Session {args.session} {result.status}: {result.pencils} pencils in the bin, the "
        f"server's exercise_total {result.counted}"
        + (f" (+{result.base_total} before)" if result.base_total else "")
        + f": {verdict}{replay.get(result.consistent, '')}. {result.wall_seconds:.1f} s."
    )
    return 0 if result.ok and result.consistent is not False else 1


def cmd_bench_adaptation(args: argparse.Namespace) -> int:
    if get_protocol(args.protocol).reward == "pose":  # Mitsunaga 2008: Table II's figures
        return proxemics_bench_main(args)
    learners = list(LEARNERS) if args.learner == "all" else [args.learner]
    results = run_benchmark(
        protocol=args.protocol,
        learners=learners,
        cohort=_cohort(args),
        patients=args.patients,
        seed=args.seed,
        settings=_settings(args),
        per_patient=args.per_patient,
        **course_arguments(args),
    )
    if args.json:
        print(json.dumps(results if args.learner == "all" else results[0], indent=2))
        return 0
    print(format_table(results))
    if args.per_patient:
        for result in results:
            print()
            print(format_per_patient(result))
    return 0


LEARNER_HELP = "learners:\n" + "\n".join(
    f"  {name:<9} {cls.summary_line}" for name, cls in LEARNERS.items()
)


def cmd_migrate(args: argparse.Namespace) -> int:
    settings = Settings()
    url = settings.resolved_database_url
    upgrade(url)
    where = make_url(url).render_as_string(hide_password=True)
    print(f"{where} is at migration {head_revision()}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    settings = Settings()
    try:
        check_production(settings)
    except ProductionRefused as exc:
        raise CommandError(str(exc)) from None
    engine = make_engine(settings.resolved_database_url)
    try:
        check_migrated(engine)
    except DatabaseNotMigrated as exc:
        raise CommandError(str(exc)) from None
    finally:
        engine.dispose()
    uvicorn.run(
        "app.main:app_from_environment",
        factory=True,
        host=args.host,
        port=args.port,
        workers=args.workers,
        log_level="info",
    )
    return 0


def cmd_user_create(args: argparse.Namespace) -> int:
    password = os.environ.get("ATTUNE_PASSWORD")
    if password is None:
        if not sys.stdin.isatty():
            raise CommandError("give the password in ATTUNE_PASSWORD, or run in a terminal")
        password = getpass.getpass(f"password for {args.username}: ")
        if getpass.getpass("again: ") != password:
            raise CommandError("the two passwords differ")
    settings = Settings()
    engine = make_engine(settings.resolved_database_url)
    try:
        check_migrated(engine)
        with make_sessionmaker(engine)() as db, db.begin():
            clinician = create_clinician(
                db,
                username=args.username,
                password=password,
                role="admin" if args.admin else "clinician",
            )
            print(f"created {clinician.role} {clinician.username!r}")
    except (DatabaseNotMigrated, DomainError) as exc:
        raise CommandError(str(exc)) from None
    finally:
        engine.dispose()
    return 0


def _system_user() -> str | None:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no name for this account (e.g. a container's bare uid)
        return None


def _import_clinician(db, username: str | None):
    """The clinician named, or the only admin when none is."""
    from sqlalchemy import select

    from app.accounts.models import Clinician

    if username is not None:
        clinician = db.scalar(select(Clinician).where(Clinician.username == username))
        if clinician is None:
            raise CommandError(f"there is no clinician {username!r} on this server")
        return clinician
    admins = list(db.scalars(select(Clinician).where(Clinician.role == "admin")))
    if len(admins) != 1:
        found = "no admin" if not admins else f"{len(admins)} admins"
        raise CommandError(
            f"this server has {found}; name the clinician the session is for with "
            "--clinician USERNAME"
        )
    return admins[0]


def cmd_session_import(args: argparse.Namespace) -> int:
    from app.db import utcnow
    from app.reports.importer import import_session, read_document
    from app.reports.service import record_export

    try:
        raw = Path(args.file).read_bytes()
    except OSError as exc:
        raise CommandError(f"cannot read {args.file}: {exc.strerror}") from None
    settings = Settings()
    engine = make_engine(settings.resolved_database_url)
    try:
        check_migrated(engine)
        document = read_document(raw)
        with make_sessionmaker(engine)() as db, db.begin():
            clinician = _import_clinician(db, args.clinician)
            now = utcnow()
            imported = import_session(db, document=document, clinician=clinician, now=now)
            record_export(
                db,
                kind="session import",
                format="json",
                clinician=clinician,
                via="cli",
                now=now,
                system_user=_system_user(),
                session_ids=(imported.session.id,),
                patient_ids=(imported.patient.id,),
                details={
                    "source_session_id": imported.source_session_id,
                    "exported_at": document.get("exported_at"),
                    "attune_version": document.get("attune_version"),
                },
            )
    except (DatabaseNotMigrated, DomainError) as exc:
        raise CommandError(str(exc)) from None
    finally:
        engine.dispose()
    session = imported.session
    print(
        f"imported session {imported.source_session_id} as session {session.id} "
        f"({session.status}, {imported.entries} log entries, replay consistent) for "
        f"{'new' if imported.new_patient else 'existing'} patient {imported.patient.code}, "
        f"clinician {clinician.username}"
    )
    return 0


def _patient_ids(values: list[str] | None) -> list[int] | None:
    if not values:
        return None
    ids = []
    for value in values:
        for part in value.split(","):
            if part.strip():
                ids.append(positive_int(part.strip()))
    return ids


def cmd_export_study(args: argparse.Namespace) -> int:
    from app.db import utcnow
    from app.reports.service import record_export, study_export

    try:
        patient_ids = _patient_ids(args.patient_ids)
    except argparse.ArgumentTypeError as exc:
        raise CommandError(f"--patient-ids: {exc}") from None
    out = Path(args.out)
    settings = Settings()
    engine = make_engine(settings.resolved_database_url)
    path = None
    try:
        check_migrated(engine)
        with make_sessionmaker(engine)() as db, db.begin():
            now = utcnow()
            export = study_export(db, clinician=None, patient_ids=patient_ids, now=now)
            record_export(
                db,
                kind="study export",
                format="csv",
                export=export,
                clinician=None,
                via="cli",
                now=now,
                system_user=_system_user(),
            )
            try:
                out.mkdir(parents=True, exist_ok=True)
                path = out / export.filename
                path.write_bytes(export.body)
            except OSError as exc:
                raise CommandError(f"cannot write to {out}: {exc.strerror}") from None
    except (DatabaseNotMigrated, DomainError) as exc:
        raise CommandError(str(exc)) from None
    except BaseException:
        # Not recorded, so not exported: the file goes too.
        if path is not None:
            path.unlink(missing_ok=True)
        raise
    finally:
        engine.dispose()
    print(f"wrote {path}: {len(export.session_ids)} sessions of {len(export.patient_ids)} patients")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="attune", description="Socially assistive robot therapy that adapts to each patient."
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_approach_commands(commands)

    add_demo_commands(commands)

    simulate = commands.add_parser("simulate", help="simulated sessions")
    simulations = simulate.add_subparsers(dest="simulation", metavar="KIND", required=True)
    local = simulations.add_parser(
        "local",
        help="one simulated session in memory, printed window by window",
        epilog=LEARNER_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_session_options(local)
    local.add_argument(
        "--learner", default="thompson", choices=sorted(LEARNERS), help="learner (default thompson)"
    )
    local.set_defaults(run=cmd_simulate_local)
    closed = simulations.add_parser(
        "session",
        help="a simulated patient on a simulated scale, read by the bridge, in a server session",
        description="The closed loop: a simulated patient reads the robot's behaviour from "
        "robot-command and drops pencils onto a simulated Scout Pro on a pty, which the scale "
        "bridge reads and posts to the session, whose engine adapts the robot. The session "
        "must follow the simulated clock; it is started if it has not started. The clinician "
        "signs in with --username (or $ATTUNE_USERNAME) and $ATTUNE_PASSWORD (or a prompt). "
        "Exit codes: 0 the bin and the server's count agree, 1 they do not or the run "
        "failed, 2 bad arguments.",
    )
    closed.add_argument("--server", required=True, type=server_url, help="clinic server URL")
    closed.add_argument("--session", required=True, type=positive_int, help="session id")
    closed.add_argument(
        "--patient-seed",
        type=non_negative_int,
        default=7,
        help="seed of the simulated patient (default 7)",
    )
    _add_cohort_options(closed)
    closed.add_argument(
        "--speed",
        type=non_negative_float,
        default=60.0,
        help="session seconds per real second (default 60: 15 min in 15 s; 0: as fast as it goes)",
    )
    closed.add_argument(
        "--token",
        default=os.environ.get("ATTUNE_SCALE_TOKEN"),
        metavar="SCALE_TOKEN",
        help="the session's scale token (default: $ATTUNE_SCALE_TOKEN)",
    )
    closed.add_argument(
        "--robot-token",
        default=os.environ.get("ATTUNE_ROBOT_TOKEN"),
        metavar="ROBOT_TOKEN",
        help="the session's robot token, to read robot-command as the robot does (default: "
        "$ATTUNE_ROBOT_TOKEN; without it the clinician's sign-in reads it)",
    )
    closed.add_argument(
        "--username",
        default=os.environ.get("ATTUNE_USERNAME"),
        help="the session's clinician (default: $ATTUNE_USERNAME)",
    )
    closed.add_argument(
        "--max-pencils",
        type=_max_pencils,
        default=10,
        help="the bridge counts at most this many pencils at once (default 10)",
    )
    closed.add_argument("--verbose", "-v", action="store_true", help="log the bridge's decisions")
    closed.set_defaults(run=cmd_simulate_session)

    bench = commands.add_parser("bench", help="benchmarks that print figures")
    benches = bench.add_subparsers(dest="bench", metavar="BENCHMARK", required=True)
    adaptation = benches.add_parser(
        "adaptation",
        help="simulate whole sessions per learner and compare with the oracle",
        epilog=LEARNER_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_session_options(adaptation)
    adaptation.add_argument(
        "--learner",
        default="all",
        choices=["all", *sorted(LEARNERS)],
        help="learner to measure, or all (default all)",
    )
    adaptation.add_argument(
        "--patients", type=positive_int, default=200, help="simulated patients (default 200)"
    )
    adaptation.add_argument("--json", action="store_true", help="print JSON instead of a table")
    adaptation.add_argument(
        "--per-patient",
        action="store_true",
        help="also show each patient's share of time per level (Tapus Fig. 6-9)",
    )
    add_course_options(adaptation)
    adaptation.set_defaults(run=cmd_bench_adaptation)
    add_ingest_bench(benches)
    add_list_bench(benches)
    add_paper_check(benches, _add_session_options)
    add_approach_bench(benches)

    migrate = commands.add_parser(
        "migrate", help="bring the database (ATTUNE_DATABASE_URL) to the newest schema"
    )
    migrate.set_defaults(run=cmd_migrate)

    serve = commands.add_parser("serve", help="run the clinic server")
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on")
    serve.add_argument("--port", type=port, default=8000, help="port (default 8000)")
    serve.add_argument(
        "--workers", type=positive_int, default=1, help="worker processes (default 1)"
    )
    serve.set_defaults(run=cmd_serve)

    add_scale_commands(commands)
    add_robot_commands(commands)

    user = commands.add_parser("user", help="clinicians' accounts")
    users = user.add_subparsers(dest="user", metavar="ACTION", required=True)
    create = users.add_parser(
        "create", help="make an account (password from a prompt or ATTUNE_PASSWORD)"
    )
    create.add_argument("username")
    create.add_argument("--admin", action="store_true", help="may see every clinician's data")
    create.set_defaults(run=cmd_user_create)

    session = commands.add_parser("session", help="sessions")
    sessions = session.add_subparsers(dest="session", metavar="ACTION", required=True)
    imports = sessions.add_parser(
        "import",
        help="recreate a session from its JSON export (all or nothing)",
        description="Reads a session export (GET /api/sessions/{id}/report?format=json), "
        "checks that its log replays to the state it includes, and stores it under new ids: "
        "the patient (found by code, or made), the intake, the session and its log. Its new "
        "device tokens are not shown: an imported session takes no device.",
    )
    imports.add_argument("file", metavar="FILE", help="the session's JSON export")
    imports.add_argument(
        "--clinician",
        metavar="USERNAME",
        help="the clinician it is for (default: the server's only admin)",
    )
    imports.set_defaults(run=cmd_session_import)

    export = commands.add_parser("export", help="exports")
    exports = export.add_subparsers(dest="export", metavar="WHAT", required=True)
    study = exports.add_parser(
        "study",
        help="every session of some patients as tidy CSVs with a data dictionary (one zip)",
        description="Writes DIR/attune-study-<time>.zip with sessions.csv, windows.csv, "
        "events.csv and data_dictionary.csv; notes and other free text are left out. The "
        "export is recorded.",
    )
    study.add_argument("--out", required=True, metavar="DIR", help="folder to write the zip to")
    study.add_argument(
        "--patient-ids",
        nargs="+",
        metavar="ID",
        help="patient ids (space or comma separated); default every patient",
    )
    study.set_defaults(run=cmd_export_study)
    operations.add_commands(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (AdaptationError, CommandError) as exc:
        print(f"attune: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
