"""What the session endpoints take and give; every field is described for the OpenAPI schema."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import AwareDatetime, BaseModel, ConfigDict, Field, create_model, model_validator

from app.adaptation.gate import GATE_MODES
from app.adaptation.learners import LEARNERS, session_option_learners
from app.sessions.machine import STATUSES

# NaN and Infinity are no measurement: refused, as JSON itself refuses them.
Strict = ConfigDict(extra="forbid", allow_inf_nan=False)
Sender = Literal["clinician", "scale", "robot", "mocap", "server"]


class _SessionSettings(BaseModel):
    """How the session runs; anything left out takes the default shown."""

    model_config = Strict

    session_minutes: float | None = Field(
        None, gt=0, le=240, description="session length, minutes (default: the protocol's)"
    )
    window_seconds: float | None = Field(
        None,
        ge=5,
        le=1800,
        description="adaptation window: one reward per window, seconds (default: the "
        "protocol's; for mitsunaga-proxemics one interaction behaviour)",
    )
    gate: Literal[GATE_MODES] | None = Field(  # type: ignore[valid-type]
        None,
        description="adapt only below a threshold: 'auto' (0.9 of the patient's own best), "
        "'fixed' (the threshold below) or 'off' (default: the protocol's)",
    )
    threshold: float | None = Field(
        None, gt=0, le=600, description="exercises per minute at which a fixed gate holds"
    )
    gate_fraction: float = Field(
        0.9, gt=0, le=1, description="share of the patient's best rate the auto gate holds at"
    )

    @model_validator(mode="after")
    def _threshold_goes_with_fixed(self) -> _SessionSettings:
        if self.gate == "fixed" and self.threshold is None:
            raise ValueError("gate 'fixed' needs a threshold (exercises per minute)")
        if self.gate != "fixed" and self.threshold is not None:
            raise ValueError("threshold applies only with gate 'fixed'")
        return self


OPTION_TYPES = {"integer": int, "number": float, "boolean": bool}


def _learner_fields() -> dict[str, Any]:
    """A settings field per option the learners let a session set (``session_options``)."""
    fields: dict[str, Any] = {}
    for option, names in session_option_learners().items():
        spec = LEARNERS[names[0]].session_options[option]
        bounds = {k: spec[k] for k in ("ge", "gt", "le", "lt") if k in spec}
        fields[option] = (
            OPTION_TYPES[spec["type"]] | None,
            Field(None, description=f"{' or '.join(names)} only: {spec['description']}", **bounds),
        )
    return fields


SessionSettingsIn = create_model(
    "SessionSettingsIn",
    __base__=_SessionSettings,
    __doc__=_SessionSettings.__doc__,
    **_learner_fields(),
    seed=(
        int | None,
        Field(None, ge=0, lt=2**31, description="random seed of the learner (default: random)"),
    ),
    start=(
        dict[str, int | float] | None,
        Field(
            None,
            description="behaviour to start from, e.g. where the last session ended "
            "({parameter: level}); default the protocol's initial behaviour",
        ),
    ),
    prior=(
        Literal["patient", "population", "none"] | None,
        Field(
            None,
            description="what the learner starts from: 'patient' (the patient's last finished "
            "session with this protocol, personality and learner), 'population' (other "
            "patients' as an aggregate) or 'none'; default 'patient' where there is one, else "
            "'population' from 20 patients on, else 'none' (docs/adaptation.md)",
        ),
    ),
)


class SessionCreate(BaseModel):
    model_config = Strict

    patient_id: int = Field(ge=1, le=2**31 - 1, description="the patient of this visit")
    protocol: str = Field(
        description="'tapus-exp1' (therapy style), 'tapus-exp2' (voice) or "
        "'mitsunaga-proxemics' (distances, gaze, timing and speed from motion capture)"
    )
    learner: str = Field(
        "thompson", description="'thompson' (Attune's), 'pgrl' (Tapus 2008), 'fixed' or 'random'"
    )
    clock: Literal["live", "simulated"] = Field(
        "live",
        description="'live': the server's clock; 'simulated': the client gives the time "
        "(demos, tests, replaying recorded data)",
    )
    settings: SessionSettingsIn = Field(
        default_factory=SessionSettingsIn, description="how the session runs"
    )


class At(BaseModel):
    """The time of an action, for simulated sessions; live sessions leave it out."""

    model_config = Strict

    at: AwareDatetime | None = Field(None, description="ISO 8601 time with a UTC offset")


class StopIn(At):
    reason: str | None = Field(
        None, max_length=500, description="why the session ended, in the clinician's words"
    )


class ClockIn(BaseModel):
    model_config = Strict

    now: AwareDatetime = Field(description="the simulated session's time now (ISO 8601)")


class ExerciseEventIn(BaseModel):
    model_config = Strict

    id: str = Field(
        min_length=1,
        max_length=128,
        pattern=r"^[A-Za-z0-9._:-]+$",
        description="idempotency key: the same event sent again is not counted twice",
    )
    occurred_at: AwareDatetime = Field(description="when the scale counted it (ISO 8601)")
    count: int = Field(1, ge=1, le=50, description="exercises (pencils) in this event")
    weight_grams: float | None = Field(
        None, ge=-100000, le=100000, description="the scale's stable reading, grams"
    )


class ExerciseBatchIn(BaseModel):
    model_config = Strict

    events: list[ExerciseEventIn] = Field(
        min_length=1, max_length=500, description="1-500 events, in any order"
    )


class HeldEventIn(ExerciseEventIn):
    reason: str = Field(min_length=1, max_length=300, description="why the server did not count it")
    estimated_at: AwareDatetime | None = Field(
        None,
        description="the bridge's best estimate of when it happened in the server's time "
        "(its own clock corrected by the offset it measured), if it differs from occurred_at",
    )


class PoseHeldIn(BaseModel):
    """Frames the server refused for their time, kept by the motion-capture bridge."""

    model_config = Strict

    id: str = Field(
        min_length=1, max_length=128, pattern=r"^[A-Za-z0-9._:-]+$", description="the spool key"
    )
    occurred_at: AwareDatetime = Field(description="the first frame's time (server time)")
    last_at: AwareDatetime = Field(description="the last frame's time")
    frames: int = Field(ge=1, le=3600, description="how many frames")
    reason: str = Field(min_length=1, max_length=300, description="why the server refused them")


class HeldFramesIn(BaseModel):
    model_config = Strict

    batches: list[PoseHeldIn] = Field(min_length=1, max_length=500, description="1-500 batches")


class HeldBatchIn(BaseModel):
    model_config = Strict

    events: list[HeldEventIn] = Field(min_length=1, max_length=500, description="1-500 events")


class HeldDecision(BaseModel):
    """What a ``held_resolved`` entry records: the event and the decision (the request's path)
    and who decided (its sign-in)."""

    model_config = Strict

    id: str = Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9._:-]+$")
    resolution: Literal["accepted", "discarded"]
    by: str = Field(min_length=1, max_length=64, description="the clinician's username")


class ExerciseResult(BaseModel):
    id: str = Field(description="the event's idempotency key")
    status: Literal["accepted", "duplicate", "rejected"] = Field(
        description="'accepted': counted now; 'duplicate': counted before; 'rejected': not "
        "counted, see reason (e.g. the session is paused or has finished)"
    )
    reason: str | None = Field(None, description="why an event was rejected")


class ExerciseResults(BaseModel):
    results: list[ExerciseResult] = Field(description="one result per event, in request order")
    exercise_total: int = Field(description="exercises counted in the session so far")


class OverrideIn(BaseModel):
    model_config = Strict

    parameters: dict[str, int | float] = Field(
        min_length=1,
        description="{parameter: level Id} to set by hand, e.g. {'style': 2}; a continuous "
        "parameter takes a value in its unit, e.g. {'social_distance': 1.3}",
    )


class NoteIn(BaseModel):
    model_config = Strict

    text: str = Field(min_length=1, max_length=2000, description="the clinician's note")


SURVEY_RATINGS = (
    "friendly",
    "energetic",
    "talkative",
    "assertive",
    "calm",
    "caring",
    "helpful",
    "annoying",
)


class SurveyIn(BaseModel):
    """The post-session survey of Tapus 2008 Sec. IV-B: stated preferences and Likert ratings."""

    model_config = Strict

    preferred: dict[str, int | float] = Field(
        description="the patient's stated preference per parameter: a level Id for a "
        "parameter with levels, e.g. {'style': 3, 'distance': 1, 'speed': 2}, a value in the "
        "parameter's unit for a continuous one, e.g. {'personal_distance': 0.65}"
    )
    acceptable: dict[str, tuple[float, float]] = Field(
        default_factory=dict,
        description="optional, per continuous parameter: the closest and farthest values the "
        "patient still finds acceptable (Mitsunaga 2008 Sec. III-C-4), e.g. "
        "{'personal_distance': [0.5, 0.95]}",
    )
    ratings: dict[str, int] = Field(
        default_factory=dict,
        description="7-point Likert agreement (1 strongly disagree .. 7 strongly agree) that "
        f"the robot was: {', '.join(SURVEY_RATINGS)}",
    )

    @model_validator(mode="after")
    def _known_ratings(self) -> SurveyIn:
        unknown = set(self.ratings) - set(SURVEY_RATINGS)
        if unknown:
            raise ValueError(
                f"unknown ratings {sorted(unknown)}; known: {', '.join(SURVEY_RATINGS)}"
            )
        for item, value in self.ratings.items():
            if not 1 <= value <= 7:
                raise ValueError(f"rating {item!r} must be 1-7, not {value}")
        return self


class ScaleHealthIn(BaseModel):
    """The scale bridge's report on itself and the balance, shown on the dashboard."""

    model_config = Strict

    status: Literal["ok", "warning", "error"] = Field(description="overall state")
    problems: list[str] = Field(
        default_factory=list,
        max_length=20,
        description="what is wrong, in words: e.g. 'scale silent for 12 s'",
    )
    spool: int = Field(0, ge=0, description="events waiting in the bridge's spool")
    held: int = Field(
        0, ge=0, description="events the server did not count, held for a clinician to decide"
    )
    last_reading_grams: float | None = Field(None, description="the last stable weight")
    seconds_since_reading: float | None = Field(
        None, ge=0, description="seconds since the balance last sent a reading"
    )


class MocapHealthIn(BaseModel):
    """The motion-capture bridge's report on itself and its frames, shown on the dashboard."""

    model_config = Strict

    status: Literal["ok", "warning", "error"] = Field(description="overall state")
    problems: list[str] = Field(
        default_factory=list, max_length=20, description="what is wrong, in words"
    )
    spool: int = Field(0, ge=0, description="pose batches waiting in the bridge's spool")
    held: int = Field(0, ge=0, description="batches of refused frames held for a clinician")
    frames_read: int = Field(0, ge=0, description="frames read from the capture so far")
    frames_refused: int = Field(0, ge=0, description="frames the server refused so far")
    seconds_since_frame: float | None = Field(
        None, ge=0, description="seconds since the capture last gave a frame"
    )


class RobotStatusIn(BaseModel):
    """The robot's report: which command it performs and whether it can."""

    model_config = Strict

    command_version: int = Field(
        strict=True,
        ge=0,
        le=2**31 - 1,
        description="the `version` of the robot-command it performs now",
    )
    healthy: bool = Field(
        strict=True, description="whether it can perform it (motors, speech, sensors)"
    )
    detail: str | None = Field(
        None, max_length=500, description="what it says about itself, e.g. 'battery 15%'"
    )
    at: AwareDatetime | None = Field(
        None, description="simulated sessions: the session's time of the report (ISO 8601)"
    )


# Motion capture's frames: not allow_inf_nan=False, the tracker's checks judge them.
PoseStrict = ConfigDict(extra="forbid")


class PoseIn(BaseModel):
    model_config = PoseStrict

    x: float = Field(description="forehead position on the horizontal plane, mm")
    y: float = Field(description="forehead position on the horizontal plane, mm")
    heading: float = Field(description="where the face points: radians counter-clockwise from x")


class PoseSampleIn(BaseModel):
    model_config = PoseStrict

    t: AwareDatetime = Field(description="when the frame was captured (ISO 8601)")
    human: PoseIn = Field(description="the person's forehead")
    robot: PoseIn = Field(description="the robot's forehead")


class PoseBatchIn(BaseModel):
    model_config = PoseStrict

    batch_id: Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9._:-]+$")] = (
        Field(description="idempotency key: the same batch sent again is not counted twice")
    )
    samples: list[PoseSampleIn] = Field(
        min_length=1, max_length=3600, description="1-3600 frames (up to a minute at 60 Hz)"
    )


class ParameterValue(BaseModel):
    name: str = Field(description="parameter name, e.g. 'style', 'distance', 'speed'")
    level: int | None = Field(description="level Id as in the paper's tables, from 1")
    label: str = Field(description="what the level is called, e.g. 'Coach-like' or '0.7 m'")
    value: float | None = Field(description="physical value, if the level has one")
    unit: str | None = Field(description="unit of value: 'm', 'm/s'")


class WindowRead(BaseModel):
    index: int = Field(description="window number, from 0")
    start: float = Field(description="session seconds at which it opened")
    end: float = Field(description="session seconds at which it closed")
    behaviour: dict[str, int | float] = Field(description="{parameter: level} run in it")
    trial: bool = Field(description="whether it was a learner's trial (else holding)")
    exercises: int = Field(description="exercises counted in it")
    rate: float = Field(description="exercises per minute")
    reward: float = Field(description="what the learner was told: counted rate per nominal window")
    told: bool = Field(description="whether the learner learnt from it (not if cut short)")
    movement_mm: float | None = Field(
        None, description="motion capture: the person's movement in it, mm (Mitsunaga 2008)"
    )
    gaze_fraction: float | None = Field(
        None, description="motion capture: share of it the person looked at the robot"
    )
    adapting: bool = Field(description="whether the gate let the learner adapt after it")


class RobotReadiness(BaseModel):
    state: Literal["ready", "behind", "unhealthy", "missing"] = Field(
        description="'ready': performs the current command; 'behind': performs an older one; "
        "'unhealthy': says it cannot perform; 'missing': not heard for 15 s"
    )
    last_seen: datetime | None = Field(description="server time of its last robot-status")
    command_version: int | None = Field(description="the command version it last confirmed")
    detail: str | None = Field(description="what it last said about itself")


class BridgeReadiness(BaseModel):
    state: Literal["ready", "unhealthy", "missing"] = Field(
        description="'ready': working; 'unhealthy': its bridge reports an error; "
        "'missing': not heard (health or events) for 15 s"
    )
    last_seen: datetime | None = Field(description="server time it was last heard")
    detail: str | None = Field(description="the problems its bridge last reported")


class DevicesRead(BaseModel):
    robot: RobotReadiness = Field(description="the robot, from its robot-status reports")
    scale: BridgeReadiness = Field(description="the scale, from its health and exercises")
    mocap: BridgeReadiness | None = Field(
        None, description="motion capture, from its health and frames (sessions scored by it)"
    )
    checked_at: datetime = Field(
        description="server time of this read: nothing in the stream marks a device going "
        "quiet, so read the session again every few seconds"
    )


class SessionRead(BaseModel):
    id: int = Field(description="the session's id")
    patient_id: int = Field(description="the patient of this visit")
    clinician_id: int = Field(description="the clinician whose patient it is")
    protocol: str = Field(description="the protocol it runs, e.g. 'tapus-exp1'")
    learner: str = Field(description="the learner that adapts the robot")
    clock: Literal["live", "simulated"] = Field(description="whose clock the session follows")
    personality: Literal["extrovert", "introvert"] = Field(
        description="from the patient's latest intake; picks the parameter set"
    )
    status: Literal[STATUSES] = Field(  # type: ignore[valid-type]
        description="where the session is in its life"
    )
    ended: bool = Field(description="whether it has ended (finished or aborted): no more inputs")
    end_reason: str | None = Field(
        description="why it ended (the clinician's reason, or 'session length reached'); "
        "null while it has not"
    )
    settings: dict[str, Any] = Field(description="the settings in force, defaults filled in")
    created_at: datetime = Field(description="server time it was created")
    started_at: datetime | None = Field(description="session clock time of the start")
    clock_time: datetime | None = Field(description="the session's clock: the last time it saw")
    active_seconds: float = Field(description="session time so far, pauses left out")
    session_seconds: float = Field(description="session length")
    exercise_total: int = Field(description="exercises counted so far")
    behaviour: list[ParameterValue] = Field(description="what the robot does now")
    behaviour_version: int = Field(description="changes whenever the behaviour changes")
    trial: bool = Field(description="whether the running window is a learner's trial")
    adapting: bool = Field(description="whether the gate lets the learner adapt")
    gate_message: str = Field(description="why the robot adapts or holds, in words")
    control: Literal["learner", "override", "frozen"] = Field(
        description="who decides the behaviour: the learner, a clinician's override, or "
        "nobody (learning frozen)"
    )
    window: dict[str, Any] | None = Field(
        description="the running window: index, start, end, exercises, ends_at"
    )
    learner_summary: dict[str, Any] = Field(description="where the learner stands")
    windows: list[WindowRead] = Field(description="every closed window")
    last_seq: int = Field(description="sequence number of the newest log entry")
    scale_health: dict[str, Any] | None = Field(
        description="the scale bridge's latest report the log kept (a change, or every "
        "30 s), with the time it was made ('at')"
    )
    mocap_health: dict[str, Any] | None = Field(
        None,
        description="the motion-capture bridge's latest report the log kept, as scale_health "
        "(sessions scored by motion capture)",
    )
    survey: dict[str, Any] | None = Field(
        description="the patient's survey, if recorded: preferred levels and ratings"
    )
    prior: dict[str, Any] = Field(
        description="where the learner started from: {source: patient|population|none, "
        "sessions: [the patient's earlier session ids], patients: how many patients}"
    )
    devices: DevicesRead = Field(description="whether the robot and the scale are ready")
    archived: bool = Field(description="whether it is archived (hidden from the list)")
    archived_at: datetime | None = Field(description="server time it was archived")


class SessionCreated(SessionRead):
    scale_token: str = Field(description="the scale's device token; shown only now")
    robot_token: str = Field(description="the robot's device token; shown only now")
    mocap_token: str | None = Field(
        None,
        description="the motion-capture device's token, for a protocol scored by it "
        "(mitsunaga-proxemics); shown only now",
    )


class RobotCommand(BaseModel):
    session_id: int = Field(description="the session's id")
    status: str = Field(description="session status; the robot acts only while 'running'")
    ended: bool = Field(description="whether the session has ended: the robot may stop polling")
    version: int = Field(description="changes whenever the behaviour changes")
    protocol: str = Field(description="the protocol the session runs")
    personality: str = Field(description="the patient's personality, extrovert or introvert")
    parameters: list[ParameterValue] = Field(description="the behaviour to perform now")
    script: list[str] = Field(description="lines to say in this style or voice")
    interaction: dict[str, Any] | None = Field(
        None,
        description="mitsunaga-proxemics: the interaction behaviour to perform now (key, "
        "title, distance_class, active_parameters, lines); one per window",
    )
    trial: bool = Field(description="whether this is a learner's trial")
    adapting: bool = Field(description="whether the gate lets the learner adapt")


class EventRead(BaseModel):
    seq: int = Field(description="per-session sequence number, from 1")
    type: str = Field(description="what happened, e.g. 'exercise_counted', 'window_closed'")
    at: datetime = Field(description="session clock time of the entry")
    recorded_at: datetime = Field(description="server time it was stored")
    data: dict[str, Any] = Field(description="what the entry says; depends on its type")


class EventTypeRead(BaseModel):
    type: str = Field(description="the log entry's type, as a stream names its events")
    label: str = Field(description="what a clinician calls it")
    sent_by: Sender = Field(
        description="who sends it; 'server': the session derives it from what others sent"
    )
    ends_session: bool = Field(description="whether it ends the session")
    marks_timeline: bool = Field(description="whether the timeline marks it")


class EventTypes(BaseModel):
    items: list[EventTypeRead] = Field(description="every type a session's log holds")


class VerifyRead(BaseModel):
    entries: int = Field(description="entries in the log")
    consistent: bool = Field(description="replaying the log gave the stored state exactly")
    mismatches: list[str] = Field(description="where the replay differs, if anywhere")


class SessionSummary(BaseModel):
    """One row of the list of sessions: read from the session's row, not its log."""

    id: int = Field(description="the session's id")
    patient_id: int = Field(description="the patient of this visit")
    patient_code: str = Field(description="the patient's code")
    clinician_id: int = Field(description="the clinician whose patient it is")
    protocol: str = Field(description="the protocol it runs")
    learner: str = Field(description="the learner that adapts the robot")
    clock: Literal["live", "simulated"] = Field(description="whose clock the session follows")
    personality: Literal["extrovert", "introvert"] = Field(description="the parameter set")
    status: Literal[STATUSES] = Field(  # type: ignore[valid-type]
        description="where the session is in its life"
    )
    created_at: datetime = Field(description="server time it was created")
    started_at: datetime | None = Field(description="session clock time of the start")
    ended_at: datetime | None = Field(description="when it finished, stopped or was aborted")
    updated_at: datetime = Field(description="server time of its last change")
    session_seconds: float = Field(description="session length")
    exercise_total: int = Field(description="exercises counted")
    windows_closed: int = Field(description="windows closed so far")
    active_seconds: float = Field(
        description="session time reached at its last logged entry, pauses left out"
    )
    behaviour: list[ParameterValue] | None = Field(
        description="where the robot is (for an ended session: where it settled); "
        "null before the start"
    )
    last_seq: int = Field(description="sequence number of the newest log entry")
    ended: bool = Field(description="whether it has ended (finished or aborted)")
    archived: bool = Field(description="whether it is archived (hidden from the default list)")
    archived_at: datetime | None = Field(description="server time it was archived")


class SessionPage(BaseModel):
    items: list[SessionSummary] = Field(description="sessions, newest first")
    next_cursor: str | None = Field(
        description="pass as ?cursor= for the next page; null on the last page"
    )
    total: int = Field(description="how many sessions match the filters, on every page")
