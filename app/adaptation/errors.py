"""Errors the engine raises when it is given something it cannot use."""

from app.errors import Invalid


class AdaptationError(Invalid):
    """Invalid input to the adaptation engine; the message says what is wrong."""


class UnknownNameError(AdaptationError, LookupError):
    """A protocol, learner or cohort name that is not registered."""

    def __init__(self, kind: str, name: str, known: list[str]) -> None:
        super().__init__(f"unknown {kind} {name!r}; choose one of: {', '.join(sorted(known))}")
        self.kind = kind
        self.name = name
