"""What every protocol and every learner must do, checked the same way for all of them.

``register_protocol`` runs ``check_protocol``; a learner's tests call ``check_learner`` with a
space it accepts, as Gymnasium's ``check_env``. Both are pure: seeded generators, no clock.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.gate import GATE_MODES
from app.adaptation.learners import LEARNERS, Learner, check_learner_class
from app.adaptation.learners.base import Counted
from app.adaptation.protocol import PERSONALITIES, Protocol
from app.adaptation.registry import check_name
from app.adaptation.rng import generator
from app.adaptation.space import Behaviour, Space

WINDOW_SECONDS = 30.0
# After a round trip, the windows check_learner plays on and compares.
CONTINUED = 3


def plain_json(value: Any, what: str) -> Any:
    """``value`` as it comes back from JSON text; refuses what json.dumps alone cannot write."""
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise AdaptationError(f"{what} is not plain JSON: {exc}") from None
    return json.loads(text)


# --- protocols --------------------------------------------------------------------------


def check_protocol(protocol: Protocol) -> str:
    """Refuse an unsound protocol with the reason; return its name."""
    if not isinstance(protocol, Protocol):
        raise AdaptationError(f"a protocol must be a Protocol, not {type(protocol).__name__}")
    name = check_name("protocol", protocol.name)

    def refuse(reason: str) -> AdaptationError:
        return AdaptationError(f"protocol {name!r}: {reason}")

    if not isinstance(protocol.title, str) or not protocol.title.strip():
        raise refuse("needs a title")
    if not isinstance(protocol.citation, str):
        raise refuse("citation must be text")
    for attr in ("window_seconds", "session_minutes"):
        value = getattr(protocol, attr)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise refuse(f"{attr} must be a number, not {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise refuse(f"{attr} must be a positive number, not {value!r}")
    if protocol.window_seconds > protocol.session_minutes * 60:
        raise refuse("a window is longer than the session")
    if protocol.gate not in GATE_MODES:
        raise refuse(f"gate must be one of {', '.join(GATE_MODES)}, not {protocol.gate!r}")
    spaces = [protocol.space(p) for p in PERSONALITIES]
    if any(not isinstance(space, Space) for space in spaces):
        raise refuse("every personality's parameters must be a Space")
    # Exports, charts and priors line parameters up by name across personalities.
    kinds = {tuple((p.name, p.to_json()["kind"]) for p in space.parameters) for space in spaces}
    if len(kinds) != 1:
        raise refuse("every personality needs the same parameters, by name and kind")
    for personality, space in zip(PERSONALITIES, spaces, strict=True):
        if Space.from_json(plain_json(space.to_json(), "a space")) != space:
            raise refuse(f"the {personality} space does not come back from its JSON")
        scripts = protocol.scripts[personality].values()
        if not all(isinstance(line, str) for lines in scripts for line in lines):
            raise refuse(f"the {personality} script lines must be text")
    if not isinstance(protocol.learner_defaults, Mapping):
        raise refuse("learner_defaults must map a learner's name to its options")
    for learner, options in protocol.learner_defaults.items():
        try:
            cls = LEARNERS.named(learner)
            for space in spaces:  # the defaults must make a working learner
                cls(space, generator(0), **options)
        except AdaptationError as exc:
            raise refuse(f"learner_defaults: {exc}") from None
    if protocol.schedule is not None:
        if not callable(protocol.schedule):
            raise refuse("schedule must be a function of (seed, window) or None")
        for window in range(3):
            plain_json(protocol.schedule(0, window), f"protocol {name!r}: a scheduled behaviour")
    plain_json(protocol.to_json(), f"protocol {name!r}")
    return name


# --- learners ---------------------------------------------------------------------------


class LearnerCheckFailed(AssertionError):
    """A learner does not behave as every learner must; the message says how."""


def _reward(seed: int, window: int, behaviour: Behaviour) -> tuple[float, Counted]:
    """A reproducible count for a window, higher for higher values: something to learn."""
    rate = 5.0 + sum(abs(float(v)) for v in behaviour)
    exercises = int(generator(np.random.SeedSequence([seed, window])).poisson(rate))
    start = window * WINDOW_SECONDS
    return float(exercises), Counted(exercises, start, start + WINDOW_SECONDS)


def _observed(window: int) -> bool:
    # Every fourth window the gate holds: the learner is shown a window it did not choose.
    return window % 4 == 3


def check_learner(
    cls: type[Learner],
    space: Space,
    *,
    options: Mapping[str, Any] | None = None,
    seed: int = 0,
    windows: int = 12,
) -> None:
    """Raise ``LearnerCheckFailed`` unless ``cls`` over ``space`` keeps the learner contract.

    ``ask()`` gives a behaviour of the space and keeps giving it until ``tell()``; the same
    seed and rewards give the same session; ``to_json()`` is plain JSON and ``from_json``
    continues from it exactly, at a window's end or with a window open; bad input is refused
    with ``AdaptationError`` and changes nothing. ``options`` are passed to the learner.
    """
    options = dict(options or {})
    try:
        check_learner_class(cls)
    except AdaptationError as exc:
        raise LearnerCheckFailed(str(exc)) from None
    name = cls.name

    def fail(reason: str) -> LearnerCheckFailed:
        return LearnerCheckFailed(f"learner {name!r}: {reason}")

    def make() -> Learner:
        return cls(space, generator(seed), **options)

    def refuses(what: str, action) -> None:
        try:
            action()
        except AdaptationError:
            return
        except Exception as exc:
            raise fail(f"{what} raised {type(exc).__name__}, not AdaptationError") from exc
        raise fail(f"{what} was accepted")

    def state(learner: Learner, when: str) -> dict[str, Any]:
        try:
            return plain_json(learner.to_json(), f"its state {when}")
        except AdaptationError as exc:
            raise fail(str(exc)) from None

    def restored(data: dict[str, Any], when: str) -> Learner:
        copy = cls.from_json(space, data)
        if state(copy, when) != data:
            raise fail(f"from_json(to_json()) {when} has a different state")
        return copy

    def play(
        learner: Learner, first: int, last: int, snapshots: dict | None = None, open_window=None
    ):
        """Windows first..last-1: what a user would see of each; ``snapshots`` gets the states."""
        seen = []
        for window in range(first, last):
            if snapshots is not None:
                snapshots[window] = {"end": state(learner, f"before window {window}")}
            if _observed(window):
                behaviour = learner.best()
                reward, counted = _reward(seed, window, behaviour)
                learner.observe(behaviour, reward, counted)
                seen.append(("observed", behaviour, None))
                continue
            behaviour = learner.ask()
            if open_window is not None and behaviour != open_window:
                raise fail(f"after a round trip with a window open, ask() gave {behaviour}")
            open_window = None
            if space.check(behaviour) != behaviour or not isinstance(behaviour, tuple):
                raise fail(f"ask() gave {behaviour!r}, not a behaviour of the space")
            if snapshots is not None:
                snapshots[window]["open"] = (behaviour, state(learner, f"in window {window}"))
            if learner.ask() != behaviour:
                raise fail("ask() changed before tell()")
            reward, counted = _reward(seed, window, behaviour)
            record = learner.tell(reward, counted)
            try:
                record = plain_json(record, "tell()'s record")
                summary = plain_json(learner.summary(), "summary()")
            except AdaptationError as exc:
                raise fail(str(exc)) from None
            best = learner.best()
            if space.check(best) != best:
                raise fail(f"best() gave {best!r}, not a behaviour of the space")
            if not isinstance(learner.surprised, bool):
                raise fail("surprised must be True or False")
            seen.append(("told", behaviour, record, best, summary))
        if snapshots is not None:
            snapshots[last] = {"end": state(learner, "at the end")}
        return seen

    learner = make()
    refuses("an unknown option", lambda: cls(space, generator(seed), **options, no_such_option=1))
    refuses("a start outside the space", lambda: cls(space, generator(seed), start=(), **options))
    refuses("tell() before ask()", lambda: learner.tell(1.0))
    first = learner.ask()
    if learner.ask() != first:
        raise fail("ask() changed before tell()")
    for bad in (math.nan, math.inf):
        refuses(f"tell({bad})", lambda bad=bad: learner.tell(bad))
    if learner.ask() != first or learner.windows_told != 0:
        raise fail("a refused tell() changed the open window")
    other = {**state(learner, "with a window open"), "learner": f"not-{name}"}
    refuses("another learner's state", lambda: cls.from_json(space, other))

    snapshots: dict[int, dict[str, Any]] = {}
    whole = play(make(), 0, windows, snapshots)
    if play(make(), 0, windows) != whole:
        raise fail("the same seed and rewards gave a different session")
    # Restored at every window's end and inside every open window, a learner must go on
    # as it would have: the same next behaviours, records and state.
    for split in range(1, windows):
        end = min(split + CONTINUED, windows)
        kept = snapshots[split]
        restarts = [(restored(kept["end"], f"after window {split}"), None)]
        if "open" in kept:
            pending, data = kept["open"]
            restarts.append((restored(data, f"in window {split}"), pending))
        for after, pending in restarts:
            where = f"window {split}" + (" (restored with it open)" if pending else "")
            if play(after, split, end, open_window=pending) != whole[split:end]:
                raise fail(f"restored at {where}, it continued differently")
            if state(after, "after the restart") != snapshots[end]["end"]:
                raise fail(f"restored at {where}, it reached a different state")
