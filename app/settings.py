"""Settings from the environment (prefix ATTUNE_) or a .env file, injected into create_app."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from pydantic import Field, field_validator
from pydantic.fields import FieldInfo
from pydantic_settings import (
    BaseSettings,
    EnvSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

PREFIX = "ATTUNE_"


class SettingsFileError(ValueError):
    """An ATTUNE_X_FILE that cannot be read, or given beside ATTUNE_X."""


class FileSecretsSource(EnvSettingsSource):
    """``ATTUNE_X_FILE=/run/secrets/x``: the setting X is that file's content (Docker secrets)."""

    def get_field_value(self, field: FieldInfo, field_name: str) -> tuple[Any, str, bool]:
        name = f"{PREFIX}{field_name.upper()}"
        path = os.environ.get(f"{name}_FILE")
        if not path:
            return None, field_name, False
        if os.environ.get(name):  # empty means unset, as everywhere (env_ignore_empty)
            raise SettingsFileError(f"set {name} or {name}_FILE, not both")
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise SettingsFileError(f"{name}_FILE={path}: {exc.strerror}") from None
        return text.rstrip("\r\n"), field_name, False


def database_url_problem(text: str) -> str | None:
    """What makes ``text`` no SQLite or PostgreSQL URL with its driver installed, or None."""
    # SQLAlchemy is loaded only when a URL is given, not at every `attune` start.
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        url = make_url(text)
    except ArgumentError:
        return f"{text!r} is not a database URL (sqlite:///FILE or postgresql+psycopg://...)"
    shown = text if url.password is None else url.render_as_string(hide_password=True)
    if url.get_backend_name() not in ("sqlite", "postgresql"):
        return f"{shown}: Attune runs on SQLite or PostgreSQL"
    try:
        url.get_dialect().import_dbapi()
    except (ArgumentError, ImportError) as exc:
        return (
            f"{shown}: no driver {url.drivername!r} here ({exc}); PostgreSQL's is "
            "postgresql+psycopg://"
        )
    return None


class Settings(BaseSettings):
    """Every setting Attune reads; `.env.example` documents each one (a test checks)."""

    # An empty value (ATTUNE_PUBLIC_URL=) means the default, as in .env.example.
    model_config = SettingsConfigDict(
        env_prefix=PREFIX, env_file=".env", extra="ignore", env_ignore_empty=True
    )

    data_dir: Path = Field(Path("data"), description="folder for the SQLite database and logs")
    database_url: str | None = Field(
        None,
        description="SQLAlchemy URL; default sqlite in data_dir; "
        "postgresql+psycopg://user@host/db for deployments",
    )
    token_hours: float = Field(12.0, gt=0, description="how long a clinician's sign-in lasts")
    cookie_secure: bool = Field(True, description="send the sign-in cookie over HTTPS only")
    live_tick_seconds: float = Field(
        1.0,
        gt=0,
        description="at most how long the server waits to close a live window that has ended",
    )
    live_clock_tolerance_seconds: float = Field(
        300.0, gt=0, description="how far a live event's time may be from the server's clock"
    )
    workers: int = Field(
        1, ge=1, le=64, description="worker processes of attune start / serve (PostgreSQL above 1)"
    )
    database_slots: int = Field(
        8, ge=1, le=32, description="requests doing database work at once (others wait)"
    )
    database_wait_seconds: float = Field(
        2.0, gt=0, description="how long a request waits for a database slot before a 503"
    )
    database_lock_timeout_seconds: float = Field(
        5.0, gt=0, description="how long the database waits for a connection or a lock"
    )
    epi_extraversion_threshold: float = Field(
        12.0, ge=0, le=24, description="EPI E score from which a patient counts as an extrovert"
    )
    timezone: str = Field(
        "UTC",
        description="the clinic's time zone, an IANA name (e.g. Europe/Paris): the dashboard, "
        "reports and exports show times in it, labelled",
    )
    mode: Literal["development", "production"] = Field(
        "development",
        description="production refuses to start with a default secret or over plain HTTP",
    )
    public_url: str | None = Field(
        None, description="the address tablets open, e.g. https://attune.clinic.local"
    )
    tls: Literal["off", "proxy", "direct"] = Field(
        "off",
        description="who speaks HTTPS: off (plain HTTP), proxy (a reverse proxy in front), "
        "direct (attune serve itself, with tls_cert_file and tls_key_file)",
    )
    tls_cert_file: Path | None = Field(None, description="PEM certificate (chain) for tls=direct")
    tls_key_file: Path | None = Field(None, description="PEM private key for tls=direct")
    forwarded_allow_ips: str = Field(
        "127.0.0.1",
        description="addresses of the reverse proxy whose X-Forwarded-* headers are trusted",
    )
    password_hash_cost: Literal["standard", "quick"] = Field(
        "standard",
        description="argon2 cost of new password hashes: standard (RFC 9106, 64 MiB), or "
        "quick for tests only (production mode refuses it)",
    )
    site_name: str | None = Field(None, description="the clinic's name, printed on reports")
    admin_username: str | None = Field(
        None, description="attune start creates this admin if it does not exist"
    )
    admin_password: str | None = Field(
        None, description="the first admin's password (ATTUNE_ADMIN_PASSWORD_FILE to read it)"
    )
    pseudonym_key: str | None = Field(
        None,
        min_length=32,
        description="the secret that keys researchers' pseudonyms (HMAC of the patient id); "
        "default: a random key kept in data_dir/pseudonym.key",
    )

    @field_validator("database_url")
    @classmethod
    def _usable_database_url(cls, url: str | None) -> str | None:
        problem = url and database_url_problem(url)
        if problem:
            raise ValueError(problem)
        return url

    @field_validator("timezone")
    @classmethod
    def _known_time_zone(cls, name: str) -> str:
        try:
            ZoneInfo(name)
        except (ZoneInfoNotFoundError, ValueError):
            raise ValueError(
                f"{name!r} is not a time zone name; give an IANA name such as Europe/Paris, "
                "America/New_York or UTC"
            ) from None
        return name

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        files = FileSecretsSource(settings_cls, env_prefix=PREFIX)
        return init_settings, env_settings, files, dotenv_settings

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'attune.db').resolve()}"
