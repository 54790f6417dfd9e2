"""docker-compose.yml as Debian's docker-compose reads it, set up the way docs/deploy.md says."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = shutil.which("docker-compose")
pytestmark = pytest.mark.skipif(COMPOSE is None, reason="apt-get install docker-compose")


@pytest.fixture
def deployment(tmp_path) -> Path:
    """A checkout's deployment files with .env from .env.example and the secrets made."""
    for name in ("docker-compose.yml", "Dockerfile", ".env.example"):
        shutil.copy(ROOT / name, tmp_path / name)
    shutil.copytree(ROOT / "deploy", tmp_path / "deploy")
    shutil.copy(tmp_path / ".env.example", tmp_path / ".env")
    subprocess.run(["sh", "deploy/make-secrets"], cwd=tmp_path, check=True, capture_output=True)
    return tmp_path


def config(where: Path, *options: str) -> dict:
    done = subprocess.run(
        [COMPOSE, "-f", "docker-compose.yml", *options, "config"],
        cwd=where,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return yaml.safe_load(done.stdout)


def test_the_app_waits_for_a_healthy_postgresql_with_its_data_on_a_volume(deployment):
    compose = config(deployment)
    assert set(compose["services"]) == {"db", "app", "proxy"}
    assert compose["services"]["proxy"]["profiles"] == ["tls"]  # only with --profile tls
    db, app = compose["services"]["db"], compose["services"]["app"]
    assert "pg_isready" in " ".join(db["healthcheck"]["test"])
    assert any(v["target"] == "/var/lib/postgresql/data" for v in _volumes(db))
    assert app["depends_on"] == {"db": {"condition": "service_healthy"}}
    assert app["healthcheck"]["test"][1:3] == ["attune", "healthcheck"]
    assert "command" not in app  # the image's own CMD: attune start (tests/operations/test_startup)
    env = app["environment"]
    assert env["ATTUNE_MODE"] == "production" and env["ATTUNE_TLS"] == "proxy"
    assert env["ATTUNE_DATABASE_URL_FILE"] == "/run/secrets/database_url"
    assert env["ATTUNE_WORKERS"] == "2"  # several workers on PostgreSQL, as docs/deploy.md
    # Every setting in .env.example reaches the app.
    documented = [
        line.split("=", 1)[0]
        for line in (deployment / ".env.example").read_text().splitlines()
        if line.startswith("ATTUNE_")
    ]
    assert set(documented) <= set(env)
    # Plain HTTP only on the host's loopback: tablets come through the proxy.
    assert [p.split(":")[0] for p in _ports(app)] == ["127.0.0.1"]
    secret = (deployment / "secrets" / "database_url").read_text()
    password = (deployment / "secrets" / "postgres_password").read_text().strip()
    assert f"attune:{password}@db:5432/attune" in secret and len(password) >= 24


def test_the_tls_profile_puts_caddy_in_front_of_the_healthy_app(deployment):
    compose = config(deployment, "--profile", "tls")
    proxy = compose["services"]["proxy"]
    assert proxy["depends_on"] == {"app": {"condition": "service_healthy"}}
    assert {p.split(":")[-1] for p in _ports(proxy)} == {"80", "443"}
    caddyfile = (deployment / "deploy" / "Caddyfile").read_text()
    assert "reverse_proxy app:8000" in caddyfile
    assert any(v["target"] == "/etc/caddy/Caddyfile" for v in _volumes(proxy))


def _volumes(service: dict) -> list[dict]:
    return [
        v if isinstance(v, dict) else {"target": v.split(":")[1]}
        for v in service.get("volumes", [])
    ]


def _ports(service: dict) -> list[str]:
    """HOST_IP:PUBLISHED:TARGET (or PUBLISHED:TARGET), whichever form docker-compose prints."""
    ports = []
    for p in service.get("ports", []):
        if isinstance(p, dict):
            host = f"{p['host_ip']}:" if p.get("host_ip") else ""
            p = f"{host}{p['published']}:{p['target']}"
        ports.append(str(p).split("/")[0])
    return ports
