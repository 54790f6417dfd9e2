"""The start-up sequence the container runs: read the settings, migrate, the first admin."""

from __future__ import annotations

from typing import TYPE_CHECKING

# Pydantic, SQLAlchemy and Alembic are imported by the steps that use them: every `attune`
# command imports StartError from here, and most never read the settings.
if TYPE_CHECKING:
    from app.settings import Settings


class StartError(Exception):
    """The server cannot start as configured; the message says what to change."""


def load_settings() -> Settings:
    """Settings from the environment, with a one-line reason when they cannot be read."""
    from pydantic import ValidationError
    from pydantic_settings import SettingsError

    from app.settings import Settings

    try:
        return Settings()
    except SettingsError as exc:
        raise StartError(str(exc.__cause__ or exc)) from None
    except ValidationError as exc:
        wrong = "; ".join(
            # A validator's own message reads better without pydantic's "Value error, ".
            f"ATTUNE_{'_'.join(map(str, e['loc'])).upper()}: "
            f"{e['msg'].removeprefix('Value error, ')}"
            for e in exc.errors()
        )
        raise StartError(f"the settings are not valid: {wrong}") from None


def ensure_admin(settings: Settings) -> str | None:
    """Create ATTUNE_ADMIN_USERNAME as an admin if no account has that name; what was done."""
    from sqlalchemy import select

    from app.accounts.models import Clinician
    from app.accounts.service import create_clinician
    from app.db import make_engine, make_sessionmaker
    from app.errors import DomainError

    username = settings.admin_username
    if not username:
        return None
    if not settings.admin_password:
        raise StartError(
            f"ATTUNE_ADMIN_USERNAME={username} needs ATTUNE_ADMIN_PASSWORD or "
            "ATTUNE_ADMIN_PASSWORD_FILE"
        )
    engine = make_engine(settings.resolved_database_url)
    try:
        with make_sessionmaker(engine)() as db, db.begin():
            existing = db.scalar(select(Clinician).where(Clinician.username == username))
            if existing is not None:
                # A restart must not reset a password the admin has changed since.
                return f"admin {username!r} exists; left as it is"
            create_clinician(
                db,
                username=username,
                password=settings.admin_password,
                role="admin",
                hash_cost=settings.password_hash_cost,  # these settings', not the environment's
            )
            return f"created admin {username!r}"
    except DomainError as exc:
        raise StartError(f"cannot create the admin {username!r}: {exc}") from None
    finally:
        engine.dispose()


def prepare(settings: Settings) -> list[str]:
    """Everything between the checks and serving: migrations, the first admin; what was done."""
    from app.migrate import migrate

    said = [migrate(settings.resolved_database_url)]
    admin = ensure_admin(settings)
    if admin:
        said.append(admin)
    return said
