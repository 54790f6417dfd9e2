"""Personality intake instruments and their scoring (Tapus 2008 Sec. IV-B: extrovert/introvert)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

from app.errors import Invalid

KINDS = ("questionnaire", "scale-scores")
KEYS = ("+", "-")
EXTROVERT = "extrovert"
INTROVERT = "introvert"

# Eysenck & Eysenck 1964: each EPI form has 24 E items, 24 N items and 9 Lie items.
EPI_LIE_FLAG = 5

IPIP_RESPONSE_LABELS = (
    "Very inaccurate",
    "Moderately inaccurate",
    "Neither accurate nor inaccurate",
    "Moderately accurate",
    "Very accurate",
)

IPIP_INSTRUCTIONS = (
    "Describe yourself as you generally are now, not as you would like to be in the future. "
    "Think of other people you know of about your age and compare yourself with them honestly. "
    "Read each statement and choose how accurately it describes you. There are no right or "
    "wrong answers; your first reaction is usually the best one."
)

NOT_A_DIAGNOSIS = (
    "A single trait score is not a diagnosis: the extrovert/introvert split only chooses the "
    "robot's starting interaction style, and the robot keeps adapting during the session."
)


class IntakeError(Invalid):
    """Invalid intake input; the message says exactly what is wrong."""


@dataclass(frozen=True)
class Item:
    """One questionnaire statement and its keying ("+" scores as answered, "-" reversed)."""

    number: int
    text: str
    keyed: str

    def __post_init__(self) -> None:
        if self.keyed not in KEYS:
            raise IntakeError(f"item {self.number} must be keyed '+' or '-', not {self.keyed!r}")

    def to_json(self) -> dict[str, Any]:
        """The item as plain JSON."""
        return {"number": self.number, "text": self.text, "keyed": self.keyed}


@dataclass(frozen=True)
class Scale:
    """One scale score that is typed in from a scored paper form (EPI E, N, L)."""

    key: str
    title: str
    minimum: int
    maximum: int

    def to_json(self) -> dict[str, Any]:
        """The scale as plain JSON."""
        return {
            "key": self.key,
            "title": self.title,
            "minimum": self.minimum,
            "maximum": self.maximum,
        }


@dataclass(frozen=True)
class Instrument:
    """A personality instrument: a questionnaire to answer or scale scores to type in."""

    # minimum, maximum and midpoint bound the extraversion score that decides the split;
    # scales lists what a "scale-scores" instrument takes, since it has no items to show.

    name: str
    version: str
    title: str
    citation: str
    instructions: str
    caveats: tuple[str, ...]
    kind: str  # "questionnaire" or "scale-scores"
    items: tuple[Item, ...]
    response_labels: tuple[str, ...]
    minimum: int
    maximum: int
    midpoint: float
    scales: tuple[Scale, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise IntakeError(f"instrument {self.name!r}: kind must be one of {KINDS}")
        if self.kind == "questionnaire":
            numbers = [item.number for item in self.items]
            if numbers != list(range(1, len(self.items) + 1)):
                raise IntakeError(f"instrument {self.name!r}: items must be numbered 1..n")
            if not self.response_labels:
                raise IntakeError(f"instrument {self.name!r} needs response labels")
            # The score range follows from the items, so a typo in either is caught here.
            expected = (len(self.items), len(self.items) * len(self.response_labels))
            if (self.minimum, self.maximum) != expected:
                raise IntakeError(f"instrument {self.name!r}: range must be {expected}")
        elif self.items or not self.scales:
            raise IntakeError(f"instrument {self.name!r}: scale scores take scales, not items")
        if self.midpoint != (self.minimum + self.maximum) / 2:
            raise IntakeError(f"instrument {self.name!r}: midpoint must be halfway")

    def to_json(self) -> dict[str, Any]:
        """Everything a UI needs to show the instrument, as plain JSON."""
        return {
            "name": self.name,
            "version": self.version,
            "title": self.title,
            "citation": self.citation,
            "instructions": self.instructions,
            "caveats": list(self.caveats),
            "kind": self.kind,
            "items": [item.to_json() for item in self.items],
            "responses": [
                {"value": value, "label": label}
                for value, label in enumerate(self.response_labels, start=1)
            ],
            "scales": [scale.to_json() for scale in self.scales],
            "minimum": self.minimum,
            "maximum": self.maximum,
            "midpoint": self.midpoint,
            "default_threshold": self.midpoint,
        }


@dataclass
class IntakeResult:
    """A scored intake: the scores, the extraversion split and any quality flags."""

    instrument: str
    version: str
    scores: dict[str, int | float]
    extraversion: float
    threshold: float
    personality: str
    flags: list[dict[str, str]] = field(default_factory=list)
    answers: list[int] | None = None

    def to_json(self) -> dict[str, Any]:
        """The result as plain JSON (json.dumps works on it)."""
        return {
            "instrument": self.instrument,
            "version": self.version,
            "scores": dict(self.scores),
            "extraversion": self.extraversion,
            "threshold": self.threshold,
            "personality": self.personality,
            "flags": [dict(flag) for flag in self.flags],
            "answers": None if self.answers is None else list(self.answers),
        }


def _items(*entries: tuple[str, str]) -> tuple[Item, ...]:
    return tuple(Item(number, text, keyed) for number, (text, keyed) in enumerate(entries, 1))


EPI = Instrument(
    name="epi",
    version="1",
    title="Eysenck Personality Inventory (scale scores from a paper form)",
    citation=(
        "Eysenck, H. J., & Eysenck, S. B. G. (1964). Manual of the Eysenck Personality "
        "Inventory. London: University of London Press."
    ),
    instructions=(
        "Enter the E (extraversion, 0-24), N (neuroticism, 0-24) and L (Lie, 0-9) scale "
        "scores from the patient's scored paper EPI form, as whole numbers."
    ),
    caveats=(
        "The EPI items are copyrighted (© 1964 H. J. and S. B. G. Eysenck) and are not "
        "reproduced here; use a licensed paper form and type in its scale scores.",
        f"A Lie (L) score of {EPI_LIE_FLAG} or more is flagged: the answers may be faking good "
        "(answering as the person would like to be seen), so interpret E and N with care.",
        NOT_A_DIAGNOSIS,
    ),
    kind="scale-scores",
    items=(),
    response_labels=(),
    minimum=0,
    maximum=24,
    midpoint=12.0,
    scales=(
        Scale("E", "Extraversion", 0, 24),
        Scale("N", "Neuroticism", 0, 24),
        Scale("L", "Lie", 0, 9),
    ),
)

IPIP_BIG5_EXTRAVERSION_10 = Instrument(
    name="ipip-big5-extraversion-10",
    version="1",
    title="IPIP Big-Five factor markers: Extraversion (10 items)",
    citation=(
        "Goldberg, L. R. (1992). The development of markers for the Big-Five factor "
        "structure. Psychological Assessment, 4(1), 26-42. Items from the International "
        "Personality Item Pool (https://ipip.ori.org/), public domain; Goldberg, L. R., et al. "
        "(2006). Journal of Research in Personality, 40, 84-96."
    ),
    instructions=IPIP_INSTRUCTIONS,
    caveats=(
        "IPIP scales are public-domain research instruments, not clinical tests.",
        NOT_A_DIAGNOSIS,
    ),
    kind="questionnaire",
    # The IPIP 50-item order alternates positively and negatively keyed items.
    items=_items(
        ("Am the life of the party.", "+"),
        ("Don't talk a lot.", "-"),
        ("Feel comfortable around people.", "+"),
        ("Keep in the background.", "-"),
        ("Start conversations.", "+"),
        ("Have little to say.", "-"),
        ("Talk to a lot of different people at parties.", "+"),
        ("Don't like to draw attention to myself.", "-"),
        ("Don't mind being the center of attention.", "+"),
        ("Am quiet around strangers.", "-"),
    ),
    response_labels=IPIP_RESPONSE_LABELS,
    minimum=10,
    maximum=50,
    midpoint=30.0,
)

MINI_IPIP_EXTRAVERSION = Instrument(
    name="mini-ipip-extraversion",
    version="1",
    title="Mini-IPIP: Extraversion (4 items)",
    citation=(
        "Donnellan, M. B., Oswald, F. L., Baird, B. M., & Lucas, R. E. (2006). The Mini-IPIP "
        "scales: Tiny-yet-effective measures of the Big Five factors of personality. "
        "Psychological Assessment, 18(2), 192-203. Items from the International Personality "
        "Item Pool (https://ipip.ori.org/), public domain."
    ),
    instructions=IPIP_INSTRUCTIONS,
    caveats=(
        "IPIP scales are public-domain research instruments, not clinical tests.",
        "With only 4 items the Mini-IPIP is less reliable than longer scales; a score near "
        "the midpoint says little either way.",
        NOT_A_DIAGNOSIS,
    ),
    kind="questionnaire",
    items=_items(
        ("Am the life of the party.", "+"),
        ("Don't talk a lot.", "-"),
        ("Talk to a lot of different people at parties.", "+"),
        ("Keep in the background.", "-"),
    ),
    response_labels=IPIP_RESPONSE_LABELS,
    minimum=4,
    maximum=20,
    midpoint=12.0,
)

INSTRUMENTS: dict[str, Instrument] = {
    instrument.name: instrument
    for instrument in (EPI, IPIP_BIG5_EXTRAVERSION_10, MINI_IPIP_EXTRAVERSION)
}


def _instrument(name: object) -> Instrument:
    instrument = INSTRUMENTS.get(name) if isinstance(name, str) else None
    if instrument is None:
        raise IntakeError(f"unknown instrument {name!r}; choose one of: {', '.join(INSTRUMENTS)}")
    return instrument


def _whole(value: object, what: str) -> int:
    # bool is an int subclass, but True is not a score a person typed in.
    if isinstance(value, bool) or not isinstance(value, Real):
        raise IntakeError(f"{what} must be a whole number, not {value!r}")
    if isinstance(value, int):
        return value
    number = float(value)
    if not number.is_integer():
        raise IntakeError(f"{what} must be a whole number, not {value!r}")
    return int(number)


def _threshold(instrument: Instrument, threshold: object) -> float:
    if threshold is None:
        return float(instrument.midpoint)
    if isinstance(threshold, bool) or not isinstance(threshold, Real):
        raise IntakeError(f"threshold must be a number, not {threshold!r}")
    value = float(threshold)
    if math.isnan(value) or not instrument.minimum <= value <= instrument.maximum:
        raise IntakeError(
            f"{instrument.name} threshold must be {instrument.minimum}-{instrument.maximum}, "
            f"not {threshold!r}"
        )
    return value


def _personality(extraversion: float, threshold: float) -> str:
    # At the threshold counts as extrovert, so the scale midpoint itself is extrovert.
    return EXTROVERT if extraversion >= threshold else INTROVERT


def score_epi(scores: Mapping[str, Any], threshold: float = 12) -> IntakeResult:
    """Check EPI scale scores typed in from a paper form and split on E (Tapus 2008 Sec. IV-B)."""
    instrument = EPI
    if not isinstance(scores, Mapping):
        raise IntakeError(f"epi scores must be a mapping of E, N and L, not {scores!r}")
    known = [scale.key for scale in instrument.scales]
    unknown = [key for key in scores if key not in known]
    if unknown:
        raise IntakeError(f"unknown epi scale {unknown[0]!r}; the scales are {', '.join(known)}")
    missing = [key for key in known if key not in scores]
    if missing:
        raise IntakeError(f"epi scores are missing {', '.join(missing)}")
    checked: dict[str, int | float] = {}
    for scale in instrument.scales:
        value = _whole(scores[scale.key], scale.key)
        if not scale.minimum <= value <= scale.maximum:
            raise IntakeError(f"{scale.key} must be {scale.minimum}-{scale.maximum}, not {value}")
        checked[scale.key] = value
    limit = _threshold(instrument, threshold)
    flags = []
    if checked["L"] >= EPI_LIE_FLAG:
        flags.append(
            {
                "code": "lie_scale_high",
                "message": (
                    f"Lie score {checked['L']} is {EPI_LIE_FLAG} or more: the answers may be "
                    "faking good (answering as the person would like to be seen). Interpret "
                    "E and N with care."
                ),
            }
        )
    extraversion = float(checked["E"])
    return IntakeResult(
        instrument=instrument.name,
        version=instrument.version,
        scores=checked,
        extraversion=extraversion,
        threshold=limit,
        personality=_personality(extraversion, limit),
        flags=flags,
        answers=None,
    )


def score_ipip(name: str, answers: Sequence[int], threshold: float | None = None) -> IntakeResult:
    """Score an IPIP questionnaire: reverse-keyed items score 6 - answer, the scale is the sum."""
    instrument = _instrument(name)
    if instrument.kind != "questionnaire":
        raise IntakeError(f"{instrument.name} takes scale scores, not answers")
    # A string is a Sequence too, but "1234" is not four answers.
    if isinstance(answers, str | bytes) or not isinstance(answers, Sequence):
        raise IntakeError(f"{instrument.name} answers must be a list of numbers, not {answers!r}")
    if len(answers) != len(instrument.items):
        raise IntakeError(
            f"{instrument.name} has {len(instrument.items)} items; got {len(answers)} answers"
        )
    top = len(instrument.response_labels)
    checked = []
    total = 0
    for item, answer in zip(instrument.items, answers, strict=True):
        what = f"answer to item {item.number} ({item.text!r})"
        value = _whole(answer, what)
        if not 1 <= value <= top:
            raise IntakeError(f"{what} must be 1-{top}, not {value}")
        checked.append(value)
        total += value if item.keyed == "+" else top + 1 - value
    limit = _threshold(instrument, threshold)
    return IntakeResult(
        instrument=instrument.name,
        version=instrument.version,
        scores={"extraversion": total},
        extraversion=float(total),
        threshold=limit,
        personality=_personality(total, limit),
        flags=[],
        answers=checked,
    )


def score_intake(
    instrument: str,
    *,
    scores: Mapping[str, Any] | None = None,
    answers: Sequence[int] | None = None,
    threshold: float | None = None,
) -> IntakeResult:
    """Score any registered instrument: scale scores for the EPI, answers for a questionnaire."""
    chosen = _instrument(instrument)
    if chosen.kind == "scale-scores":
        if answers is not None:
            raise IntakeError(f"{chosen.name} takes scale scores (E, N, L), not answers")
        if scores is None:
            raise IntakeError(f"{chosen.name} needs scale scores E, N and L")
        return score_epi(scores, chosen.midpoint if threshold is None else threshold)
    if scores is not None:
        raise IntakeError(
            f"{chosen.name} takes answers to its {len(chosen.items)} items, not scale scores"
        )
    if answers is None:
        raise IntakeError(f"{chosen.name} needs answers to its {len(chosen.items)} items")
    return score_ipip(chosen.name, answers, threshold)
