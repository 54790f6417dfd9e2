"""Thompson sampling on a Gamma-Poisson model of exercise counts, a preference per parameter."""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.space import Behaviour, OrdinalParameter, Space

# Weak Gamma(shape, rate) prior on the patient's fresh exercises per minute at their
# preferred behaviour: mean 100, so any real rate dominates it after one window. The base
# rate is a session's own (a patient may be slower or faster today): it is integrated out
# session by session and never carried over.
BASE_SHAPE = 1.0
BASE_RATE = 0.01
# How much of the rate a patient may lose per level away from their preference: from "does
# not care" to "strongly minds". The simulated cohorts lie in 0.03-0.4 (docs/simulation.md);
# a cohort's value between two grid points is learnt as a mixture of its neighbours.
SENSITIVITIES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.6)
# Fatigue f per minute: the rate at session minute t is exp(-f t) of the fresh one
# (Tapus 2008, Sec. III: patients slow down whatever the robot does). 0.05 halves the rate
# in 14 minutes, 0.07 in 10; the prior is uniform over the grid, fresh every session.
FATIGUE = (0.0, 0.015, 0.035, 0.07)
# A patient counting below this share of the fresh rate their last session showed (today's
# counts per fresh minute, fatigue as the posterior has it), after this many windows, is
# taken to have changed (see Thompson.surprised). The rate varies by about 15 % between days
# and four windows hold about 60 exercises (13 % Poisson noise); a style one level off costs
# 40 %. At 0.6 unchanged patients were taken for changed often enough to cost 0.015 of the
# oracle in session 2 on strong-fatigue (100 patients, seed 7; 0.023 counting per plain
# minute); at 0.5 a changed patient is still followed (docs/adaptation.md, drift).
SURPRISE = 0.5
SURPRISE_WINDOWS = 4
# The last session's fresh rate is today's base-rate prior: Gamma with this shape (a rate
# known within 25 %: the day-to-day spread and the last session's own uncertainty).
CARRIED_RATE_SHAPE = 16.0
# The prior probability that the carried preferences no longer hold at all: a patient's
# carried prior is mixed, hypothesis by hypothesis, with this share of the uniform one.
CHANGED = 0.1
# How a window's behaviour is chosen: a posterior draw's preferred one (Thompson sampling),
# or, in a session that starts from nothing, the one with the least squared regret per unit
# of information (Russo & Van Roy 2018; docs/adaptation.md, information-directed choice).
CHOICES = ("sample", "ids")
# With "ids", a session from a patient's prior also chooses by information once today's
# counted rate falls below DOUBT of the carried one (a style one level off leaves 60 %,
# above SURPRISE); and the carried tables give ADJACENT of each level's weight to its
# neighbours, a preference that moved one level being likelier than one that jumped. Both
# are what let "ids" follow a one-level change (docs/adaptation.md, information-directed
# choice): the tested neighbours are otherwise ruled out too firmly to be tried again.
DOUBT = 0.7
ADJACENT = 0.2


def _to_neighbours(table: np.ndarray) -> np.ndarray:
    """Each level's weight shared equally among the levels next to it ([level][...])."""
    moved = np.zeros_like(table)
    last = len(table) - 1
    for level in range(len(table)):
        near = [n for n in (level - 1, level + 1) if 0 <= n <= last]
        for n in near:
            moved[n] += table[level] / len(near)
    return moved


def _log_table(table: np.ndarray) -> np.ndarray:
    """A prior table's log weights, normalised, flat in the learner's hypothesis order."""
    flat = table.ravel()
    return np.log(np.maximum(flat / flat.sum(), np.finfo(float).tiny))


def exposure(counted: Counted) -> np.ndarray:
    """Per fatigue hypothesis, the fresh-rate minutes a window holds: integral of exp(-f t)."""
    a, b = counted.start / 60.0, counted.end / 60.0
    f = np.array(FATIGUE)
    safe = np.where(f > 0, f, 1.0)
    decayed = (np.exp(-safe * a) - np.exp(-safe * b)) / safe
    return np.where(f > 0, decayed, b - a)


class Thompson(Learner):
    """Model: count ~ Poisson(base * exp(-f t) * prod_i (1 - s_i) ** d_i(level_i, p_i)).

    Each parameter i has an unknown preferred level p_i and sensitivity s_i; d_i counts the
    steps between the level run and p_i (0 or 1 for unordered levels such as voices); f is
    the session's fatigue. The structure is additive in log-rate, so a window informs every
    parameter at once. The base rate has a Gamma prior and is integrated out (Gamma-Poisson
    conjugacy), leaving an exact posterior over the finite grid of (p_i, s_i) and f
    hypotheses. The evidence is kept as running sums per distinct behaviour run, so the
    posterior costs the same after 30 windows as after 480.

    With ``choice`` "ids" (the default), a session that starts from nothing (no ``prior``),
    or whose patient counts below DOUBT of their carried rate, runs each window the
    behaviour with the least squared expected regret per unit of information about the
    preferred behaviour (Russo & Van Roy 2018), a change's distraction counted in the
    regret. Otherwise (and always with ``choice`` "sample") the learner draws one hypothesis
    from the posterior and runs its preferred behaviour (Thompson sampling) if the change
    pays: under the draw, the gain in rate must exceed ``change_cost``, the share of a
    window's exercises a change costs in distraction (Tapus 2008, Sec. III). A patient who
    barely minds the behaviour is thus left alone, which is why the gate does not bind it
    (``heed_gate``, default false: under the auto gate it lost 0.03-0.06 of the oracle on
    every built-in cohort). With ``gentle`` each parameter moves at most one level per
    window.
    ``prior`` (see ``app/adaptation/prior.py``) starts from what earlier sessions learnt.
    """

    name = "thompson"
    # 2: the gate does not bind it (heed_gate), the carried rate is a prior on today's, the
    # carried prior is mixed with the uniform one, and surprise is judged on counted rates.
    # Version 1 (thompson_v1.py) replays the logs made before (docs/adaptation.md).
    # 3: the option ``choice`` ("ids" by default: a session without a prior, or doubting
    # it, chooses by information); ThompsonV2 below replays the logs whose options lack it.
    # 4: what a session hands on is its posterior under the carried tables as they came,
    # not under today's guard against a change (the neighbours' share and the uniform mixed
    # in), which compounded session after session (learnt); ThompsonV3 replays the logs.
    # 5: the directed choice counts a test's second change, on from the behaviour tested
    # unless it is kept (_changes); ThompsonV4 replays the logs.
    version = 5
    summary_line = "Gamma-Poisson model of counts, a preference per parameter; tests by information"
    supports = ("ordinal",)  # a grid of preferred levels per parameter
    # temper 2: after n windows the posterior is raised to the power 1 + n/2 before the draw;
    # on every built-in cohort this beat plain Thompson sampling (temper 0) in 15-minute
    # sessions (docs/adaptation.md). change_cost 0.1: the simulated distraction (30 % of the
    # rate for 8 s) costs 8 % of a 30 s window. choice "ids": 0.03 of the oracle more than
    # "sample" in session 2 on tapus2008, and a one-level change of style is still followed
    # (docs/adaptation.md, information-directed choice).
    option_defaults = MappingProxyType(
        {
            "gentle": False,
            "temper": 2.0,
            "change_cost": 0.1,
            "heed_gate": False,
            "prior": None,
            "choice": "ids",
        }
    )
    session_options = MappingProxyType(
        {
            "gentle": {
                "type": "boolean",
                "description": "move each parameter at most one level per window",
            }
        }
    )
    # The next session starts from the posterior: the patient's own, or the population's.
    carries_prior = True

    def __init__(
        self, space: Space, rng: np.random.Generator, *, start: Any = None, **options: Any
    ) -> None:
        super().__init__(space, rng, start=start, **options)
        for option in ("gentle", "heed_gate"):
            if not isinstance(self.options[option], bool):
                raise AdaptationError(
                    f"thompson: {option} must be true or false, not {self.options[option]!r}"
                )
        for option in ("temper", "change_cost"):
            value = self.options[option]
            if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
                raise AdaptationError(f"thompson: {option} must be a number >= 0, not {value!r}")
        self.parameters: list[OrdinalParameter] = list(space.parameters)  # type: ignore[arg-type]
        # Per parameter: hypotheses (peak, sensitivity), log factor table [hypothesis, level].
        self.peaks: list[np.ndarray] = []
        self.sensitivity: list[np.ndarray] = []
        self.log_factor: list[np.ndarray] = []
        for p in self.parameters:
            peak, s = np.meshgrid(np.arange(1, p.size + 1), SENSITIVITIES, indexing="ij")
            peak, s = peak.ravel(), s.ravel()
            levels = np.arange(1, p.size + 1)
            steps = np.abs(levels[None, :] - peak[:, None]).astype(float)
            if not p.ordered:
                steps = (steps > 0).astype(float)
            self.peaks.append(peak)
            self.sensitivity.append(s)
            self.log_factor.append(steps * np.log1p(-s)[:, None])
        self.factor = [np.exp(t) for t in self.log_factor]
        self.shape = tuple(len(h) for h in self.peaks)
        self._prepare_directed()
        self.log_prior = self._log_prior(self.options["prior"])
        prior = self.options["prior"] or {}
        carried = prior.get("rate")
        if carried is None:
            self.base_shape, self.base_rate = BASE_SHAPE, BASE_RATE
        else:
            shape = prior.get("rate_shape", CARRIED_RATE_SHAPE)
            self.base_shape, self.base_rate = shape, shape / carried
        # Running sums of the evidence: per distinct behaviour, its count and its exposure
        # per fatigue hypothesis; over all windows, sum of count * log(exposure).
        self.behaviours: list[Behaviour] = []
        self.counts: list[float] = []
        self.exposures: list[list[float]] = []
        self.count_log_exposure = np.zeros(len(FATIGUE))
        self.windows = 0
        self.minute = 0.0  # the session minute the last counted window ended
        self.current: Behaviour = self.start
        self._update_posterior()
        if start is None and self.options["prior"] is not None:
            # Begin where earlier sessions say the patient does best.
            self.start = self.current = self.best()

    def _prepare_directed(self) -> None:
        """The information-directed choice's contraction over the grid, planned once."""
        if self.choice not in CHOICES:
            raise AdaptationError(
                f"thompson: choice must be one of {', '.join(CHOICES)}, not {self.choice!r}"
            )
        n, k = len(self.parameters), len(SENSITIVITIES)
        peaks, senses, levels = "ABCDEFGH"[:n], "abcdefgh"[:n], "stuvwxyz"[:n]
        self._grouped_shape = tuple(d for p in self.parameters for d in (p.size, k))
        self._grouped_factors = [
            f.reshape(p.size, k, p.size) for p, f in zip(self.parameters, self.factor, strict=True)
        ]
        self._contraction = (
            "".join(p + s for p, s in zip(peaks, senses, strict=True))
            + ","
            + ",".join(p + s + lv for p, s, lv in zip(peaks, senses, levels, strict=True))
            + "->"
            + peaks
            + levels
        )
        self._path = np.einsum_path(
            self._contraction,
            np.ones(self._grouped_shape),
            *self._grouped_factors,
            optimize="optimal",
        )[0]

    # --- the model --------------------------------------------------------------------

    def _log_prior(self, prior: Any) -> np.ndarray:
        """The log prior over the grid: a product of per-parameter priors over (p_i, s_i)."""
        log_prior = np.zeros(self.shape)
        # The prior as the carried tables alone give it (None: log_prior itself), what the
        # posterior handed on is taken under (learnt).
        self._kept_log_prior: np.ndarray | None = None
        if prior is None:
            return log_prior
        from app.adaptation.prior import check_prior  # the prior's format lives there

        tables = check_prior(self.space, prior)
        patients = prior.get("rate") is not None and "rate_shape" not in prior
        n = len(self.parameters)
        kept = np.zeros(self.shape)
        for i, p in enumerate(self.parameters):
            table = np.asarray(tables[p.name], dtype=float)
            shape = [1] * n
            shape[i] = -1
            kept = kept + _log_table(table).reshape(shape)
            if patients and self.choice == "ids" and p.ordered:
                table = (1 - ADJACENT) * table + ADJACENT * _to_neighbours(table)
            log_prior = log_prior + _log_table(table).reshape(shape)
        if not patients:
            return log_prior  # a population's: already shrunk towards the uniform (prior.py)
        self._kept_log_prior = kept
        # Evidence k sessions old thus never rules out a patient who has changed altogether.
        uniform = np.log(CHANGED) - np.log(log_prior.size)
        return np.logaddexp(np.log1p(-CHANGED) + log_prior, uniform)

    def _update_posterior(self) -> None:
        """Exact posterior over the hypothesis grid, the base rate integrated out."""
        log_post = self.log_prior.copy()
        if not self.behaviours:
            posterior = np.exp(log_post - log_post.max())
            self.posterior = posterior / posterior.sum()
            self.base_mean = self.base_shape / self.base_rate
            self.fatigue_posterior = np.full(len(FATIGUE), 1.0 / len(FATIGUE))
            self.base_by_hypothesis = np.full(self.posterior.size, self.base_mean)
            return
        n = len(self.parameters)
        levels = np.array(self.behaviours, dtype=int) - 1  # [behaviour, parameter]
        counts = np.array(self.counts)
        columns = [self.factor[i][:, levels[:, i]] for i in range(n)]  # [hypothesis, behaviour]
        # Expected fresh-rate minutes per (hypothesis, fatigue): sum over behaviours of
        # prod_i factor_i * exposure, contracted one parameter at a time from the last, so
        # the cost grows with the distinct behaviours run, never with the windows.
        acc = np.array(self.exposures)  # [behaviour, fatigue]
        for i in range(n - 1, 0, -1):
            acc = (columns[i].T[:, :, None] * acc[:, None, :]).reshape(len(counts), -1)
        exposed = np.einsum("hb,bx->hx", columns[0], acc).reshape(-1, len(FATIGUE))
        for i, table in enumerate(self.log_factor):
            shape = [1] * n
            shape[i] = -1
            log_post = log_post + np.einsum("hb,b->h", table[:, levels[:, i]], counts).reshape(
                shape
            )
        # In place, and with einsum rather than BLAS products, whose threads only contend on
        # a busy server: the grid is the learner's whole cost.
        joint = np.log(self.base_rate + exposed)
        joint *= -(self.base_shape + counts.sum())
        joint += log_post.reshape(-1, 1)
        joint += self.count_log_exposure
        joint -= joint.max()
        np.exp(joint, out=joint)
        # The posterior mean fresh rate (per minute) of the Gamma-Poisson model.
        fresh = (self.base_shape + counts.sum()) / (self.base_rate + exposed)
        base = np.einsum("hf,hf->", joint, fresh)
        by_hypothesis = np.einsum("hf->h", joint)
        total = by_hypothesis.sum()
        # Per hypothesis, its posterior mean fresh rate: what the information-directed
        # choice expects a behaviour to count under it.
        # The next window's rate, not the fresh one: hypotheses that differ in fatigue
        # differ in what the current behaviour counts now, not in what it counted before.
        now = np.exp(-np.array(FATIGUE) * self.minute)
        self.base_by_hypothesis = np.einsum("hf,hf,f->h", joint, fresh, now) / np.maximum(
            by_hypothesis, np.finfo(float).tiny
        )
        self.posterior = (by_hypothesis / total).reshape(self.shape)
        self.fatigue_posterior = np.einsum("hf->f", joint) / total
        self.base_mean = float(base / total)

    def _marginal(self, i: int, posterior: np.ndarray | None = None) -> np.ndarray:
        """Parameter i's posterior (or ``posterior``'s) over its (peak, sensitivity) hypotheses."""
        axes = tuple(j for j in range(len(self.parameters)) if j != i)
        return (self.posterior if posterior is None else posterior).sum(axis=axes)

    def _marginal_peaks(self) -> list[np.ndarray]:
        """Per parameter, the posterior probability that each level is the preferred one."""
        return [
            np.bincount(self.peaks[i] - 1, weights=self._marginal(i), minlength=p.size)
            for i, p in enumerate(self.parameters)
        ]

    def marginals(self, posterior: np.ndarray | None = None) -> dict[str, list[list[float]]]:
        """Per parameter, the posterior over [preferred level][sensitivity]: a prior's input."""
        return {
            p.name: self._marginal(i, posterior).reshape(p.size, len(SENSITIVITIES)).tolist()
            for i, p in enumerate(self.parameters)
        }

    def _kept_posterior(self) -> np.ndarray | None:
        """Today's evidence under the carried tables as they came (None: the posterior).

        The neighbours' share and the uniform mixed into a patient's carried prior guard
        today's choices against a change; handed on inside the posterior (version 3) they
        compounded: the preferred style's weight at a session's end fell from 0.99 after the
        first to 0.92 after the second and 0.89 after the third (tapus2008, seed 11, 40
        patients). The posterior is the prior times today's likelihood, so it is reweighed,
        not redone.
        """
        if self._kept_log_prior is None:
            return None
        tiny = np.finfo(float).tiny
        log = np.log(np.maximum(self.posterior, tiny)) + self._kept_log_prior - self.log_prior
        kept = np.exp(log - log.max())
        return kept / kept.sum()

    def fatigue(self) -> float:
        """The posterior mean fatigue, per minute."""
        return float(np.dot(self.fatigue_posterior, FATIGUE))

    # --- choosing ---------------------------------------------------------------------

    def _toward(self, i: int, target: int) -> int:
        here = int(self.current[i])
        if not self.options["gentle"]:
            return target
        return here + int(np.sign(target - here))

    @property
    def choice(self) -> Any:
        """How windows are chosen (version 2 has no such option: it always samples)."""
        return self.options.get("choice", "sample")

    @property
    def heeds_gate(self) -> bool:
        """By default not: a change is made only when it pays for its distraction anyway."""
        return bool(self.options["heed_gate"])

    @property
    def surprised(self) -> bool:
        """Whether today's counted rate is far below what the patient's last session showed.

        A patient counting much less than last time (below SURPRISE of their carried fresh
        rate, after SURPRISE_WINDOWS windows) has most likely changed, and the learner then
        explores on today's evidence, as in a first session, whatever the gate says.
        """
        return self._below(SURPRISE)

    def _doubted(self) -> bool:
        """Whether today's counted rate is below DOUBT of the patient's last session's."""
        return self._below(DOUBT)

    def _below(self, share: float) -> bool:
        """Whether, after SURPRISE_WINDOWS windows, today's counted rate is below ``share``
        of the rate the patient's own last session showed."""
        prior = self.options["prior"] or {}
        expected = prior.get("rate")
        return (
            expected is not None
            and "rate_shape" not in prior  # a population's rate is not this patient's
            and self.windows >= SURPRISE_WINDOWS
            and self._counted_rate() < share * expected
        )

    def _counted_rate(self) -> float:
        """Today's exercises per fresh minute counted, whatever ran (the posterior fatigue)."""
        minutes = float(np.dot(np.sum(self.exposures, axis=0), self.fatigue_posterior))
        return sum(self.counts) / minutes if minutes else 0.0

    def _sampling_distribution(self) -> np.ndarray:
        """The posterior, sharpened as windows accumulate (plain posterior with temper 0)."""
        log_flat = np.log(np.maximum(self.posterior.ravel(), np.finfo(float).tiny))
        windows = self.windows
        if self.surprised:
            # Today's evidence only, explored as from the start of a session.
            log_flat = log_flat - self.log_prior.ravel()
            windows -= SURPRISE_WINDOWS
        # A session is short: the later the window, the less a new exploration can still
        # pay back, so the draw leans towards the most probable hypothesis.
        temper = self.options["temper"]
        power = 1.0 + windows / temper if temper else 1.0
        log_p = log_flat * power
        sharpened = np.exp(log_p - log_p.max())
        return sharpened / sharpened.sum()

    def _choose(self) -> Behaviour:
        if not self.windows:
            # Nothing known this session: begin at the start (the protocol's, acceptable for
            # everyone, Tapus 2008 Table I; or the prior's best), not at a random corner.
            return self.current
        if self.choice == "ids" and (self.options["prior"] is None or self._doubted()):
            # With nothing carried every parameter is unknown and the weak ones must be
            # tested on purpose; a carried prior is exploited by the tempered draw.
            self.current = self._directed()
            return self.current
        return self._sampled()

    def _directed(self) -> Behaviour:
        """The behaviour with the least squared regret per unit of information (IDS)."""
        n = len(self.parameters)
        expected = (self.posterior.ravel() * self.base_by_hypothesis).reshape(self._grouped_shape)
        # by_optimum[peaks..., levels...]: the rate each behaviour is expected to count,
        # summed over the hypotheses whose preferred behaviour is `peaks`.
        by_optimum = np.einsum(
            self._contraction, expected, *self._grouped_factors, optimize=self._path
        )
        chance = self.posterior.reshape(self._grouped_shape).sum(axis=tuple(range(1, 2 * n, 2)))
        chance = chance.reshape(chance.shape + (1,) * n)
        peak_axes = tuple(range(n))
        mean = by_optimum.sum(axis=peak_axes)
        # Russo & Van Roy 2018, Sec. 6 (variance-based IDS): the information is the variance
        # over the optimum of E[rate | optimum], per unit of a count's Poisson noise (its mean).
        spread = (by_optimum**2 / np.maximum(chance, np.finfo(float).tiny)).sum(axis=peak_axes)
        information = np.maximum(spread - mean**2, 0.0) / np.maximum(mean, np.finfo(float).tiny)
        here = tuple(int(level) - 1 for level in self.current)
        # The expected regret against each hypothesis' preferred behaviour (whose rate is
        # the base rate), and a change's distraction on top.
        changes = self._changes(chance.reshape(mean.shape))
        distraction = self.options["change_cost"] * float(mean[here]) * changes
        distraction[here] = 0.0
        regret = np.maximum(expected.sum() - mean + distraction, 0.0)
        informative = information > 0
        # A behaviour that tells nothing is chosen only if it costs nothing.
        ratio = np.where(
            informative,
            regret**2 / np.where(informative, information, 1.0),
            np.where(regret > 0, np.inf, 0.0),
        )
        best = np.unravel_index(int(np.argmin(ratio)), ratio.shape)
        if ratio[best] >= ratio[here]:
            return self.current
        return tuple(self._toward(i, int(level) + 1) for i, level in enumerate(best))

    def _changes(self, optimal: np.ndarray) -> np.ndarray:
        """Per behaviour (``optimal``: the chance it is the best), the changes a move costs."""
        # The move itself, and unless the behaviour is kept, the move on to the next: a test
        # distracts the patient twice. Counting the first only (version 4) made a test look
        # cheaper than it is, and a patient who barely minds the behaviour paid for it.
        return 2.0 - optimal

    def _sampled(self) -> Behaviour:
        """Thompson sampling: the preferred behaviour of one draw, if the change pays."""
        flat = self._sampling_distribution()
        drawn = np.unravel_index(int(self.rng.choice(flat.size, p=flat)), self.shape)
        target = []
        log_gain = 0.0
        for i, h in enumerate(drawn):
            level = int(self.current[i])
            if self.sensitivity[i][h] > 0.0:
                level = self._toward(i, int(self.peaks[i][h]))
            target.append(level)
            log_gain += (
                self.log_factor[i][h, level - 1] - self.log_factor[i][h, int(self.current[i]) - 1]
            )
        # A change distracts the patient: make it only if, under the draw, it pays.
        if math.expm1(log_gain) > self.options["change_cost"]:
            self.current = tuple(target)
        return self.current

    # --- learning ---------------------------------------------------------------------

    def observe(self, behaviour: Behaviour, reward: float, counted: Counted | None = None) -> None:
        """A held window is evidence like any other for this model."""
        behaviour = self.space.check(behaviour)
        if counted is None:
            count, exposed = max(float(reward), 0.0), np.ones(len(FATIGUE))
        else:
            count, exposed = float(counted.exercises), exposure(counted)
            self.minute = counted.end / 60.0
        if behaviour in self.behaviours:
            index = self.behaviours.index(behaviour)
            self.counts[index] += count
            self.exposures[index] = (np.array(self.exposures[index]) + exposed).tolist()
        else:
            self.behaviours.append(behaviour)
            self.counts.append(count)
            self.exposures.append(exposed.tolist())
        self.count_log_exposure = self.count_log_exposure + count * np.log(exposed)
        self.windows += 1
        self._update_posterior()

    def _learn(
        self, behaviour: Behaviour, reward: float, counted: Counted | None
    ) -> dict[str, Any]:
        self.observe(behaviour, reward, counted)
        return {
            "window": self.windows_told,
            "behaviour": list(behaviour),
            "reward": reward,
            "preference": self._preference(),
        }

    def _preference(self) -> dict[str, list[float]]:
        return {
            p.name: m.tolist() for p, m in zip(self.parameters, self._marginal_peaks(), strict=True)
        }

    def best(self) -> Behaviour:
        """Per parameter, the most probable preferred level (the current one on a tie)."""
        chosen = []
        for i, marginal in enumerate(self._marginal_peaks()):
            here = int(self.current[i])
            top = max(
                range(1, len(marginal) + 1),
                key=lambda lv: (round(float(marginal[lv - 1]), 12), lv == here),
            )
            chosen.append(self._toward(i, top))
        return tuple(chosen)

    # --- across sessions -------------------------------------------------------------

    def learnt(self) -> dict[str, Any]:
        """What a finished session leaves for the next: where it settled, and the posterior."""
        return {
            **super().learnt(),
            "marginals": self.marginals(self._kept_posterior()),
            "rate": self.base_mean,
        }

    @classmethod
    def patient_options(cls, space: Space, last: dict[str, Any]) -> dict[str, Any]:
        """The last session's posterior, aged, as the prior (app/adaptation/prior.py)."""
        from app.adaptation.prior import carried_prior  # the prior's format lives there

        if last.get("marginals") is None:
            return {}
        return {"prior": carried_prior(space, last["marginals"], last.get("rate"))}

    @classmethod
    def population_options(cls, space: Space, others: list[dict[str, Any]]) -> dict[str, Any]:
        """Other patients' posteriors, averaged and shrunk, as the prior."""
        from app.adaptation.prior import population_prior

        known = [o for o in others if o.get("marginals") is not None]
        finals = [o["marginals"] for o in known]
        rates = [o["rate"] for o in known if o.get("rate") is not None]
        return {"prior": population_prior(space, finals, rates)} if finals else {}

    def summary(self) -> dict[str, Any]:
        return {
            **super().summary(),
            "preference": self._preference(),
            "fatigue_per_min": round(self.fatigue(), 4),
        }

    def _state(self) -> dict[str, Any]:
        return {
            "behaviours": [list(b) for b in self.behaviours],
            "counts": list(self.counts),
            "exposures": [list(e) for e in self.exposures],
            "count_log_exposure": self.count_log_exposure.tolist(),
            "windows": self.windows,
            "minute": self.minute,
            "current": list(self.current),
        }

    def _restore(self, state: dict[str, Any]) -> None:
        self.behaviours = [self.space.check(b) for b in state["behaviours"]]
        self.counts = [float(c) for c in state["counts"]]
        self.exposures = [[float(x) for x in e] for e in state["exposures"]]
        self.count_log_exposure = np.array(state["count_log_exposure"], dtype=float)
        self.windows = int(state["windows"])
        self.minute = float(state.get("minute", 0.0))
        self.current = self.space.check(state["current"])
        self._update_posterior()


class ThompsonV4(Thompson):
    """Thompson version 4, whose directed choice counts a test's first change only, for its logs."""

    version = 4

    def _changes(self, optimal: np.ndarray) -> np.ndarray:
        """One change for a move to any behaviour."""
        return np.ones_like(optimal)


class ThompsonV3(ThompsonV4):
    """Thompson version 3, which hands on its posterior under the guarded prior, for its logs."""

    version = 3

    def _kept_posterior(self) -> np.ndarray | None:
        """Version 3 handed on the posterior itself."""
        return None


class ThompsonV2(ThompsonV3):
    """Thompson version 2, which always samples (no ``choice`` option), for its logs."""

    version = 2
    option_defaults = MappingProxyType(
        {k: v for k, v in Thompson.option_defaults.items() if k != "choice"}
    )

    def _state(self) -> dict[str, Any]:
        """Version 2's state: without the minute, which only the directed choice uses."""
        state = super()._state()
        del state["minute"]
        return state
