"""How well could a first session do? A learner told everything but the preferences.

Usage (efficiency of the first session, the benchmark's patients, noise and oracle;
docs/adaptation.md, "How far can a first session go" and "How far can later sessions go"):

    PYTHONPATH=. python scripts/first_session_bound.py --cohort tapus2008 --seeds 7,11,23 \
        --patients 100 [--prior uniform|cohort] [--policy lookahead|greedy] [--rate unknown] \
        [--sessions K [--afresh]]
    PYTHONPATH=. python scripts/first_session_bound.py --learner thompson \
        [--told sensitivities,rate,fatigue]

The informed learner is told the simulated patient's fresh rate, sensitivities, fatigue,
distraction and over-dispersion (app/simulation/patient.py); only the preferred behaviour
is unknown, a posterior over every behaviour of the space (36 for tapus-exp1), updated
exactly with the counts' negative-binomial likelihood. Each window it runs the action of
a lookahead: run behaviour a for the next m windows (m = 1, 2, 4, 8 or the rest of the
session), observe their summed count, then hold the behaviour best under that posterior
for the rest of the session, a change's distraction counted; it runs the a of the best
(a, m) and plans afresh after every window (the finite-horizon knowledge gradient with
Frazier and Powell's KG(*) batches, replanned as in rollout). ``--policy greedy`` runs the
behaviour best under the posterior instead. With ``--prior cohort`` it is also told the
cohort's distribution of preferences (per personality); with ``uniform`` it starts from
every behaviour equally likely. ``--first start`` runs the protocol's start in the first
window, as Thompson does. ``--rate unknown`` leaves the fresh rate to be learnt, from
Thompson's Gamma prior. ``--sessions K`` plays each patient's K sessions in a row as
``attune bench adaptation --sessions K`` does (the same visits: stable preferences, that
day's rate), the informed learner told each session's truth and starting session k+1 from
its exact posterior over the preferences at the end of session k (the rate, if unknown, is
learnt afresh: it changes between sessions); ``--afresh`` starts every session from the
prior instead. ``--learner thompson`` runs the current Thompson's first session
(the benchmark's to the digit with nothing told), its prior pinning what ``--told`` names.
Bench-only: it needs what only a simulation knows.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.engine import Engine
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.learners.thompson import FATIGUE, SENSITIVITIES, Thompson
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.adaptation.space import Behaviour, Space
from app.arguments import positive_int
from app.bench.adaptation import ORACLE, patient_seeds, patient_visits, simulate
from app.simulation.cohorts import Cohort, builtin_cohort, load_cohort_file
from app.simulation.patient import SimulatedPatient, _fatigue_integral
from app.simulation.session import SessionSettings, play_windows

BATCHES = (1, 2, 4, 8)
# Thompson's prior on the fresh rate (app/adaptation/learners/thompson.py), for rate "unknown".
BASE_SHAPE, BASE_RATE = 1.0, 0.01


class Informed(Learner):
    """Knows the patient but for their preferred behaviour; chooses by a lookahead."""

    name = "informed"
    summary_line = "told everything but the preferences (bench-only bound)"
    option_defaults = MappingProxyType(
        {
            "patient": None,
            "settings": None,
            "prior": None,
            "policy": "lookahead",
            "rate": "known",
            "first": "choose",
        }
    )

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        patient: SimulatedPatient = self.options["patient"]
        settings: SessionSettings = self.options["settings"]
        ranges = [p.levels for p in space.parameters]
        self.behaviours = [tuple(b) for b in itertools.product(*ranges)]
        # match[a, p]: the share of the fresh rate behaviour a keeps for preference p.
        self.match = np.ones((len(self.behaviours), len(self.behaviours)))
        for a, run in enumerate(self.behaviours):
            for p, pref in enumerate(self.behaviours):
                for par, x, y in zip(space.parameters, run, pref, strict=True):
                    s = patient.sensitivity.get(par.name, 0.0)
                    self.match[a, p] *= (1 - s) ** par.steps_between(x, y)
        if patient.distraction_seconds > settings.window_seconds:
            # self.lost holds a change's distraction within its own window only.
            raise SystemExit("a distraction longer than a window is not modelled here")
        windows = math.ceil(settings.minutes * 60 / settings.window_seconds - 1e-9)
        spans = [
            (
                w * settings.window_seconds,
                min(settings.minutes * 60, (w + 1) * settings.window_seconds),
            )
            for w in range(windows)
        ]
        per_second = patient.rate / 60.0
        # Expected count at the preferred behaviour per window, unchanged / just changed.
        self.plain = np.array(
            [per_second * _fatigue_integral(patient.fatigue, a, b) for a, b in spans]
        )
        self.lost = np.array(
            [
                per_second
                * patient.distraction_drop
                * _fatigue_integral(patient.fatigue, a, min(b, a + patient.distraction_seconds))
                for a, b in spans
            ]
        )
        self.k = patient.overdispersion
        prior = self.options["prior"]
        weights = (
            np.ones(len(self.behaviours))
            if prior is None
            else np.array([prior.get(b, 0.0) for b in self.behaviours], dtype=float)
        )
        self.log_post = np.log(np.maximum(weights / weights.sum(), 1e-300))
        # Without the rate (``rate="unknown"``): Thompson's Gamma prior on it, the counts and
        # the fresh-rate minutes at full match per preference hypothesis.
        self.rate_known = self.options["rate"] == "known"
        self.patient_rate = patient.rate
        self.counted = 0.0
        self.seen = np.zeros(len(self.behaviours))
        self.window = 0
        self.current: Behaviour = self.start
        self.previous: Behaviour | None = None

    @property
    def heeds_gate(self) -> bool:
        """Like Thompson, it weighs every change itself: the gate does not bind it."""
        return False

    # --- the model ---------------------------------------------------------------------

    def _log_likelihood(self, y: np.ndarray, mean: np.ndarray, batch: int) -> np.ndarray:
        """log P(y | mean) for a sum of ``batch`` windows: NB(mean, shape batch/k), or Poisson."""
        mean = np.maximum(mean, 1e-12)
        y = y.astype(float)
        log_y_factorial = np.array([math.lgamma(v + 1) for v in y.ravel()]).reshape(y.shape)
        if self.k <= 0:
            return y * np.log(mean) - mean - log_y_factorial
        shape = batch / self.k
        rising = np.array([math.lgamma(v + shape) for v in y.ravel()]).reshape(y.shape)
        return (
            rising
            - math.lgamma(shape)
            - log_y_factorial
            + shape * np.log(shape / (shape + mean))
            + y * np.log(mean / (shape + mean))
        )

    def _learn(self, behaviour: Behaviour, reward: float, counted: Counted | None) -> None:
        changed = self.previous is not None and behaviour != self.previous
        a = self.behaviours.index(behaviour)
        exposure = self.plain[self.window] - (self.lost[self.window] if changed else 0.0)
        count = float(counted.exercises if counted else reward)
        if self.rate_known:
            mean = self.match[a] * exposure
            self.log_post += self._log_likelihood(np.array([[count]]), mean[None, :], 1)[0]
        else:
            # Gamma-Poisson: the fresh rate integrated out, its posterior per preference.
            self.seen += exposure / self.patient_rate * self.match[a]
            self.counted += count
            self.log_post += count * np.log(self.match[a])
        self.log_post -= self.log_post.max()
        self.previous = behaviour
        self.window += 1
        return None

    def posterior(self) -> np.ndarray:
        log_post = self.log_post
        if not self.rate_known:
            log_post = log_post - (BASE_SHAPE + self.counted) * np.log(BASE_RATE + self.seen)
        p = np.exp(log_post - log_post.max())
        return p / p.sum()

    def rate_by_preference(self) -> np.ndarray:
        """Per preference hypothesis, the posterior mean fresh rate per minute."""
        if self.rate_known:
            return np.full(len(self.behaviours), self.patient_rate)
        return (BASE_SHAPE + self.counted) / (BASE_RATE + self.seen)

    # --- choosing ----------------------------------------------------------------------

    def _choose(self) -> Behaviour:
        if self.previous is None and self.options["first"] == "start":
            return self.current  # the protocol's start, as Thompson's first window
        post = self.posterior()
        rates = self.rate_by_preference() / self.patient_rate  # [p], 1 when the rate is known
        here = self.behaviours.index(self.current)
        w, total = self.window, len(self.plain)
        first = self.previous is None  # the first window distracts nobody
        change = np.where(np.arange(len(self.behaviours)) == here, 0.0, 0.0 if first else 1.0)
        expected_match = self.match @ (post * rates)  # [a]
        if self.options["policy"] == "greedy":
            value = expected_match * (self.plain[w] - change * self.lost[w])
            self.current = self.behaviours[int(np.argmax(value - 1e-9 * change))]
            return self.current
        best_value, best_action = -np.inf, here
        # Only the preferences still possible weigh in the lookahead: the cost falls as the
        # posterior narrows, the value moves by less than 1e-9 of it.
        weight = post * rates
        live = weight > 1e-9 * weight.max()
        weight, match, live_rates = weight[live], self.match[:, live], rates[live]
        alpha = BASE_SHAPE + self.counted
        stay = 1 - np.eye(len(self.behaviours))  # [a, b]: holding b after a is a change
        for m in sorted({*(b for b in BATCHES if b < total - w), total - w}):
            explore = self.plain[w : w + m].sum() - change * self.lost[w]  # [a]
            value = expected_match * explore
            rest = self.plain[w + m :].sum()
            if rest > 0:
                means = match * live_rates[None, :] * explore[:, None]  # [a, p]
                top = means.max()
                spread = top + (self.k if self.rate_known else 1 / alpha) * top**2
                highest = int(top + 8 * math.sqrt(spread) + 10)
                stride = max(1, math.ceil(highest / 600))  # a coarser sum over many counts
                ys = np.arange(0, highest, stride)
                if self.rate_known:
                    like = np.exp(self._log_likelihood(ys[None, :, None], means[:, None, :], m))
                    after = 1.0
                else:
                    # The predictive of a Gamma(alpha, beta_p) rate: negative binomial.
                    like = np.exp(self._gamma_poisson(ys[None, :, None], means[:, None, :], alpha))
                    # The rate's posterior mean after seeing y, relative to before.
                    after = (alpha + ys[None, :, None]) / (alpha + means[:, None, :])
                joint = stride * like * after * weight[None, None, :]  # [a, y, p]
                # Holding b for the rest after running a: b's rate, less the distraction.
                hold = match[None, :, :] * (rest - stay[:, :, None] * self.lost[w + m])
                future = np.matmul(joint, hold.transpose(0, 2, 1)).max(axis=2).sum(axis=1)
                value = value + future
            value = value - 1e-9 * change  # ties stay
            a = int(np.argmax(value))
            if value[a] > best_value + 1e-12:
                best_value, best_action = value[a], a
        self.current = self.behaviours[best_action]
        return self.current

    def _gamma_poisson(self, y: np.ndarray, mean: np.ndarray, alpha: float) -> np.ndarray:
        """log P(y) when y ~ Poisson(rate x), rate ~ Gamma(alpha, alpha / mean)."""
        y = y.astype(float)
        mean = np.maximum(mean, 1e-12)
        log_y_factorial = np.array([math.lgamma(v + 1) for v in y.ravel()]).reshape(y.shape)
        rising = np.array([math.lgamma(v + alpha) for v in y.ravel()]).reshape(y.shape)
        return (
            rising
            - math.lgamma(alpha)
            - log_y_factorial
            + alpha * np.log(alpha / (alpha + mean))
            + y * np.log(mean / (alpha + mean))
        )

    def best(self) -> Behaviour:
        return self.behaviours[int(np.argmax(self.match @ self.posterior()))]


def cohort_prior(cohort: Cohort, space: Space, personality: str, draws: int = 20000) -> dict:
    """The cohort's distribution of preferred behaviours for ``personality``, by sampling."""
    rng = np.random.default_rng(12345)
    tally: dict[Behaviour, float] = {}
    for _ in range(draws):
        p = cohort.sample(rng)
        if p.personality == personality:
            b = p.preference(space)
            tally[b] = tally.get(b, 0.0) + 1.0
    return tally


class ToldThompson(Thompson):
    """Thompson's information-directed first session, told the patient's fatigue if asked."""

    option_defaults = MappingProxyType({**Thompson.option_defaults, "fatigue": None})

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        fatigue = self.options["fatigue"]
        if fatigue is not None:
            pinned = np.isclose(FATIGUE, fatigue)
            if not pinned.any():
                raise SystemExit(f"fatigue {fatigue} is not on Thompson's grid {FATIGUE}")
            # The posterior adds this per fatigue hypothesis: the others are ruled out.
            self.count_log_exposure = np.where(pinned, 0.0, -1e9)

    def _choose(self) -> Behaviour:
        if not self.windows:
            return self.current
        self.current = self._directed()
        return self.current


TOLD = ("sensitivities", "rate", "fatigue")


def told_prior(space: Space, patient: SimulatedPatient, told: set[str]) -> dict[str, Any] | None:
    """A Thompson prior uniform over preferred levels that pins the sensitivities or rate."""
    if not told & {"sensitivities", "rate"}:
        return None
    k = len(SENSITIVITIES)
    tables = {}
    for p in space.parameters:
        row = np.ones(k)
        if "sensitivities" in told:
            s = patient.sensitivity.get(p.name, 0.0)
            row = np.array([float(math.isclose(g, s)) for g in SENSITIVITIES])
            if not row.any():
                raise SystemExit(f"{p.name}'s sensitivity {s} is not on Thompson's grid")
        tables[p.name] = np.tile(row, (p.size, 1)).tolist()
    prior: dict[str, Any] = {"sensitivities": list(SENSITIVITIES), "parameters": tables}
    if "rate" in told:
        prior.update(rate=patient.rate, rate_shape=9999.0)  # a rate known to 1 %
    return prior


def informed_session(protocol: str, patient: SimulatedPatient, seeds: Any, settings, make):
    """One session run exactly as app/simulation/session.py's, with ``make``'s learner."""
    prot = get_protocol(protocol)
    space = prot.space(patient.personality)
    learner = make(space, generator(seeds.learner))
    engine = Engine(space, learner, window_seconds=settings.window_seconds, gate=settings.gate())
    windows = play_windows(engine, patient, settings=settings, noise_rng=generator(seeds.noise))
    exercises = sum(w.exercises for w in windows)
    return exercises, learner.best() == patient.preference(space), learner


def course(
    protocol: str,
    cohort: Cohort,
    seeds: Any,
    sessions: int,
    settings: SessionSettings,
    make,
    carry: bool = True,
) -> list[tuple[float, bool]]:
    """A patient's sessions in a row as the benchmark's: per session, efficiency and found."""
    # make(space, rng, patient, prior) builds a session's learner, prior None for the first
    # session's (or every session's, without ``carry``).
    prior = None
    results = []
    visits = patient_visits(cohort, seeds, sessions, None)
    for k, visit in enumerate(visits):
        oracle = simulate(protocol, ORACLE, visit.patient, visit.seeds, settings)
        n, hit, learner = informed_session(
            protocol,
            visit.patient,
            visit.seeds,
            settings,
            lambda space, rng, visit=visit, prior=prior: make(space, rng, visit.patient, prior),
        )
        results.append((n / oracle.exercises if oracle.exercises else 1.0, hit))
        if carry and k + 1 < len(visits):
            # Stable preferences: the exact posterior at the end is the next session's prior.
            prior = dict(zip(learner.behaviours, learner.posterior(), strict=True))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", default="tapus-exp1")
    parser.add_argument("--cohort", default="tapus2008")
    parser.add_argument("--cohort-file")
    parser.add_argument("--seeds", default="7")
    parser.add_argument("--patients", type=int, default=100)
    parser.add_argument("--prior", choices=("uniform", "cohort"), default="uniform")
    parser.add_argument("--policy", choices=("lookahead", "greedy"), default="lookahead")
    parser.add_argument("--rate", choices=("known", "unknown"), default="known")
    parser.add_argument(
        "--first",
        choices=("choose", "start"),
        default="choose",
        help="informed: choose the first window, or run the protocol's start there",
    )
    parser.add_argument("--learner", choices=("informed", "thompson"), default="informed")
    parser.add_argument("--told", default="", help="thompson: any of " + ",".join(TOLD))
    parser.add_argument(
        "--sessions",
        type=positive_int,
        default=1,
        help="informed: sessions per patient in a row, as the benchmark's (default 1)",
    )
    parser.add_argument(
        "--afresh",
        action="store_true",
        help="informed: start every session from the prior, not the last one's posterior",
    )
    args = parser.parse_args()
    cohort = load_cohort_file(args.cohort_file) if args.cohort_file else builtin_cohort(args.cohort)
    settings = SessionSettings()
    told = {t for t in args.told.split(",") if t}
    if told - set(TOLD):
        parser.error(f"--told takes {', '.join(TOLD)}, not {', '.join(sorted(told - set(TOLD)))}")
    if args.learner == "thompson" and args.sessions > 1:
        # Its later sessions are the benchmark's own: attune bench adaptation --sessions K.
        parser.error("--sessions above 1 is for the informed learner")
    prot = get_protocol(args.protocol)
    priors = {
        personality: cohort_prior(cohort, prot.space(personality), personality)
        if args.prior == "cohort"
        else None
        for personality in ("extrovert", "introvert")
    }
    if args.learner == "informed":

        def make(space, rng, patient, carried):
            return Informed(
                space,
                rng,
                patient=patient,
                settings=settings,
                prior=priors[patient.personality] if carried is None else carried,
                policy=args.policy,
                rate=args.rate,
                first=args.first,
            )
    else:

        def make(space, rng, patient, carried):
            # The protocol's start, as Thompson's without a prior (a told prior's best
            # would be a middle behaviour).
            return ToldThompson(
                space,
                rng,
                start=space.initial(),
                prior=told_prior(space, patient, told),
                fatigue=patient.fatigue if "fatigue" in told else None,
            )

    for seed in (int(s) for s in args.seeds.split(",")):
        courses = [
            course(args.protocol, cohort, s, args.sessions, settings, make, carry=not args.afresh)
            for s in patient_seeds(seed, args.patients)
        ]
        efficiency = [
            round(float(np.mean([c[k][0] for c in courses])), 4) for k in range(args.sessions)
        ]
        found = [sum(c[k][1] for c in courses) / args.patients for k in range(args.sessions)]
        result = {
            "cohort": cohort.name,
            "seed": seed,
            "patients": args.patients,
            "prior": args.prior,
            "policy": args.policy,
            "rate": args.rate,
            "first": args.first,
            "learner": args.learner,
            "told": sorted(told),
            "efficiency": efficiency[0],
            "final_match_rate": found[0],
        }
        if args.sessions > 1:
            # As the benchmark's: the figures above are session 1's.
            result.update(
                sessions=args.sessions,
                afresh=args.afresh,
                efficiency_by_session=efficiency,
                final_match_rate_by_session=found,
            )
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
