"""A registry of named things (protocols, learners): one name each, checked when registered."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

from app.adaptation.errors import AdaptationError, UnknownNameError

T = TypeVar("T")

# A name goes into URLs, JSON, the command line and file names: lowercase words and hyphens.
_NAME = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")


def check_name(kind: str, name: object) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise AdaptationError(
            f"{kind} name {name!r} must be lowercase letters and digits, in words joined by "
            "single hyphens, starting with a letter (e.g. 'tapus-exp1')"
        )
    return name


class Registry(Mapping[str, T], Generic[T]):
    """A read-only mapping of name to item, in registration order; ``register`` adds to it."""

    def __init__(self, kind: str, check: Callable[[T], str]) -> None:
        self.kind = kind
        # check(item) raises AdaptationError if the item is unsound, else returns its name.
        self._check = check
        self._items: dict[str, T] = {}

    def register(self, item: T) -> T:
        name = check_name(self.kind, self._check(item))
        if name in self._items:
            raise AdaptationError(f"a {self.kind} named {name!r} is already registered")
        self._items[name] = item
        return item

    def named(self, name: str) -> T:
        """The item registered as ``name``; an unknown name is an error listing the known ones."""
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, list(self._items)) from None

    def __getitem__(self, name: str) -> T:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)
