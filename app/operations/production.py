"""Production mode: no default secret, no plain HTTP; each refusal says how to fix it."""

from __future__ import annotations

from sqlalchemy.engine import make_url

from app.settings import Settings

# Passwords that appear in our examples, or that every scanner tries first.
DEFAULT_SECRETS = {"", "secret", "change-me", "changeme", "password", "postgres", "attune", "admin"}
MIN_PASSWORD = 12


class ProductionRefused(Exception):
    """Production settings that are not safe; the message lists every problem and its fix."""


def production_problems(settings: Settings) -> list[str]:
    """What is unsafe about these settings for a clinic, each with how to fix it."""
    problems = []
    if settings.tls == "off":
        problems.append(
            "it would serve over plain HTTP (ATTUNE_TLS=off): passwords and patient data would "
            "cross the clinic network unencrypted. Put the TLS proxy in front (docker compose "
            "--profile tls, ATTUNE_TLS=proxy), or serve HTTPS directly with --certfile and "
            "--keyfile (or ATTUNE_TLS=direct with ATTUNE_TLS_CERT_FILE and ATTUNE_TLS_KEY_FILE)"
        )
    if settings.tls == "direct" and not (settings.tls_cert_file and settings.tls_key_file):
        problems.append("ATTUNE_TLS=direct needs ATTUNE_TLS_CERT_FILE and ATTUNE_TLS_KEY_FILE")
    for name in ("tls_cert_file", "tls_key_file"):
        path = getattr(settings, name)
        if settings.tls == "direct" and path is not None and not path.is_file():
            problems.append(f"ATTUNE_{name.upper()}={path} is not a file")
    if not (settings.public_url or "").startswith("https://"):
        problems.append(
            f"ATTUNE_PUBLIC_URL is {settings.public_url or 'not set'}: set it to the https:// "
            "address the tablets open (e.g. https://attune.clinic.local)"
        )
    if not settings.cookie_secure:
        problems.append("ATTUNE_COOKIE_SECURE=false sends the sign-in cookie over HTTP: remove it")
    url = make_url(settings.resolved_database_url)
    if url.get_backend_name() != "sqlite" and (url.password or "") in DEFAULT_SECRETS:
        problems.append(
            "the database password is a default or empty one: choose a long random one "
            "(e.g. `openssl rand -base64 24`), set it in PostgreSQL and in ATTUNE_DATABASE_URL "
            "(or ATTUNE_DATABASE_URL_FILE)"
        )
    if settings.password_hash_cost != "standard":
        problems.append(
            f"ATTUNE_PASSWORD_HASH_COST={settings.password_hash_cost} hashes passwords cheaply "
            "(for test suites): a stolen database would give them up fast. Remove it"
        )
    password = settings.admin_password
    if password is not None and (password in DEFAULT_SECRETS or len(password) < MIN_PASSWORD):
        problems.append(
            f"ATTUNE_ADMIN_PASSWORD is a default or shorter than {MIN_PASSWORD} characters: "
            "choose a long one (or put it in a file named by ATTUNE_ADMIN_PASSWORD_FILE)"
        )
    return problems


def check_production(settings: Settings) -> None:
    """Raise ProductionRefused in production mode when anything is unsafe."""
    if settings.mode != "production":
        return
    problems = production_problems(settings)
    if problems:
        lines = "\n".join(f"  - {p}" for p in problems)
        raise ProductionRefused(
            f"production mode (ATTUNE_MODE=production) refuses to start:\n{lines}\n"
            "Fix these, or run with ATTUNE_MODE=development on a test machine."
        )
