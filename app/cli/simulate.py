"""``attune demo`` and ``attune simulate``: simulated patients, in memory or in a server session."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners import LEARNERS
from app.adaptation.protocols import PROTOCOLS, get_protocol
from app.adaptation.rng import generator
from app.arguments import (
    CommandError,
    command_group,
    non_negative_float,
    non_negative_int,
    positive_int,
    server_url,
)
from app.bench.adaptation import patient_seeds, simulate
from app.bench.proxemics import simulate_local_main as proxemics_simulate_local
from app.cli.password import password
from app.cli.session_options import (
    add_cohort_options,
    add_session_command,
    cohort_from,
    session_settings,
)
from app.demo import add_commands as add_demo_commands
from app.devices.scale.cli import pencils_per_step
from app.simulation.cohorts import Cohort
from app.simulation.patient import SimulatedPatient
from app.simulation.proxemics_participant import Participant, Performer
from app.simulation.proxemics_participant import builtin_cohort as proxemics_cohort
from app.simulation.proxemics_participant import load_cohort as load_proxemics_cohort
from app.simulation.report import format_session


def cmd_simulate_local(args: argparse.Namespace) -> int:
    if get_protocol(args.protocol).reward == "pose":  # a participant seen by motion capture
        return proxemics_simulate_local(args)
    cohort = cohort_from(args)
    cohort.check_protocol(get_protocol(args.protocol))
    seeds = patient_seeds(args.seed, 1)[0]
    patient = cohort.sample(generator(seeds.patient))
    session = simulate(args.protocol, args.learner, patient, seeds, session_settings(args))
    print(format_session(session))
    return 0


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


def _proxemics_participant(args: argparse.Namespace) -> Participant:
    """The simulated participant of a motion-capture session: from --cohort-file or the
    built-in 12, chosen by --patient-seed."""
    if args.cohort:
        raise CommandError(
            f"--cohort {args.cohort} is a cohort of exercising patients; a motion-capture "
            "session takes --cohort-file with participants (app/simulation/proxemics_cohorts/)"
        )
    try:
        _, participants = (
            load_proxemics_cohort(args.cohort_file) if args.cohort_file else proxemics_cohort()
        )
    except AdaptationError as exc:
        raise CommandError(str(exc)) from None
    return participants[args.patient_seed % len(participants)]


def _simulate_proxemics(args: argparse.Namespace, client: Any, session: dict[str, Any]) -> int:
    """A simulated participant seen by motion capture plays the session through the bridge."""
    from app.devices.closed_loop import ClosedLoopError
    from app.devices.closed_loop.proxemics import (
        ProxemicsLoop,
        format_behaviour,
        format_learned,
    )

    token = args.mocap_token
    if not token:
        raise CommandError(
            f"session {args.session} runs {session['protocol']}: give its mocap token with "
            "--mocap-token or $ATTUNE_MOCAP_TOKEN"
        )
    participant = _proxemics_participant(args)
    performer = Performer(participant, generator(np.random.SeedSequence([args.patient_seed, 2])))
    minutes = session["session_seconds"] / 60
    pace = "as fast as it goes" if not args.speed else f"{args.speed:g}x"
    print(
        f"Session {args.session} ({session['protocol']}, learner {session['learner']}, "
        f"simulated clock) on {args.server} at {pace}: {minutes:g} min; simulated participant "
        f"{participant.code}, seen by motion capture at 60 Hz through the mocap bridge",
        flush=True,
    )
    loop = ProxemicsLoop(
        client=client,
        session_id=args.session,
        mocap_token=token,
        robot_token=args.robot_token,
        perform=performer.frames,
        speed=args.speed,
        on_behaviour=lambda record: print(format_behaviour(record), flush=True),
    )
    try:
        result = loop.run()
        timeline = loop.session.timeline()
    except ClosedLoopError as exc:
        print(f"attune: error: {exc}", file=sys.stderr)
        return 1
    print(format_learned(timeline, participant.preferred, participant.acceptable))
    replay = {True: "; the log replays consistently", False: "; the log does NOT replay"}
    print(
        f"Session {args.session} {result.status}: {result.frames} frames sent, "
        f"{result.accepted} taken by the server, {result.refused} refused"
        f"{replay.get(result.consistent, '')}. {result.wall_seconds:.1f} s."
    )
    return 0 if result.ok and result.consistent is not False else 1


def cmd_simulate_session(args: argparse.Namespace) -> int:
    from app.devices.closed_loop import (
        ClosedLoop,
        ClosedLoopError,
        LoopSettings,
        format_window,
        sign_in,
    )

    if not args.token and not args.mocap_token:
        raise CommandError(
            "give the session's scale token with --token or $ATTUNE_SCALE_TOKEN (a "
            "motion-capture session's mocap token with --mocap-token)"
        )
    if not args.username:
        raise CommandError("give the clinician's username with --username or $ATTUNE_USERNAME")
    secret = password("password: ", whose="the clinician's password")
    _configure_device_logging(args.verbose)
    try:
        client = sign_in(args.server, args.username, secret)
    except ClosedLoopError as exc:
        raise CommandError(str(exc)) from None
    try:
        response = client.get(f"/api/sessions/{args.session}")
        if response.status_code != 200:
            detail = response.json().get("detail") if response.content else response.reason_phrase
            raise CommandError(f"session {args.session}: {detail}")
        session = response.json()
        if args.protocol and session["protocol"] != args.protocol:
            raise CommandError(
                f"session {args.session} runs {session['protocol']}, not {args.protocol}"
            )
        if get_protocol(session["protocol"]).reward == "pose":
            return _simulate_proxemics(args, client, session)
        if not args.token:
            raise CommandError("give the session's scale token with --token or $ATTUNE_SCALE_TOKEN")
        cohort = cohort_from(args)
        if session["clock"] != "simulated":
            raise CommandError(
                f"session {args.session} follows the live clock; attune simulate session needs "
                "a simulated-clock session (a live one takes attune scale simulate and attune "
                "scale bridge in real time)"
            )
        if session["status"] == "paused" or session["ended"]:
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


def _add_session(simulations: argparse._SubParsersAction) -> None:
    """The closed loop against a server session."""
    closed = simulations.add_parser(
        "session",
        help="a simulated patient seen by the session's device (the scale, or motion capture), "
        "in a server session",
        description="The closed loop: a simulated patient reads the robot's behaviour from "
        "robot-command and drops pencils onto a simulated Scout Pro on a pty, which the scale "
        "bridge reads and posts to the session, whose engine adapts the robot. For a "
        "motion-capture session (mitsunaga-proxemics, with --mocap-token) a simulated "
        "participant moves and looks instead, and its 60 Hz frames go through the mocap "
        "bridge; --cohort-file then names a participants' file and --patient-seed picks one "
        "(default: the built-in 12, app/simulation/proxemics_cohorts/). The session "
        "must follow the simulated clock; it is started if it has not started. The clinician "
        "signs in with --username (or $ATTUNE_USERNAME) and $ATTUNE_PASSWORD (or a prompt). "
        "Exit codes: 0 the bin and the server's count agree (motion capture: the server took "
        "every frame), 1 they do not or the run failed, 2 bad arguments.",
    )
    closed.add_argument("--server", required=True, type=server_url, help="clinic server URL")
    closed.add_argument("--session", required=True, type=positive_int, help="session id")
    closed.add_argument(
        "--patient-seed",
        type=non_negative_int,
        default=7,
        help="seed of the simulated patient (default 7)",
    )
    add_cohort_options(closed)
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
        "--mocap-token",
        default=os.environ.get("ATTUNE_MOCAP_TOKEN"),
        metavar="MOCAP_TOKEN",
        help="a motion-capture session's (mitsunaga-proxemics) mocap token: a simulated "
        "participant's 60 Hz frames go through the mocap bridge (default: $ATTUNE_MOCAP_TOKEN)",
    )
    closed.add_argument(
        "--protocol",
        choices=sorted(PROTOCOLS),
        help="the protocol the session must run (checked; default: whatever it runs)",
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
        type=pencils_per_step,
        default=10,
        help="the bridge counts at most this many pencils at once (default 10)",
    )
    closed.add_argument("--verbose", "-v", action="store_true", help="log the bridge's decisions")
    closed.set_defaults(run=cmd_simulate_session)


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune demo`` and ``attune simulate local|session``."""
    add_demo_commands(commands)
    simulations = command_group(commands, "simulate", "simulated sessions", "KIND")
    local = add_session_command(
        simulations, "local", "one simulated session in memory, printed window by window"
    )
    local.add_argument(
        "--learner", default="thompson", choices=sorted(LEARNERS), help="learner (default thompson)"
    )
    local.set_defaults(run=cmd_simulate_local)
    _add_session(simulations)
