"""The simulated Scout Pro answers every command over a real pty, as the balance would."""

from __future__ import annotations

import argparse
import contextlib
import threading
import time
from collections.abc import Iterator

import pytest
from device_helpers import FakeClock, wait_for

from app.devices.common.serial_port import open_port
from app.devices.scale.cli import add_simulator_arguments, simulator_main
from app.devices.scale.links import TcpListenLink
from app.devices.scale.scout_pro import ScaleProtocolError, parse_reading
from app.devices.scale.simulator import (
    VERSION_LINE,
    ScaleSimulator,
    SimulatorSettings,
    pty_simulator,
)


class Terminal:
    """The bridge's end of the line: write commands, read CRLF lines."""

    def __init__(self, port) -> None:
        self.port = port
        self.buffer = b""

    def send(self, text: str) -> None:
        self.port.write(text.encode("ascii") + b"\r\n")

    def lines(self, n: int, timeout: float = 5.0) -> list[str]:
        deadline = time.monotonic() + timeout
        while self.buffer.count(b"\r\n") < n:
            if time.monotonic() > deadline:
                raise AssertionError(f"wanted {n} lines, got {self.buffer!r}")
            self.buffer += self.port.read(self.port.in_waiting or 1)
        *got, self.buffer = self.buffer.split(b"\r\n", n)
        return [line.decode("ascii") for line in got]

    def ask(self, text: str) -> str:
        self.send(text)
        return self.lines(1)[0]

    def quiet(self, seconds: float = 0.1) -> bytes:
        """What arrives in ``seconds`` (expected: nothing)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.buffer += self.port.read(self.port.in_waiting or 1)
        data, self.buffer = self.buffer, b""
        return data


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def make(clock) -> Iterator:
    made = []

    def make(**settings) -> tuple[ScaleSimulator, Terminal]:
        settings = {"noise_sd": 0.0, "settle_seconds": 1.5, "seed": 1, **settings}
        simulator, path = pty_simulator(SimulatorSettings(**settings), clock=clock)
        port = open_port(path)
        made.append((simulator, port))
        simulator.start()
        return simulator, Terminal(port)

    yield make
    for simulator, port in made:
        port.close()
        simulator.close()


def test_print_answers_the_weight_and_marks_it_unstable_while_it_settles(make, clock):
    scale, term = make()
    assert parse_reading(term.ask("P")) == parse_reading("0.00 g")
    scale.drop(2)
    unstable = parse_reading(term.ask("P"))
    assert not unstable.stable and unstable.unit == "g"
    clock.advance(1.5)
    line = term.ask("P")
    assert line == "       12.40 g     "
    assert parse_reading(line).stable


def test_tare_zeroes_what_is_on_the_pan(make, clock):
    scale, term = make(load_grams=150.0)
    assert term.ask("P").split()[0] == "150.00"
    term.send("T")
    wait_for(lambda: scale.tare_grams == 150.0, what="the tare")
    clock.advance(2)
    assert term.ask("P").split()[0] == "0.00"
    scale.remove(1)
    clock.advance(2)
    assert term.ask("P").split()[0] == "-6.20"


def test_units_convert_the_weight(make, clock):
    scale, term = make(load_grams=453.59237)
    expected = ["453.59 g", "16.000 oz", "14.583 ozt", "291.67 dwt", "73 PCS", "1.0000 lb"]
    for index, reading in enumerate(expected):
        term.send(f"{index}M")
        wait_for(lambda: scale.unit == reading.split()[1], what="the unit")  # noqa: B023
        assert " ".join(term.ask("P").split()) == reading


def test_mode_query_and_version(make):
    _, term = make()
    assert term.ask("?") == "g 0A 0S"
    term.send("SA")
    term.send("1S")
    assert term.ask("?") == "g SA 1S"
    assert term.ask("V") == VERSION_LINE


def test_continuous_auto_print_prints_each_period(make, clock):
    scale, term = make(continuous_seconds=0.1)
    term.send("CA")
    wait_for(lambda: scale.auto_print == "continuous", what="continuous mode")
    term.quiet(0.05)
    for _ in range(3):
        clock.advance(0.1)
        assert parse_reading(term.lines(1)[0]).weight == 0
    assert term.quiet(0.05) == b""  # the clock stood still: nothing more
    term.send("0A")
    wait_for(lambda: scale.auto_print == "off", what="auto-print off")
    clock.advance(5)
    assert term.quiet(0.05) == b""


def test_stable_only_holds_back_unstable_readings(make, clock):
    scale, term = make(continuous_seconds=0.1)
    term.send("1S")
    term.send("CA")
    wait_for(lambda: scale.stable_only and scale.auto_print == "continuous", what="modes")
    term.quiet(0.05)
    scale.drop()
    for _ in range(5):
        clock.advance(0.1)
    assert term.quiet(0.05) == b""  # still settling: nothing printed
    clock.advance(1.5)
    assert parse_reading(term.lines(1)[0]) == parse_reading("6.20 g")


def test_print_in_stable_only_mode_waits_for_stability(make, clock):
    scale, term = make()
    term.send("1S")
    wait_for(lambda: scale.stable_only, what="stable-only")
    scale.drop()
    term.send("P")
    assert term.quiet(0.05) == b""
    clock.advance(1.5)
    assert parse_reading(term.lines(1)[0]).stable


def test_on_stable_auto_print_prints_once_per_change(make, clock):
    scale, term = make()
    term.send("SA")
    wait_for(lambda: scale.auto_print == "stable", what="on-stable mode")
    scale.drop()
    clock.advance(0.5)
    assert term.quiet(0.05) == b""
    clock.advance(1.0)
    assert term.lines(1)[0].split()[0] == "6.20"
    clock.advance(10)
    assert term.quiet(0.05) == b""
    scale.drop()
    clock.advance(1.5)
    assert term.lines(1)[0].split()[0] == "12.40"


def test_interval_auto_print_carries_the_elapsed_time(make, clock):
    scale, term = make()
    term.send("15A")
    wait_for(lambda: scale.auto_print == 15, what="interval mode")
    first = parse_reading(term.lines(1)[0])
    clock.advance(15)
    second = parse_reading(term.lines(1)[0])
    assert (first.legend, second.legend) == ("00:00:00", "00:00:15")


def test_noise_has_the_configured_spread_and_settles_within_it(make, clock):
    scale, term = make(noise_sd=0.02, load_grams=100.0)
    weights = [float(parse_reading(term.ask("P")).weight) for _ in range(60)]
    assert all(abs(w - 100.0) < 0.15 for w in weights)
    assert len(set(weights)) > 3
    scale.drop()
    clock.advance(0.3)
    swaying = parse_reading(term.ask("P"))
    assert not swaying.stable


def test_overload_and_unknown_commands(make, clock):
    scale, term = make(capacity_grams=100.0)
    term.send("hello")  # ignored, as the balance ignores what it does not know
    scale.put(150.0)
    clock.advance(2)
    line = term.ask("P")
    with pytest.raises(ScaleProtocolError, match="overload"):
        parse_reading(line)
    assert scale.ignored_commands == 1


def test_drop_and_remove_are_safe_from_many_threads(make):
    scale, _ = make()
    workers = [threading.Thread(target=lambda: [scale.drop() for _ in range(50)]) for _ in range(4)]
    workers += [threading.Thread(target=lambda: [scale.remove() for _ in range(25)])]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert scale.net_grams == pytest.approx(175 * 6.2)


def test_it_serves_a_pyserial_socket_url():
    link = TcpListenLink("127.0.0.1", 0)
    with ScaleSimulator(link, SimulatorSettings(noise_sd=0, settle_seconds=0)) as scale:
        scale.drop(3)
        port = open_port(link.url)
        try:
            assert Terminal(port).ask("P").split()[:2] == ["18.60", "g"]
        finally:
            port.close()


def test_the_command_makes_a_pty_and_says_where(tmp_path):
    parser = argparse.ArgumentParser()
    add_simulator_arguments(parser)
    args = parser.parse_args(["--settle-seconds", "0", "--noise-sd", "0", "--drop-every", "0.05"])
    said: list[str] = []
    stop = threading.Event()
    runner = threading.Thread(target=lambda: simulator_main(args, stop=stop, say=said.append))
    runner.start()
    try:
        line = wait_for(lambda: next((s for s in said if "--serial" in s), None), what="the path")
        path = line.split("--serial ")[1].split()[0]
        port = open_port(path)
        try:
            term = Terminal(port)
            wait_for(lambda: float(term.ask("P").split()[0]) >= 12.4, what="pencils dropping")
        finally:
            port.close()
    finally:
        stop.set()
        runner.join(timeout=5)
    assert not runner.is_alive()


def test_the_command_refuses_bad_arguments(capsys):
    parser = argparse.ArgumentParser()
    add_simulator_arguments(parser)
    for argv in (["--auto-print", "often"], ["--pencil-grams", "-1"], ["--listen", "nowhere"]):
        with pytest.raises(SystemExit) as exit_:
            parser.parse_args(argv)
        assert exit_.value.code == 2
    assert "off, stable, continuous" in capsys.readouterr().err


def test_a_port_it_cannot_open_exits_2_naming_it(tmp_path):
    parser = argparse.ArgumentParser()
    add_simulator_arguments(parser)
    missing = tmp_path / "no-such-port"
    said: list[str] = []
    assert simulator_main(parser.parse_args(["--port", str(missing)]), say=said.append) == 2
    assert said and "cannot open the line" in said[0] and str(missing) in said[0]


def test_it_talks_on_a_pyserial_url_it_connects_to():
    """``--port socket://...``: the simulator is the client, as on a serial-to-TCP server."""
    import socket

    with socket.create_server(("127.0.0.1", 0)) as server:
        server.settimeout(5)
        host, port = server.getsockname()[:2]
        parser = argparse.ArgumentParser()
        add_simulator_arguments(parser)
        args = parser.parse_args(
            ["--port", f"socket://{host}:{port}", "--noise-sd", "0", "--settle-seconds", "0"]
        )
        said: list[str] = []
        stop = threading.Event()
        runner = threading.Thread(target=lambda: simulator_main(args, stop=stop, say=said.append))
        runner.start()
        try:
            connection, _ = server.accept()
            with connection:
                # pyserial empties its input once connected: ask until the simulator answers.
                connection.settimeout(0.1)
                answer, deadline = b"", time.monotonic() + 5
                while not answer.endswith(b"\r\n") and time.monotonic() < deadline:
                    if not answer:
                        connection.sendall(b"V\r\n")
                    with contextlib.suppress(TimeoutError):
                        answer += connection.recv(100)
                assert answer.decode().split("\r\n")[0] == VERSION_LINE
        finally:
            stop.set()
            runner.join(timeout=5)
    assert any(f"socket://{host}:{port}" in s for s in said)
