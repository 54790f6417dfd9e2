"""The two experiments of Tapus 2008 as protocols."""

from __future__ import annotations

from app.adaptation import scripts
from app.adaptation.protocol import ALL_LEVELS, Protocol
from app.adaptation.space import OrdinalParameter, Space

TAPUS = (
    "Tapus, Tapus & Mataric 2008, Hands-off therapist robot behavior adaptation "
    "to user personality for post-stroke rehabilitation therapy"
)


def _measured(name: str, title: str, unit: str, values: tuple[float, ...]) -> OrdinalParameter:
    """Levels that are physical values, labelled with their unit."""
    return OrdinalParameter(
        name=name,
        title=title,
        labels=tuple(f"{v:g} {unit}" for v in values),
        values=values,
        unit=unit,
    )


def _distance(values: tuple[float, ...]) -> OrdinalParameter:
    # Tapus 2008, Table III (levels) and Table I (start at Id=1, step one level = 0.5 m).
    return _measured("distance", "Interaction distance", "m", values)


def _speed(values: tuple[float, ...]) -> OrdinalParameter:
    # Tapus 2008, Table III; Table I's step (0.1 m/s extrovert, 0.05 m/s introvert) is one level.
    return _measured("speed", "Robot speed", "m/s", values)


EXTROVERT_DISTANCES = (0.7, 1.2, 1.7)
INTROVERT_DISTANCES = (1.2, 1.7, 2.2)
EXTROVERT_SPEEDS = (0.1, 0.2, 0.3)
INTROVERT_SPEEDS = (0.1, 0.15, 0.2)


def _style(styles: dict[str, tuple[str, ...]]) -> OrdinalParameter:
    # Tapus 2008, Table II: four therapy styles per personality, start at Id=1.
    return OrdinalParameter(name="style", title="Therapy style", labels=tuple(styles))


TAPUS_EXP1 = Protocol(
    name="tapus-exp1",
    title="Therapy style, interaction distance and speed (Tapus 2008, Experiment 1)",
    citation=TAPUS + ", Sec. IV-B-1, Tables I-III",
    spaces={
        "extrovert": Space(
            (
                _style(scripts.EXTROVERT_STYLES),
                _distance(EXTROVERT_DISTANCES),
                _speed(EXTROVERT_SPEEDS),
            )
        ),
        "introvert": Space(
            (
                _style(scripts.INTROVERT_STYLES),
                _distance(INTROVERT_DISTANCES),
                _speed(INTROVERT_SPEEDS),
            )
        ),
    },
    scripts={"extrovert": scripts.EXTROVERT_STYLES, "introvert": scripts.INTROVERT_STYLES},
    script_parameter="style",
)

# Tapus 2008, Table IV: the robot's personality as voice gender and English accent.
VOICE = OrdinalParameter(
    name="voice",
    title="Voice",
    labels=(
        "Female with accent",
        "Male with accent",
        "Male without accent",
        "Female without accent",
    ),
    ordered=False,
)

TAPUS_EXP2 = Protocol(
    name="tapus-exp2",
    title="Voice, interaction distance and speed (Tapus 2008, Experiment 2)",
    citation=TAPUS + ", Sec. IV-B-2, Tables III-IV",
    spaces={
        "extrovert": Space((VOICE, _distance(EXTROVERT_DISTANCES), _speed(EXTROVERT_SPEEDS))),
        "introvert": Space((VOICE, _distance(INTROVERT_DISTANCES), _speed(INTROVERT_SPEEDS))),
    },
    scripts={
        "extrovert": {ALL_LEVELS: scripts.CHALLENGE_SCENARIO},
        "introvert": {ALL_LEVELS: scripts.NURTURING_SCENARIO},
    },
)
