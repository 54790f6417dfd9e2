"""`attune bench approach`: the rates it prints, with and without Stable-Baselines3."""

import json

import pytest

from app.bench import approach as bench
from app.cli import main


def test_it_reports_every_rate_and_says_when_sb3_is_missing(capsys, monkeypatch):
    monkeypatch.setattr(bench, "sb3_rate", lambda *args: None)
    assert main(["bench", "approach", "--agents", "3", "--steps", "300", "--rounds", "1"]) == 0
    out = capsys.readouterr().out
    assert "our A2C,   3 agents learning" in out and "not installed" in out
    assert main(["bench", "approach", "--agents", "2", "--steps", "200", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("gym_env_steps_per_s", "batch_dynamics_steps_per_s", "ours_a2c_steps_per_s"):
        assert result[key] > 0
    assert result["sb3_a2c_steps_per_s"] is None and result["ours_over_sb3"] is None


def test_bad_bench_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "approach", "--agents", "0"])
    assert exc.value.code == 2 and "at least 1" in capsys.readouterr().err
