"""The protocols, by name: each is one module and one ``register_protocol`` line here."""

from __future__ import annotations

from app.adaptation.checks import check_protocol
from app.adaptation.mitsunaga import MITSUNAGA_PROXEMICS
from app.adaptation.protocol import Protocol
from app.adaptation.registry import Registry
from app.adaptation.tapus import TAPUS_EXP1, TAPUS_EXP2

PROTOCOLS: Registry[Protocol] = Registry("protocol", check_protocol)


def register_protocol(protocol: Protocol) -> Protocol:
    """Make ``protocol`` available by its name; refuses a taken name or an unsound protocol."""
    return PROTOCOLS.register(protocol)


register_protocol(TAPUS_EXP1)
register_protocol(TAPUS_EXP2)
register_protocol(MITSUNAGA_PROXEMICS)

# The protocols a simulated exercising patient (app/simulation/patient.py) can run.
EXERCISE_PROTOCOLS = tuple(n for n, p in PROTOCOLS.items() if p.reward == "exercise-rate")


def get_protocol(name: str) -> Protocol:
    return PROTOCOLS.named(name)
