"""The attune command line, run in-process."""

from __future__ import annotations

import copy
import json
import re
import sqlite3
import subprocess
import sys
from importlib import resources

import pytest

from app.adaptation.learners import learners_for
from app.adaptation.protocols import EXERCISE_PROTOCOLS, PROTOCOLS
from app.cli import main

BENCH = ["bench", "adaptation", "--patients", "3", "--seed", "1"]
# What `--learner all` runs on tapus-exp1: the learners that search ordinal parameters.
TAPUS_LEARNERS = learners_for(PROTOCOLS["tapus-exp1"].space("extrovert"))
KEYS = {
    "protocol",
    "learner",
    "cohort",
    "patients",
    "seed",
    "minutes",
    "wall_seconds",
    "final_match_rate",
    "time_in_preferred",
    "efficiency",
}


def run_json(capsys, *extra: str):
    assert main([*BENCH, "--json", *extra]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return json.loads(out)


def without_wall(results):
    items = results if isinstance(results, list) else [results]
    return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in items]


def tapus2008() -> dict:
    text = resources.files("app.simulation").joinpath("cohorts/tapus2008.json").read_text()
    return json.loads(text)


# --- demo --------------------------------------------------------------------------------


@pytest.mark.parametrize("protocol", EXERCISE_PROTOCOLS)
def test_simulate_local_prints_time_per_level_and_exits_0(capsys, protocol):
    assert main(["simulate", "local", "--protocol", protocol, "--minutes", "3"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert f"protocol {protocol}" in out
    assert "Time per level (* = the patient's preference):" in out
    section = out.split("Time per level", 1)[1].split("Exercises:", 1)[0]
    for parameter in PROTOCOLS[protocol].space("extrovert").parameters:
        assert parameter.title in section
    # one starred level per parameter, and the shares of each parameter add up to 100 %
    starred = [line for line in section.splitlines() if line.startswith("   * ")]
    assert len(starred) == len(PROTOCOLS[protocol].space("extrovert").parameters)
    blocks = re.split(r"\n  (?=\S)", section)[1:]
    assert len(blocks) == len(starred)
    for block in blocks:
        shares = [float(x) for x in re.findall(r"(\d+\.\d)%", block)]
        assert sum(shares) == pytest.approx(100.0, abs=0.3)


def test_simulate_local_with_the_oracle_matches_every_preference(capsys):
    assert main(["simulate", "local", "--learner", "oracle", "--minutes", "2"]) == 0
    out = capsys.readouterr().out
    assert "Matches the patient's preference for every parameter" in out
    starred = [line for line in out.splitlines() if line.startswith("   * ")]
    assert starred and all(line.rstrip().endswith("100.0%") for line in starred)


def test_simulate_local_same_seed_prints_the_same_session(capsys):
    main(["simulate", "local", "--seed", "3", "--minutes", "2"])
    first = capsys.readouterr().out
    main(["simulate", "local", "--seed", "3", "--minutes", "2"])
    assert capsys.readouterr().out == first


# --- bench adaptation --------------------------------------------------------------------


def test_bench_json_for_all_learners_is_a_list_with_the_keys(capsys):
    results = run_json(capsys)
    assert isinstance(results, list)
    assert [r["learner"] for r in results] == TAPUS_LEARNERS
    for r in results:
        assert set(r) >= KEYS
        assert r["protocol"] == "tapus-exp1"
        assert r["cohort"] == "tapus2008"
        assert r["patients"] == 3
        assert r["seed"] == 1
        assert r["minutes"] == 15.0
        assert isinstance(r["wall_seconds"], float) and r["wall_seconds"] >= 0
        names = PROTOCOLS["tapus-exp1"].space("extrovert").names
        assert set(r["final_match_rate"]) == set(names)
        assert set(r["time_in_preferred"]) == set(names)


@pytest.mark.parametrize("learner", sorted(TAPUS_LEARNERS))
def test_bench_json_for_one_learner_is_an_object(capsys, learner):
    result = run_json(capsys, "--learner", learner, "--minutes", "3")
    assert isinstance(result, dict)
    assert set(result) >= KEYS
    assert result["learner"] == learner
    assert result["minutes"] == 3.0


def test_bench_refuses_a_learner_the_protocol_does_not_offer(capsys):
    assert main([*BENCH, "--learner", "response-surface"]) == 2
    err = capsys.readouterr().err
    assert "'response-surface' searches continuous parameters only" in err
    assert "Learners for it: pgrl, thompson" in err


def test_bench_same_seed_twice_gives_identical_json_apart_from_wall_seconds(capsys):
    first = run_json(capsys)
    second = run_json(capsys)
    assert without_wall(first) == without_wall(second)


def test_bench_different_seed_gives_different_results(capsys):
    first = run_json(capsys)
    assert main(["bench", "adaptation", "--patients", "3", "--seed", "2", "--json"]) == 0
    second = json.loads(capsys.readouterr().out)
    assert [r["seed"] for r in second] == [2] * len(second)
    first_means = [r["exercises_mean"] for r in first]
    assert first_means != [r["exercises_mean"] for r in second]


def test_bench_oracle_efficiency_is_1_and_every_other_is_positive(capsys):
    results = {r["learner"]: r for r in run_json(capsys)}
    assert results["oracle"]["efficiency"] == 1.0
    assert all(v == 1.0 for v in results["oracle"]["final_match_rate"].values())
    assert all(v == 1.0 for v in results["oracle"]["time_in_preferred"].values())
    for name, r in results.items():
        if name != "oracle":
            assert r["efficiency"] > 0, name
        for rates in (r["final_match_rate"], r["time_in_preferred"]):
            assert all(0.0 <= v <= 1.0 for v in rates.values())


def test_bench_options_reach_the_results(capsys):
    results = run_json(
        capsys,
        "--protocol",
        "tapus-exp2",
        "--cohort",
        "weak-preferences",
        "--minutes",
        "2",
        "--gate",
        "fixed",
        "--threshold",
        "20",
    )
    for r in results:
        assert r["protocol"] == "tapus-exp2"
        assert r["cohort"] == "weak-preferences"
        assert r["minutes"] == 2.0
        assert r["gate"] == "fixed"
        assert "voice" in r["time_in_preferred"]


def test_bench_table_lists_every_learner(capsys):
    assert main([*BENCH, "--minutes", "2"]) == 0
    out = capsys.readouterr().out
    assert "protocol tapus-exp1, cohort tapus2008, 3 patients, seed 1" in out
    rows = {line.split()[0] for line in out.splitlines() if line.strip()}
    assert set(TAPUS_LEARNERS) <= rows


def test_bench_per_patient_stars_each_patients_preference(capsys):
    args = [*BENCH, "--learner", "thompson", "--minutes", "3", "--per-patient"]
    assert main([*args, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    rows = result["per_patient"]
    assert [row["patient"] for row in rows] == [1, 2, 3]

    assert main(args) == 0
    out = capsys.readouterr().out
    assert "% of session time per level (* = preferred)" in out
    for name in result["time_in_preferred"]:
        section = out.split(f"\n{name}:\n", 1)[1].split("\n\n", 1)[0]
        lines = [line for line in section.splitlines() if line.startswith("  P")]
        assert len(lines) == 3
        for line, row in zip(lines, rows, strict=True):
            assert line.startswith(f"  P{row['patient']} ")
            assert row["personality"] in line
            stars = re.findall(r"Id=(\d+)\*", line)
            assert stars == [str(row["preferred"][name])], (name, line)


def test_bench_with_a_cohort_file(capsys, tmp_path):
    path = tmp_path / "cohort.json"
    data = tapus2008()
    data["name"] = "from-file"
    path.write_text(json.dumps(data))
    result = run_json(capsys, "--cohort-file", str(path), "--learner", "fixed", "--minutes", "2")
    assert result["cohort"] == "from-file"


# --- bad input ---------------------------------------------------------------------------

ARGPARSE_ERRORS = {
    "unknown protocol": (
        ["simulate", "local", "--protocol", "tapus-exp9"],
        ["--protocol", "tapus-exp9"],
    ),
    "unknown learner": ([*BENCH, "--learner", "genius"], ["--learner", "genius"]),
    "unknown cohort": ([*BENCH, "--cohort", "nobody"], ["--cohort", "nobody"]),
    "patients 0": (["bench", "adaptation", "--patients", "0"], ["--patients", "at least 1"]),
    "patients abc": (
        ["bench", "adaptation", "--patients", "abc"],
        ["--patients", "'abc' is not a whole number"],
    ),
    "minutes -1": (["simulate", "local", "--minutes", "-1"], ["--minutes", "-1", "positive"]),
    "minutes abc": (["simulate", "local", "--minutes", "abc"], ["--minutes", "not a number"]),
    "seed -3": ([*BENCH[:2], "--seed", "-3"], ["--seed", "-3", "0 or more"]),
    "seed 1.5": (["simulate", "local", "--seed", "1.5"], ["--seed", "not a whole number"]),
    "cohort and cohort-file": (
        [*BENCH, "--cohort", "mixed", "--cohort-file", "c.json"],
        ["--cohort-file", "--cohort", "not allowed"],
    ),
    "no command": ([], ["required", "COMMAND"]),
    "no benchmark": (["bench"], ["required", "BENCHMARK"]),
    "simulate session without a server": (
        ["simulate", "session", "--session", "1"],
        ["--server", "required"],
    ),
    "simulate session speed -2": (
        ["simulate", "session", "--server", "http://h", "--session", "1", "--speed", "-2"],
        ["--speed", "-2", "0 or more"],
    ),
    "robot simulate without a session": (
        ["robot", "simulate", "--server", "http://h"],
        ["--session", "required"],
    ),
    "robot simulate poll 0": (
        ["robot", "simulate", "--server", "http://h", "--session", "1", "--poll", "0"],
        ["--poll", "positive"],
    ),
    "unknown command": (["train"], ["invalid choice", "train"]),
    "audit list limit 0": (["audit", "list", "--limit", "0"], ["--limit", "0", "at least 1"]),
    "audit list limit abc": (
        ["audit", "list", "--limit", "abc"],
        ["--limit", "not a whole number"],
    ),
}


@pytest.mark.parametrize("case", sorted(ARGPARSE_ERRORS))
def test_bad_arguments_exit_2_with_a_message(capsys, case):
    argv, expected = ARGPARSE_ERRORS[case]
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    for part in expected:
        assert part in err, (part, err)


def malformed_cohort_file(tmp_path) -> str:
    data = copy.deepcopy(tapus2008())
    data["patient"]["sensitivity"]["speed"] = 1.0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return str(path)


COMMAND_ERRORS = {
    "gate fixed without threshold": (
        lambda tmp: [*BENCH, "--gate", "fixed"],
        ["--gate fixed", "--threshold"],
    ),
    "threshold without gate fixed": (
        lambda tmp: [*BENCH, "--threshold", "10"],
        ["--threshold", "--gate fixed"],
    ),
    "threshold with gate off": (
        lambda tmp: ["simulate", "local", "--gate", "off", "--threshold", "10"],
        ["--threshold", "--gate fixed"],
    ),
    "missing cohort file": (
        lambda tmp: [*BENCH, "--cohort-file", str(tmp / "missing.json")],
        ["missing.json", "does not exist"],
    ),
    "malformed cohort file": (
        lambda tmp: [*BENCH, "--cohort-file", malformed_cohort_file(tmp)],
        ["bad.json", "sensitivity.speed", "outside"],
    ),
    "malformed cohort file in demo": (
        lambda tmp: ["simulate", "local", "--cohort-file", malformed_cohort_file(tmp)],
        ["sensitivity.speed"],
    ),
    "minutes too long": (
        lambda tmp: ["simulate", "local", "--minutes", "5000"],
        ["session length"],
    ),
    "window too short": (lambda tmp: ["simulate", "local", "--window", "0.5"], ["window length"]),
}


@pytest.mark.parametrize("case", sorted(COMMAND_ERRORS))
def test_bad_settings_return_2_with_a_message(capsys, tmp_path, case):
    make_argv, expected = COMMAND_ERRORS[case]
    assert main(make_argv(tmp_path)) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("attune: error: ")
    assert "Traceback" not in err
    for part in expected:
        assert part in err, (part, err)


def test_cohort_file_that_is_not_json_returns_2(capsys, tmp_path):
    path = tmp_path / "notjson.json"
    path.write_text("name: tapus")
    assert main(["simulate", "local", "--cohort-file", str(path)]) == 2
    err = capsys.readouterr().err
    assert "not valid JSON" in err and "notjson.json" in err


def test_demo_serves_a_finished_simulated_session(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ATTUNE_DATA_DIR", str(tmp_path))
    assert main(["demo", "--port", "0", "--speed", "0", "--exit", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    assert "Attune demo server: http://127.0.0.1:" in out
    assert "sign in as 'demo' with password 'attune-demo'" in out
    assert "Session 1 finished:" in out and "in 15 min" in out
    assert "The patient's stated preference:" in out
    # The pencils went through the simulated scale and the bridge, and all of them counted.
    assert "drops pencils on a simulated Scout Pro on /dev/pts/" in out
    total = int(re.search(r"Session 1 finished: (\d+) exercises", out).group(1))
    assert total > 0
    assert f"Pencils in the simulated bin: {total}; counted by the server: {total}\n" in out
    # The robot the patient watched said what it performed, so the dashboard showed it ready.
    with sqlite3.connect(tmp_path / "demo.db") as db:
        said = [
            json.loads(d)
            for (d,) in db.execute(
                "SELECT data FROM session_event WHERE type = 'robot_status' ORDER BY seq"
            )
        ]
    assert said and all(s["healthy"] for s in said)
    assert said[-1]["command_version"] > 0


def test_a_demo_server_leaves_no_log_handler_on_the_streams_it_started_under(settings, capsys):
    # A server started while a test captured the output used to leave uvicorn writing to
    # those streams once closed: every later server's lines printed "--- Logging error ---".
    import contextlib
    import io
    import logging

    from app.demo import free_port, running_server

    streams = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(streams[0]),
        contextlib.redirect_stderr(streams[1]),
        running_server(settings, "127.0.0.1", free_port("127.0.0.1")),
    ):
        pass
    for stream in streams:
        stream.close()
    for name in ("uvicorn.error", "uvicorn.access"):
        logging.getLogger(name).warning("a later server's line")
    assert "Logging error" not in capsys.readouterr().err


@pytest.mark.parametrize("value", ["70000", "-1", "http"])
def test_demo_with_a_port_that_is_no_port_exits_2(capsys, value):
    with pytest.raises(SystemExit) as caught:
        main(["demo", "--port", value])
    assert caught.value.code == 2
    # 0 is allowed (any free port): the message says so rather than "at least 1".
    assert f"'{value}' is not 0 (any free port) or 1-65535" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("protocol", "learner", "offered"),
    [
        ("tapus-exp1", "response-surface", "pgrl, thompson"),
        ("mitsunaga-proxemics", "thompson", "response-surface"),
    ],
)
def test_demo_with_a_learner_the_protocol_does_not_offer_exits_2(
    capsys, protocol, learner, offered
):
    assert main(["demo", "--protocol", protocol, "--learner", learner, "--exit"]) == 2
    err = capsys.readouterr().err
    assert f"learner {learner!r} searches" in err and offered in err
    assert "Traceback" not in err


def test_a_device_bridge_given_a_folder_for_its_spool_exits_2_naming_it(capsys, tmp_path):
    where = ["--server", "http://127.0.0.1:9", "--session", "1", "--token", "t"]
    serial = ["scale", "bridge", "--serial", "socket://127.0.0.1:9"]
    assert main([*serial, *where, "--spool", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path} is a folder: give the spool a file's name" in err
    assert "Traceback" not in err


def test_a_mocap_bridge_given_a_health_file_in_no_folder_exits_2_before_it_starts(capsys, tmp_path):
    # It used to run, logging 'the health hook failed' at every report, and never wrote one.
    where = ["--server", "http://127.0.0.1:9", "--session", "1", "--token", "t"]
    health = tmp_path / "missing" / "health.json"
    replay = ["mocap", "bridge", "--replay", str(tmp_path / "frames.jsonl")]
    with pytest.raises(SystemExit) as refused:
        main([*replay, *where, "--health-file", str(health)])
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --health-file: there is no folder {health.parent}" in err


# --- start-up ----------------------------------------------------------------------------


def test_attune_help_loads_no_environment_or_http_client():
    # Every `attune` start pays for what building the parser imports: gymnasium and numpy's
    # environments, httpx, or the ingest bench's asyncio, subprocesses and thread pool (some
    # 40 modules), are the commands' that run them, not --help's.
    ran = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "app.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert ran.stdout.startswith("usage: attune ")
    imported = {line.rsplit("|", 1)[-1].strip() for line in ran.stderr.splitlines()}
    assert "app.cli" in imported
    run_only = {"gymnasium", "httpx", "uvicorn", "asyncio", "subprocess", "concurrent.futures"}
    assert imported & run_only == set()


def test_a_reader_that_goes_away_ends_the_command_without_a_traceback():
    # `attune bench adaptation … | head`: head leaves after its lines, the bench goes on.
    command = [sys.executable, "-m", "app.cli", "bench", "adaptation", "--patients", "2"]
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE) as ran:
        ran.stdout.close()
        err = ran.stderr.read().decode()
    assert ran.returncode == 1
    assert "Traceback" not in err and "BrokenPipeError" not in err
