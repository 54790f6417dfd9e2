"""`attune bench adaptation --protocol mitsunaga-proxemics`: Table II's fields."""

import itertools
import json

import pytest

from app.adaptation.mitsunaga import SPACE
from app.bench.proxemics import run_bench
from app.cli import main
from app.simulation.proxemics_participant import builtin_cohort


def test_table_ii_fields_per_parameter_and_learner():
    _, cohort = builtin_cohort()
    results = run_bench(
        learners=["pgrl", "fixed"], participants=cohort[:3], cohort="mitsunaga2008", seed=3,
        minutes=6.0, per_participant=True,
    )  # fmt: skip
    pgrl, fixed = results
    initial = SPACE.as_dict(SPACE.initial())
    for name in SPACE.names:
        expected = (
            sum(abs(initial[name] - p.preferred[name]) / SPACE[name].step for p in cohort[:3]) / 3
        )
        for r in results:
            row = r["parameters"][name]
            assert row["deviation_initial"] == pytest.approx(expected)
            assert 0.0 <= row["within_acceptable"] <= 1.0
        # The fixed robot never moves: what it learned is where it started.
        assert fixed["parameters"][name]["deviation_learned"] == pytest.approx(expected)
    assert pgrl["patients"] == 3 and 0 <= pgrl["adapted_at_least_part"] <= 3
    assert [row["code"] for row in pgrl["per_patient"]] == ["S01", "S02", "S03"]


def test_the_command_prints_json_and_refuses_a_scale_cohort(capsys):
    args = ["bench", "adaptation", "--protocol", "mitsunaga-proxemics", "--learner", "pgrl"]
    assert main([*args, "--patients", "2", "--minutes", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["parameters"]) == set(SPACE.names)
    assert main([*args, "--cohort", "tapus2008", "--minutes", "1"]) == 2
    assert "--cohort-file" in capsys.readouterr().err


def test_simulate_local_prints_each_behaviour_and_learned_against_preferred(capsys):
    args = ["simulate", "local", "--protocol", "mitsunaga-proxemics", "--learner", "pgrl"]
    assert main([*args, "--minutes", "2", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line[:6].strip().isdigit()]
    assert len(rows) == 12  # 2 minutes of 10 s behaviours
    keys = [row.split()[1] for row in rows]
    assert all(a != b for a, b in itertools.pairwise(keys))
    for parameter in SPACE.parameters:
        assert f"  {parameter.title}" in out
