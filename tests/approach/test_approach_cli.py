"""`attune approach grid|train`: results JSON and figures, refusals with exit code 2."""

import json
from pathlib import Path

import pytest

from app.approach.experiments import grid_experiment
from app.cli import main


def run(capsys, *argv):
    code = main(["approach", *argv])
    return code, capsys.readouterr()


def exits_2(capsys, *argv):
    with pytest.raises(SystemExit) as exc:
        main(["approach", *argv])
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_grid_writes_its_results_and_the_fig_7_figures(tmp_path, capsys):
    code, out = run(
        capsys,
        "grid",
        "--scenario",
        "S3",
        "--agents",
        "4",
        "--steps",
        "400",
        "--seed",
        "3",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    summary = json.loads((tmp_path / "grid-S3.json").read_text())
    assert summary["settings"]["agents"] == 4 and len(summary["max_q"]["mean"]) == 400
    assert set(summary["final_q"]) == {"UP", "DOWN", "LEFT", "RIGHT", "PING"}
    for name in summary["figures"].values():
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
        assert f"wrote {tmp_path / name}" in out.out
    assert "100%" in out.err  # the progress bar
    # The same seed gives the same results.
    again, _ = grid_experiment("S3", agents=4, steps=400, seed=3)
    assert json.loads(json.dumps(again)) == {k: v for k, v in summary.items() if k != "figures"}


def test_train_writes_its_results_and_figures(tmp_path, capsys):
    code, _ = run(
        capsys,
        "train",
        "--env",
        "disagreement",
        "--agents",
        "2",
        "--episodes",
        "2",
        "--episode-steps",
        "30",
        "--seed",
        "1",
        "--out",
        str(tmp_path),
        "--inside-k",
        "r_d",
    )
    assert code == 0
    summary = json.loads((tmp_path / "train-disagreement.json").read_text())
    assert len(summary["returns"]["validation"]["mean"]) == 2
    assert summary["approach"]["inside_k"] == "r_d" and summary["rollouts"]["signal"] == "STOP"
    assert 0 <= summary["rollouts"]["compliance"] <= 1
    # How each validation ended, per episode: what the Fig. 11 panel under the return shows.
    stopped, failed = summary["validation_success_share"], summary["validation_failure_share"]
    assert len(stopped) == len(failed) == 2
    assert all(0 <= s + f <= 1 for s, f in zip(stopped, failed, strict=True))
    assert set(summary["figures"]) == {"returns", "trajectories", "signal", "compliance"}
    assert all((tmp_path / name).exists() for name in summary["figures"].values())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["grid", "--scenario", "S4", "--seed", "1", "--out", "x"], "invalid choice"),
        (["grid", "--scenario", "S1", "--agents", "0", "--seed", "1", "--out", "x"], "at least 1"),
        (["grid", "--scenario", "S1", "--out", "x"], "--seed"),
        (["train", "--env", "crowd", "--seed", "1", "--out", "x"], "invalid choice"),
        (
            ["train", "--env", "uncomfortable", "--episodes", "2.5", "--seed", "1", "--out", "x"],
            "not a whole number",
        ),
        (
            [
                "train",
                "--env",
                "uncomfortable",
                "--target-radius",
                "-3",
                "--seed",
                "1",
                "--out",
                "x",
            ],
            "positive",
        ),
    ],
)
def test_bad_arguments_exit_2_with_a_message(capsys, argv, message):
    assert message in exits_2(capsys, *argv)


def test_impossible_radii_and_unwritable_folders_exit_2(tmp_path, capsys):
    code, out = run(
        capsys,
        "train",
        "--env",
        "uncomfortable",
        "--target-radius",
        "5",
        "--seed",
        "1",
        "--out",
        str(tmp_path / "new" / "results"),
    )
    assert code == 2 and "uncomfortable radius < target radius" in out.err
    assert list(tmp_path.iterdir()) == []  # checking that it can be written made no folder
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    err = exits_2(capsys, "grid", "--scenario", "S1", "--seed", "1", "--out", str(blocker))
    assert f"{blocker} is a file, not a folder" in err and blocker.read_text() == "keep me"


@pytest.mark.parametrize(
    "experiment", [["grid", "--scenario", "S1"], ["train", "--env", "disagreement"]]
)
@pytest.mark.parametrize("out", ["under a file", "/proc/attune-results"])
def test_a_folder_that_cannot_be_written_exits_2_before_the_experiment_runs(
    tmp_path, capsys, experiment, out
):
    # It used to train every agent (minutes at the paper's size) and then say it could not write.
    if out == "under a file":
        (tmp_path / "file").write_text("")
        out = str(tmp_path / "file" / "results")
    elif not Path("/proc/self").is_dir():
        pytest.skip("no /proc here")
    err = exits_2(capsys, *experiment, "--seed", "1", "--out", out)
    assert f"argument --out: cannot write to {out}: " in err
    assert "%" not in err  # no progress bar: nothing was trained
