"""A session driven through the public API by hypothesis: every answer matches a small model.

Allowed steps answer 2xx and do what the model says; refused ones answer 409 with a message
(devices 401 once the session has ended); nothing answers 5xx. After every step the session
reads as the model (status, control, exercise total = unique events accepted) and replaying
its log gives the stored state (GET .../verify).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from conftest import at
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
    run_state_machine_as_test,
)

ENDED = ("finished", "aborted")
CONTROLS = ("start", "pause", "resume", "freeze", "unfreeze", "clear_override", "stop", "abort")
# Bounded so the run stays in seconds: examples x steps API calls, each a few ms. Random
# runs (not derandomized): a derandomized one kept to a few paths; a failure prints its steps.
BOUNDS = settings(
    max_examples=12,
    stateful_step_count=20,
    deadline=None,
    derandomize=False,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@dataclass
class Model:
    """What the session should be: the lifecycle of app/sessions/machine.py, written small."""

    status: str = "created"
    control: str = "learner"
    clock: float = 0.0  # session seconds since START: the simulated clock
    accepted: dict[str, float] = field(default_factory=dict)  # key -> when it counted
    sent: dict[str, float] = field(default_factory=dict)  # every key sent -> its time

    @property
    def live(self) -> bool:
        return self.status in ("running", "paused")


def lifecycle(make_patient, make_session):
    patient = make_patient()

    class Lifecycle(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            self.session = make_session(
                patient,
                learner="pgrl",
                clock="simulated",
                settings={"seed": 3, "session_minutes": 240, "window_seconds": 30},
            )
            self.model = Model()
            self.serial = 0
            self.steps = 0

        # --- the API, checked against the model -----------------------------------------

        def answer(self, method: str, suffix: str, allowed: bool, body=None, headers=None):
            s = self.session
            response = s.client.request(
                method, s.url(suffix), headers=headers or s.clinician, json=body
            )
            assert response.status_code < 500, (suffix, response.text)
            if allowed:
                assert 200 <= response.status_code < 300, (suffix, self.model, response.text)
            else:
                assert response.status_code == 409, (suffix, self.model, response.text)
                assert response.json()["detail"], response.text
            return response

        def control(self, action: str, allowed: bool, body=None) -> bool:
            self.answer("POST", f"/{action}", allowed, body)
            return allowed

        def post(self, key: str, seconds: float, count: int = 1):
            s = self.session
            return s.client.post(
                s.url("/exercise-events"),
                headers=s.scale,
                json={"events": [{"id": key, "occurred_at": at(seconds), "count": count}]},
            )

        def expected_event(self, key: str, seconds: float) -> tuple[int, str | None]:
            """The status code and the event's result the model expects."""
            m = self.model
            if m.status in ENDED:
                return 401, None  # the scale's token expired with the session
            if key in m.accepted:
                return 200, "duplicate"
            if m.status in ("running", "paused") and seconds < m.clock:
                # A simulated session's time only moves forward, paused too (checked first).
                return 409, None
            return 200, "accepted" if m.status == "running" else "rejected"

        def send(self, key: str, seconds: float) -> None:
            code, result = self.expected_event(key, seconds)
            response = self.post(key, seconds)
            assert response.status_code == code, (key, self.model, response.text)
            if code != 200:
                assert response.json()["detail"]
                return
            assert response.json()["results"][0]["status"] == result, response.text
            if result == "accepted":
                self.model.accepted[key] = seconds
                self.model.clock = max(self.model.clock, seconds)

        # --- the rules -----------------------------------------------------------------

        @rule(action=st.sampled_from(CONTROLS))
        def lifecycle_control(self, action: str) -> None:
            # One rule for the controls, so events get their share of the steps; no ending in
            # the first steps: a run that ends at once tests little but the refusals.
            if action in ("stop", "abort") and self.steps < 8:
                return
            getattr(self, action)()

        @initialize(started=st.sampled_from([True, True, False]))
        def begin(self, started: bool) -> None:
            # Most runs start at once: most of what a session takes needs it running.
            if started:
                self.start()

        def start(self) -> None:
            if self.control("start", self.model.status == "created", {"at": at(0)}):
                self.model.status = "running"

        def pause(self) -> None:
            if self.control("pause", self.model.status == "running"):
                self.model.status = "paused"

        def resume(self) -> None:
            if self.control("resume", self.model.status == "paused"):
                self.model.status = "running"

        def freeze(self) -> None:
            if self.control("freeze", self.model.live and self.model.control == "learner"):
                self.model.control = "frozen"

        def unfreeze(self) -> None:
            if self.control("unfreeze", self.model.live and self.model.control == "frozen"):
                self.model.control = "learner"

        @rule(which=st.integers(0, 5))
        def override(self, which: int) -> None:
            behaviour = self.session.read()["behaviour"]
            chosen = behaviour[which % len(behaviour)]
            body = {"parameters": {chosen["name"]: chosen["level"]}}
            if self.control("override", self.model.live, body):
                self.model.control = "override"

        def clear_override(self) -> None:
            allowed = self.model.live and self.model.control == "override"
            self.answer("DELETE", "/override", allowed)
            if allowed:
                self.model.control = "learner"

        @rule(seconds=st.floats(0.5, 90, allow_nan=False))
        def clock(self, seconds: float) -> None:
            later = self.model.clock + seconds
            if self.control("clock", self.model.live, {"now": at(later)}):
                self.model.clock = later

        @rule(ahead=st.floats(0, 20, allow_nan=False))
        def new_event(self, ahead: float) -> None:
            self.serial += 1
            key = f"e-{self.serial}"
            seconds = self.model.clock + ahead
            self.model.sent[key] = seconds
            self.send(key, seconds)

        @precondition(lambda self: self.model.sent)
        @rule(data=st.data())
        def retried_event(self, data) -> None:
            # The bridge sends an event again (it never heard the answer): counted once.
            key = data.draw(st.sampled_from(sorted(self.model.sent)))
            self.send(key, self.model.sent[key])

        @precondition(lambda self: self.model.accepted)
        @rule(data=st.data())
        def conflicting_event(self, data) -> None:
            # The same id with another body is refused, and nothing of it is stored.
            key = data.draw(st.sampled_from(sorted(self.model.accepted)))
            response = self.post(key, self.model.accepted[key], count=2)
            code = 401 if self.model.status in ENDED else 409
            assert response.status_code == code, response.text

        @rule(text=st.text(min_size=1, max_size=40).filter(str.strip))
        def note(self, text: str) -> None:
            # A clinician may note things before the start and after the end, not once aborted.
            self.answer("POST", "/notes", self.model.status != "aborted", {"text": text})

        @rule()
        def survey(self) -> None:
            behaviour = self.session.read()["behaviour"]
            body = {"preferred": {p["name"]: p["level"] for p in behaviour}}
            allowed = self.model.status not in ("created", "aborted")
            self.answer("POST", "/survey", allowed, body)

        def stop(self) -> None:
            if self.control("stop", self.model.live):
                self.model.status = "finished"

        def abort(self) -> None:
            if self.control("abort", self.model.status in ("created", "running", "paused")):
                self.model.status = "aborted"

        # --- what always holds -----------------------------------------------------------

        @invariant()
        def reads_as_the_model(self) -> None:
            self.steps += 1
            read = self.session.read()
            assert read["status"] == self.model.status
            assert read["ended"] == (self.model.status in ENDED)
            assert read["control"] == self.model.control
            assert read["exercise_total"] == len(self.model.accepted)

        def teardown(self) -> None:
            # Once per run: the log is append-only, so its last replay covers every step's.
            s = self.session
            verified = s.client.get(s.url("/verify"), headers=s.clinician).json()
            assert verified["consistent"], verified

    return Lifecycle


def test_the_session_lifecycle_through_the_api(make_patient, make_session):
    run_state_machine_as_test(lifecycle(make_patient, make_session), settings=BOUNDS)
