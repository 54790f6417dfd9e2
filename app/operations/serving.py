"""Serving the clinic app with uvicorn: what ``attune serve`` and ``attune start`` share."""

from __future__ import annotations

import argparse
import ssl
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.arguments import port, positive_int
from app.operations.startup import StartError, load_settings

if TYPE_CHECKING:
    from app.settings import Settings

# uvicorn kills a worker that does not answer its supervisor's ping in time (5 s by default)
# and starts another: on a busy small server a worker still importing the app misses that,
# and the new one too, round after round. A hung worker is still replaced, later.
WORKER_PING_SECONDS = 60


def add_listen_options(parser: argparse.ArgumentParser) -> None:
    """Where to listen, with how many workers, and the certificate for HTTPS."""
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--port", type=port, default=8000, help="port (default 8000)")
    parser.add_argument(
        "--workers",
        type=positive_int,
        help="worker processes, PostgreSQL only above 1 (default: ATTUNE_WORKERS, 1)",
    )
    parser.add_argument(
        "--certfile",
        type=Path,
        metavar="PEM",
        help="serve HTTPS with this certificate (chain), with --keyfile "
        "(default: ATTUNE_TLS_CERT_FILE when ATTUNE_TLS=direct)",
    )
    parser.add_argument(
        "--keyfile",
        type=Path,
        metavar="PEM",
        help="the certificate's private key (default: ATTUNE_TLS_KEY_FILE when ATTUNE_TLS=direct)",
    )


def serving_settings(args: argparse.Namespace) -> Settings:
    """The settings, HTTPS with --certfile and --keyfile, refused when unsafe in production."""
    from app.operations.production import ProductionRefused, check_production

    settings = load_settings()
    if (args.certfile is None) != (args.keyfile is None):
        raise StartError(
            "--certfile and --keyfile go together: give the certificate and its private key"
        )
    if args.certfile is not None:
        settings = settings.model_copy(
            update={"tls": "direct", "tls_cert_file": args.certfile, "tls_key_file": args.keyfile}
        )
    try:
        check_production(settings)
    except ProductionRefused as exc:
        raise StartError(str(exc)) from None
    return settings


def _check_certificate(cert: Path, key: Path) -> None:
    """Refuse, before serving, files uvicorn could not read or that are no certificate and key."""
    for path, what in ((cert, "certificate"), (key, "private key")):
        try:
            path.open("rb").close()
        except OSError as exc:
            raise StartError(f"cannot read the {what} file {path}: {exc.strerror}") from None
    try:
        ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER).load_cert_chain(cert, key)
    except ssl.SSLError as exc:
        raise StartError(
            f"{cert} and {key} are not a PEM certificate and its private key ({exc.reason or exc})"
        ) from None


def server_options(settings: Settings) -> dict[str, Any]:
    """uvicorn's TLS and proxy options for these settings."""
    options: dict[str, Any] = {"forwarded_allow_ips": settings.forwarded_allow_ips}
    options["proxy_headers"] = settings.tls == "proxy"
    if settings.tls == "direct":
        if not (settings.tls_cert_file and settings.tls_key_file):
            raise StartError(
                "ATTUNE_TLS=direct needs ATTUNE_TLS_CERT_FILE and ATTUNE_TLS_KEY_FILE "
                "(or --certfile and --keyfile)"
            )
        _check_certificate(settings.tls_cert_file, settings.tls_key_file)
        options["ssl_certfile"] = str(settings.tls_cert_file)
        options["ssl_keyfile"] = str(settings.tls_key_file)
    return options


def worker_count(args: argparse.Namespace, settings: Settings) -> int:
    """--workers, else ATTUNE_WORKERS; more than one only on PostgreSQL."""
    workers = args.workers or settings.workers
    if workers > 1 and settings.resolved_database_url.startswith("sqlite"):
        raise StartError(
            f"SQLite takes one worker process, not {workers}: use PostgreSQL "
            "(ATTUNE_DATABASE_URL) for more (--workers, ATTUNE_WORKERS)"
        )
    return workers


def serve(args: argparse.Namespace, options: dict[str, Any], workers: int) -> None:
    """Serve the app (each worker reads the settings from the environment) until stopped."""
    import uvicorn

    uvicorn.run(
        "app.main:app_from_environment",
        factory=True,
        host=args.host,
        port=args.port,
        workers=workers,
        timeout_worker_healthcheck=WORKER_PING_SECONDS,
        log_level="info",
        **options,
    )
