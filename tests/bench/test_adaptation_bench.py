"""The adaptation benchmark, small and fast."""

from __future__ import annotations

import numpy as np
import pytest

from app.adaptation.errors import AdaptationError, UnknownNameError
from app.adaptation.learners import learners_for
from app.adaptation.protocols import PROTOCOLS
from app.bench.adaptation import format_per_patient, format_table, run_benchmark
from app.simulation.cohorts import builtin_cohort
from app.simulation.session import SessionSettings

# Every learner that searches the scale protocols' ordinal levels.
ALL = learners_for(PROTOCOLS["tapus-exp1"].space("extrovert"))


def bench(patients=5, minutes=3.0, learners=ALL, cohort="tapus2008", per_patient=True, **kw):
    return run_benchmark(
        protocol=kw.pop("protocol", "tapus-exp1"),
        learners=learners,
        cohort=builtin_cohort(cohort),
        patients=patients,
        seed=kw.pop("seed", 4),
        settings=SessionSettings(minutes=minutes, **kw),
        per_patient=per_patient,
    )


@pytest.fixture(scope="module")
def results():
    return {r["learner"]: r for r in bench()}


def test_one_result_per_learner_in_order():
    assert [r["learner"] for r in bench(patients=2, minutes=1.0)] == ALL


def test_smoke_every_learner_has_its_figures(results):
    assert set(results) == set(ALL)
    for r in results.values():
        assert r["patients"] == 5
        assert r["minutes"] == 3.0
        assert isinstance(r["wall_seconds"], float) and r["wall_seconds"] >= 0
        for rates in (r["final_match_rate"], r["time_in_preferred"]):
            assert set(rates) == {"style", "distance", "speed"}
            assert all(0.0 <= v <= 1.0 for v in rates.values())
        assert r["efficiency"] > 0
        assert all(0 <= n <= 5 for n in r["mostly_preferred"].values())


def test_oracle_is_the_reference(results):
    oracle = results["oracle"]
    assert oracle["efficiency"] == 1.0
    assert oracle["exercises_mean"] == oracle["oracle_exercises_mean"]
    assert set(oracle["final_match_rate"].values()) == {1.0}
    assert set(oracle["time_in_preferred"].values()) == {1.0}
    assert set(oracle["mostly_preferred"].values()) == {5}
    for r in results.values():
        assert r["oracle_exercises_mean"] == oracle["exercises_mean"]


def test_efficiency_is_the_mean_ratio_to_the_oracle_per_patient(results):
    oracle_rows = results["oracle"]["per_patient"]
    for r in results.values():
        rows = r["per_patient"]
        ratios = [
            row["exercises"] / o["exercises"] if o["exercises"] else 1.0
            for row, o in zip(rows, oracle_rows, strict=True)
        ]
        assert r["efficiency"] == pytest.approx(float(np.mean(ratios)))
        assert r["exercises_mean"] == pytest.approx(np.mean([row["exercises"] for row in rows]))


def test_time_in_preferred_is_the_mean_share_at_the_preferred_level(results):
    for r in results.values():
        for name, value in r["time_in_preferred"].items():
            shares = [
                row["share_at_level"][name][str(row["preferred"][name])] for row in r["per_patient"]
            ]
            assert value == pytest.approx(np.mean(shares))
        for name, value in r["final_match_rate"].items():
            matches = [row["final"][name] == row["preferred"][name] for row in r["per_patient"]]
            assert value == pytest.approx(np.mean(matches))


def test_fixed_learner_is_in_the_preferred_level_only_when_it_starts_there(results):
    fixed = results["fixed"]
    for name, value in fixed["time_in_preferred"].items():
        at_start = []
        for row in fixed["per_patient"]:
            space = PROTOCOLS["tapus-exp1"].space(row["personality"])
            at_start.append(row["preferred"][name] == space.initial()[space.index(name)])
        assert value == pytest.approx(np.mean(at_start))
        assert fixed["final_match_rate"][name] == pytest.approx(np.mean(at_start))


def test_every_learner_sees_the_same_patients(results):
    oracle_rows = results["oracle"]["per_patient"]
    for r in results.values():
        for row, o in zip(r["per_patient"], oracle_rows, strict=True):
            assert row["preferred"] == o["preferred"]
            assert row["personality"] == o["personality"]


@pytest.mark.parametrize("patients", [1, 2, 4])
def test_sessions_grow_with_patients(patients):
    for r in bench(patients=patients, minutes=1.0, learners=["fixed", "thompson"]):
        assert r["patients"] == patients
        assert len(r["per_patient"]) == patients
        assert [row["patient"] for row in r["per_patient"]] == list(range(1, patients + 1))


def test_more_patients_keep_the_first_ones():
    # patients come from one seed: a larger run starts with the same patients
    small = bench(patients=2, minutes=1.0, learners=["oracle"])[0]["per_patient"]
    large = bench(patients=4, minutes=1.0, learners=["oracle"])[0]["per_patient"]
    assert len(small) == 2
    assert large[:2] == small[:2]


def test_same_seed_same_results_apart_from_wall_time():
    def strip(results):
        return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in results]

    assert strip(bench(seed=11, minutes=1.0)) == strip(bench(seed=11, minutes=1.0))


def test_per_patient_rows_only_when_asked():
    assert all("per_patient" not in r for r in bench(patients=2, minutes=1.0, per_patient=False))


def test_tables_show_every_learner_and_patient(results):
    table = format_table(list(results.values()))
    for name in ALL:
        assert f"\n{name} " in table
    text = format_per_patient(results["thompson"])
    for number in range(1, 6):
        assert f"  P{number} " in text


@pytest.mark.parametrize("patients", [0, -1, True, 2.5])
def test_patients_must_be_a_whole_number_of_at_least_1(patients):
    with pytest.raises(AdaptationError, match="patients"):
        bench(patients=patients, learners=["fixed"])


def test_unknown_learner_or_protocol_is_refused():
    with pytest.raises(UnknownNameError, match="genius"):
        bench(learners=["fixed", "genius"])
    with pytest.raises(UnknownNameError, match="tapus-exp9"):
        bench(learners=["fixed"], protocol="tapus-exp9")
