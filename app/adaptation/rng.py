"""Random generators whose exact state goes to and from JSON."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError


def generator(seed: int | np.random.SeedSequence) -> np.random.Generator:
    """A PCG64 generator from a seed or a SeedSequence."""
    return np.random.Generator(np.random.PCG64(seed))


def rng_to_json(rng: np.random.Generator) -> dict[str, Any]:
    return rng.bit_generator.state


def rng_from_json(state: dict[str, Any]) -> np.random.Generator:
    name = state.get("bit_generator") if isinstance(state, dict) else None
    bit_generator_class = getattr(np.random, str(name), None)
    if bit_generator_class is None or not isinstance(bit_generator_class, type):
        raise AdaptationError(f"unknown random bit generator {name!r}")
    bit_generator = bit_generator_class()
    bit_generator.state = state
    return np.random.Generator(bit_generator)
