"""Every setting is documented once; secrets come from files; production refuses what is unsafe."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from pydantic_settings import SettingsError

from app.operations.production import ProductionRefused, check_production
from app.settings import Settings

EXAMPLE = Path(__file__).resolve().parents[2] / ".env.example"


def documented() -> list[str]:
    """The settings .env.example gives a value for (commented-out examples are not settings)."""
    return re.findall(r"^ATTUNE_([A-Z_]+)=", EXAMPLE.read_text(), flags=re.MULTILINE)


def test_every_setting_is_in_env_example_once_with_its_default():
    names = documented()
    fields = [name.upper() for name in Settings.model_fields]
    assert sorted(names) == sorted(fields)
    text = EXAMPLE.read_text()
    for name, field in Settings.model_fields.items():
        value = re.search(rf"^ATTUNE_{name.upper()}=(.*)$", text, flags=re.MULTILINE)[1]
        default = field.default
        shown = "" if default is None else str(default).lower()
        assert value.lower() in (shown, shown.removesuffix(".0")), (name, value, default)
        # A comment says what it is: the line before is a comment or another setting.
        before = text[: text.index(f"ATTUNE_{name.upper()}=")].rstrip("\n").rsplit("\n", 1)[-1]
        assert before.startswith(("#", "ATTUNE_")), name


def test_the_example_file_is_what_it_documents(tmp_path, monkeypatch):
    """Read as a .env, the example gives the defaults."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / ".env").write_text(EXAMPLE.read_text())
    assert Settings() == Settings(_env_file=None)


def test_a_secret_can_come_from_a_file(tmp_path, monkeypatch):
    secret = tmp_path / "db_url"
    secret.write_text("postgresql+psycopg://attune:Long-Random-1@db/attune\n")
    monkeypatch.setenv("ATTUNE_DATABASE_URL_FILE", str(secret))
    assert Settings(_env_file=None).database_url.endswith(":Long-Random-1@db/attune")
    monkeypatch.setenv("ATTUNE_DATABASE_URL", "sqlite:///x.db")
    with pytest.raises(SettingsError) as both:
        Settings(_env_file=None)
    assert "not both" in str(both.value.__cause__)
    monkeypatch.delenv("ATTUNE_DATABASE_URL")
    monkeypatch.setenv("ATTUNE_DATABASE_URL_FILE", str(tmp_path / "missing"))
    with pytest.raises(SettingsError) as missing:
        Settings(_env_file=None)
    assert "ATTUNE_DATABASE_URL_FILE=" in str(missing.value.__cause__)
    assert "No such file" in str(missing.value.__cause__)


SAFE = {
    "mode": "production",
    "tls": "proxy",
    "public_url": "https://attune.clinic.local",
    "database_url": "postgresql+psycopg://attune:q8Xr-long-random@db/attune",
    "admin_password": "a-long-admin-passphrase",
    "password_hash_cost": "standard",  # the suite's environment says quick
}


def test_production_starts_with_safe_settings_and_development_never_refuses():
    check_production(Settings(_env_file=None, **SAFE))
    check_production(Settings(_env_file=None, tls="off", admin_password="admin"))


@pytest.mark.parametrize(
    ("change", "says"),
    [
        ({"tls": "off"}, "plain HTTP"),
        ({"public_url": "http://attune.local"}, "https://"),
        ({"cookie_secure": False}, "COOKIE_SECURE"),
        ({"database_url": "postgresql+psycopg://attune:secret@db/attune"}, "database password"),
        ({"database_url": "postgresql+psycopg://attune@db/attune"}, "database password"),
        ({"admin_password": "change-me"}, "ATTUNE_ADMIN_PASSWORD"),
        ({"tls": "direct"}, "ATTUNE_TLS_CERT_FILE"),
        ({"password_hash_cost": "quick"}, "ATTUNE_PASSWORD_HASH_COST"),
    ],
)
def test_production_refuses_unsafe_settings_and_says_how_to_fix_them(change, says):
    with pytest.raises(ProductionRefused) as refused:
        check_production(Settings(_env_file=None, **{**SAFE, **change}))
    message = str(refused.value)
    assert "refuses to start" in message and says in message


def test_a_wrong_value_is_named_by_its_variable_in_one_line(monkeypatch, tmp_path):
    from app.operations.startup import StartError, load_settings

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_TLS", "bogus")
    monkeypatch.setenv("ATTUNE_TOKEN_HOURS", "-1")
    with pytest.raises(StartError) as wrong:
        load_settings()
    message = str(wrong.value)
    assert "ATTUNE_TLS: Input should be 'off', 'proxy' or 'direct'" in message
    assert "ATTUNE_TOKEN_HOURS" in message and "\n" not in message


def test_the_clinic_time_zone_is_an_iana_name_and_a_wrong_one_stops_the_start(
    monkeypatch, tmp_path
):
    from app.operations.startup import StartError, load_settings

    monkeypatch.chdir(tmp_path)
    assert Settings(_env_file=None).timezone == "UTC"
    monkeypatch.setenv("ATTUNE_TIMEZONE", "Europe/Paris")
    assert load_settings().timezone == "Europe/Paris"
    monkeypatch.setenv("ATTUNE_TIMEZONE", "Europe/Pariss")
    with pytest.raises(StartError) as wrong:
        load_settings()
    assert str(wrong.value) == (
        "the settings are not valid: ATTUNE_TIMEZONE: 'Europe/Pariss' is not a time zone name; "
        "give an IANA name such as Europe/Paris, America/New_York or UTC"
    )


def test_the_server_time_names_the_clinic_time_zone(settings):
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(settings.model_copy(update={"timezone": "Asia/Tokyo"}))) as client:
        answer = client.get("/api/time").json()
    assert answer["timezone"] == "Asia/Tokyo"
    assert answer["now"].endswith(("Z", "+00:00"))


@pytest.mark.parametrize("command", ["serve", "start", "migrate"])
def test_an_unknown_time_zone_stops_the_server_commands_with_the_message(
    command, monkeypatch, tmp_path, capsys
):
    from app.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.setenv("ATTUNE_TIMEZONE", "Mars/Olympus")
    assert main([command]) == 2
    err = capsys.readouterr().err
    assert err.startswith("attune: error: the settings are not valid: ATTUNE_TIMEZONE: ")
    assert "'Mars/Olympus' is not a time zone name" in err and "Traceback" not in err
    assert not (tmp_path / "data").exists()  # refused before touching anything


@pytest.mark.parametrize(
    ("url", "said"),
    [
        ("nope", "'nope' is not a database URL"),
        ("mysql://clinic@db/attune", "Attune runs on SQLite or PostgreSQL"),
        ("postgresql+nodriver://db/attune", "no driver 'postgresql+nodriver' here"),
    ],
)
def test_a_database_url_attune_cannot_use_stops_migrate_with_the_message(
    url, said, monkeypatch, tmp_path, capsys
):
    from app.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", url)
    assert main(["migrate"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("attune: error: the settings are not valid: ATTUNE_DATABASE_URL: ")
    assert said in err and "Traceback" not in err


@pytest.mark.parametrize("command", ["serve", "start"])
@pytest.mark.parametrize("asked", [["--workers", "2"], ["ATTUNE_WORKERS=3"]])
def test_sqlite_refuses_more_than_one_worker_before_touching_anything(
    command, asked, monkeypatch, tmp_path, capsys
):
    from app.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATA_DIR", str(tmp_path / "data"))
    options = asked if asked[0] == "--workers" else []
    if not options:
        monkeypatch.setenv(*asked[0].split("="))
    assert main([command, *options]) == 2
    err = capsys.readouterr().err
    workers = options[1] if options else "3"
    assert f"SQLite takes one worker process, not {workers}: use PostgreSQL" in err
    assert "Traceback" not in err
    assert not (tmp_path / "data").exists()
