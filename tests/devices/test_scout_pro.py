"""The Scout Pro protocol: readings and commands survive a round trip; bad lines say why."""

from decimal import Decimal

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.devices.common.serial_settings import SerialSettings
from app.devices.scale.scout_pro import (
    UNITS,
    AutoPrint,
    ModeQuery,
    Print,
    Reading,
    ScaleProtocolError,
    SetUnit,
    StableOnly,
    Tare,
    Version,
    encode_command,
    format_command,
    format_reading,
    parse_command,
    parse_reading,
    weight_text,
)

weights = st.builds(
    lambda units, decimals, negative: Decimal(units).scaleb(-decimals) * (-1 if negative else 1),
    st.integers(0, 10**9),
    st.integers(0, 4),
    st.booleans(),
).filter(lambda w: len(str(w)) <= 12)
legends = st.one_of(
    st.just(""),
    st.just("TOTAL"),
    st.builds(
        lambda h, m, s: f"{h:02d}:{m:02d}:{s:02d}",
        st.integers(0, 99),
        st.integers(0, 59),
        st.integers(0, 59),
    ),
)
readings = st.builds(Reading, weights, st.sampled_from(UNITS), st.booleans(), legends)


@given(readings)
def test_a_formatted_reading_parses_back_to_itself(reading):
    line = format_reading(reading)
    parsed = parse_reading(line + "\r\n")
    assert parsed == reading
    assert str(parsed.weight) == str(reading.weight)  # the printed decimals are kept
    assert format_reading(parsed) == line


@given(readings)
def test_the_weight_field_is_right_justified_in_twelve_characters(reading):
    line = format_reading(reading)
    assert line[:12].lstrip() == str(reading.weight)
    assert line[12] == " "
    assert line[13:].split()[0] == reading.unit


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("       12.72 g    ?\r\n", Reading(Decimal("12.72"), "g", False)),
        ("       12.72 g     \r\n", Reading(Decimal("12.72"), "g", True)),
        ("      -12.72 g\r\n", Reading(Decimal("-12.72"), "g", True)),
        ("-      12.72 g    ?", Reading(Decimal("-12.72"), "g", False)),
        ("12.72 g", Reading(Decimal("12.72"), "g", True)),  # columns are not trusted
        ("     207.80 g      TOTAL", Reading(Decimal("207.80"), "g", True, "TOTAL")),
        ("     176.30 g    ? 00:00:15", Reading(Decimal("176.30"), "g", False, "00:00:15")),
        ("       0.448 oz", Reading(Decimal("0.448"), "oz", True)),
        ("          12 PCS", Reading(Decimal("12"), "PCS", True)),
        (b"       1.0000 lb   \r\n", Reading(Decimal("1.0000"), "lb", True)),
    ],
)
def test_parses_balance_output(line, expected):
    assert parse_reading(line) == expected


def test_grams_converts_exactly_and_parts_counting_has_none():
    assert parse_reading("1.000 oz").grams == pytest.approx(28.349523125)
    assert parse_reading("1.0000 lb").grams == pytest.approx(453.59237)
    assert parse_reading("12.72 g").grams == pytest.approx(12.72)
    assert parse_reading("12 PCS").grams is None


@pytest.mark.parametrize(
    ("line", "says"),
    [
        (b"\xff\xfe\x00 12.72 g", "garbage"),
        ("12.72 g\x07", "control characters"),
        ("", "empty"),
        ("   \r\n", "empty"),
        ("       12.72", "no unit"),
        ("2.7", "no unit"),
        ("       12.72 kg", "unknown unit 'kg'"),
        ("       12.7x g", "not a number"),
        ("       1.2.3 g", "not a number"),
        ("           - g", "not a number"),
        ("          OL", "overload"),
        ("         -OL g", "overload"),
        ("Err 0", "overload or error"),
        ("g 0A 0S", "not a number"),
        ("SCOUT PRO SIMULATOR 1.00", "not a number"),
        ("1" * 90 + " g", "too long"),
    ],
)
def test_malformed_lines_raise_with_a_clear_message(line, says):
    with pytest.raises(ScaleProtocolError, match=says):
        parse_reading(line)


@pytest.mark.parametrize(
    ("text", "command"),
    [
        ("P", Print()),
        ("T", Tare()),
        ("0A", AutoPrint("off")),
        ("SA", AutoPrint("stable")),
        ("CA", AutoPrint("continuous")),
        ("1A", AutoPrint(1)),
        ("3600A", AutoPrint(3600)),
        ("0S", StableOnly(False)),
        ("1S", StableOnly(True)),
        ("?", ModeQuery()),
        ("V", Version()),
        *[(f"{i}M", SetUnit(unit)) for i, unit in enumerate(UNITS)],
    ],
)
def test_commands_round_trip(text, command):
    assert parse_command(text + "\r") == command
    assert parse_command(text + "\r\n") == command
    assert parse_command(text.encode()) == command
    assert format_command(command) == text
    assert encode_command(command) == (text + "\r\n").encode()
    assert encode_command(command, "\r") == (text + "\r").encode()


@given(st.integers(1, 3600))
def test_every_interval_round_trips(seconds):
    assert parse_command(format_command(AutoPrint(seconds))) == AutoPrint(seconds)


@pytest.mark.parametrize("text", ["X", "3601A", "-5A", "6M", "2S", "PP", "", b"\xff\r"])
def test_unknown_commands_raise(text):
    with pytest.raises(ScaleProtocolError):
        parse_command(text)


@pytest.mark.parametrize(
    "command", [AutoPrint(0), AutoPrint(3601), AutoPrint("sometimes"), SetUnit("kg")]
)
def test_commands_that_do_not_exist_cannot_be_formatted(command):
    with pytest.raises(ScaleProtocolError):
        format_command(command)


def test_a_command_ends_in_cr_or_crlf():
    with pytest.raises(ScaleProtocolError):
        encode_command(Print(), "\n")


def test_serial_settings_default_to_the_factory_2400_7n1():
    s = SerialSettings()
    assert (s.baudrate, s.bytesize, s.parity, s.stopbits) == (2400, 7, "N", 1)
    assert SerialSettings(baudrate=9600, bytesize=8, parity="E", stopbits=2).baudrate == 9600
    for bad in ({"bytesize": 9}, {"parity": "X"}, {"stopbits": 3}, {"baudrate": 0}):
        with pytest.raises(ValueError):
            SerialSettings(**bad)


def test_weight_text_rounds_to_the_resolution_and_never_prints_minus_zero():
    assert str(weight_text(12.345678, 2)) == "12.35"
    assert str(weight_text(-0.001, 2)) == "0.00"
    assert str(weight_text(-3.1, 2)) == "-3.10"
