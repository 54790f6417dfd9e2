"""Settings from the environment (prefix ATTUNE_) or a .env file, injected into create_app."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Every setting Attune reads; `.env.example` documents each one."""

    model_config = SettingsConfigDict(env_prefix="ATTUNE_", env_file=".env", extra="ignore")

    data_dir: Path = Field(Path("data"), description="folder for the SQLite database and logs")
    database_url: str | None = Field(
        None,
        description="SQLAlchemy URL; default sqlite in data_dir; "
        "postgresql+psycopg://user@host/db for deployments",
    )
    token_hours: float = Field(12.0, gt=0, description="how long a clinician's sign-in lasts")
    cookie_secure: bool = Field(True, description="send the sign-in cookie over HTTPS only")
    live_tick_seconds: float = Field(
        1.0, gt=0, description="how often live sessions close windows whose time has passed"
    )
    live_clock_tolerance_seconds: float = Field(
        300.0, gt=0, description="how far a live event's time may be from the server's clock"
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

    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'attune.db').resolve()}"
