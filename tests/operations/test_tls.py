"""Serving over the clinic network: HTTPS from attune serve itself, and plain words over HTTP."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import ssl
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from playwright.sync_api import Browser, Page, Playwright, expect
from test_startup import free_port

from app.accounts.service import create_clinician
from app.cli import main
from app.db import make_engine, make_sessionmaker
from app.main import create_app

ATTUNE = str(Path(sys.executable).with_name("attune"))
PASSWORD = "a-long-nurse-passphrase"
TABLET_HOST = "attune.clinic.test"
SELF_SIGNED = [
    *("openssl", "req", "-x509", "-nodes", "-days", "1", "-subj", "/CN=attune.test"),
    *("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1"),
    *("-addext", f"subjectAltName=IP:127.0.0.1,DNS:{TABLET_HOST}"),
]


@pytest.fixture
def certificate(tmp_path) -> tuple[Path, Path]:
    """A self-signed certificate for 127.0.0.1, made for this test, and its key."""
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        [*SELF_SIGNED, "-keyout", str(key), "-out", str(cert)],
        check=True,
        capture_output=True,
    )
    return cert, key


def trusting(cert: Path) -> ssl.SSLContext:
    """A tablet that has installed this certificate (as the clinic's root)."""
    return ssl.create_default_context(cafile=str(cert))


@pytest.fixture
def environment(tmp_path, database_url) -> dict[str, str]:
    """The server's environment: the default Secure-only cookie, a nurse's account."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("ATTUNE_")}
    env.update(ATTUNE_DATA_DIR=str(tmp_path / "data"), ATTUNE_DATABASE_URL=database_url)
    # Made here, not by `attune user create`: a command's start imports the whole app (seconds).
    engine = make_engine(database_url)
    with make_sessionmaker(engine)() as db, db.begin():
        create_clinician(db, username="nurse", password=PASSWORD, role="clinician")
    engine.dispose()
    return env


@contextlib.contextmanager
def serving(env: dict[str, str], tmp_path: Path, *options: str) -> Iterator[int]:
    """``attune serve`` with these options on a free port, until the block ends."""
    port = free_port()
    log = tmp_path / f"server-{port}.log"
    server = subprocess.Popen(
        [ATTUNE, "serve", "--port", str(port), *options],
        env=env,
        cwd=tmp_path,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 60
        while True:  # uvicorn listens once the app is ready
            assert server.poll() is None, log.read_text()
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, log.read_text()
                time.sleep(0.3)
        yield port
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=30)


def test_a_nurse_signs_in_over_https_served_by_attune_itself(environment, certificate, tmp_path):
    cert, key = certificate
    with serving(environment, tmp_path, "--certfile", str(cert), "--keyfile", str(key)) as port:
        with httpx.Client(base_url=f"https://127.0.0.1:{port}", verify=trusting(cert)) as tablet:
            signed_in = tablet.post(
                "/api/auth/token", data={"username": "nurse", "password": PASSWORD}
            )
            assert signed_in.status_code == 200, signed_in.text
            assert signed_in.json()["connection_warning"] is None
            assert "secure" in signed_in.headers["set-cookie"].lower()
            # The cookie was kept: the next request knows who signed in.
            me = tablet.get("/api/auth/me")
            assert me.status_code == 200 and me.json()["username"] == "nurse"
        with pytest.raises(httpx.TransportError):
            httpx.get(f"http://127.0.0.1:{port}/api/health")  # no plain HTTP on that port


@pytest.fixture
def browser(playwright: Playwright) -> Iterator[Browser]:
    # The tablet opens the server by a clinic name, not localhost (which browsers trust).
    args = ["--headless", "--no-sandbox", f"--host-resolver-rules=MAP {TABLET_HOST} 127.0.0.1"]
    launched = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=args)
    yield launched
    launched.close()


def sign_in_on_the_page(page: Page, url: str) -> None:
    page.goto(url)
    page.get_by_label("Username").fill("nurse")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Sign in").click()


def test_a_tablet_over_https_signs_in_and_over_http_is_told_what_to_ask(
    environment, certificate, tmp_path, browser
):
    cert, key = certificate
    with serving(environment, tmp_path, "--certfile", str(cert), "--keyfile", str(key)) as port:
        context = browser.new_context(ignore_https_errors=True)  # as if it trusted the cert
        page = context.new_page()
        sign_in_on_the_page(page, f"https://{TABLET_HOST}:{port}/")
        expect(page.get_by_role("link", name="Sessions")).to_be_visible()
        context.close()
    with serving(environment, tmp_path) as port:
        page = browser.new_page()
        sign_in_on_the_page(page, f"http://{TABLET_HOST}:{port}/")
        expect(
            page.get_by_text("Ask your administrator for Attune's secure address")
        ).to_be_visible()
        expect(page.get_by_text("ATTUNE_COOKIE_SECURE")).to_have_count(0)
        page.close()


@pytest.mark.parametrize(
    ("options", "says"),
    [
        (["--certfile", "{cert}"], "--certfile and --keyfile go together"),
        (["--keyfile", "{key}"], "--certfile and --keyfile go together"),
        (
            ["--certfile", "{tmp}/missing.pem", "--keyfile", "{key}"],
            "cannot read the certificate file {tmp}/missing.pem: No such file or directory",
        ),
        (
            ["--certfile", "{cert}", "--keyfile", "{cert}"],
            "{cert} and {cert} are not a PEM certificate and its private key",
        ),
    ],
)
@pytest.mark.parametrize("command", ["serve", "start"])
def test_a_wrong_certificate_option_is_a_clear_error_before_anything_starts(
    command, options, says, certificate, tmp_path, monkeypatch, capsys
):
    cert, key = certificate
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATA_DIR", str(tmp_path / "data"))
    names = {"cert": cert, "key": key, "tmp": tmp_path}
    assert main([command, *(o.format(**names) for o in options)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("attune: error: ") and says.format(**names) in err
    assert not (tmp_path / "data" / "attune.db").exists()  # refused before touching anything


def sign_in(settings, base_url: str, **changes) -> httpx.Response:
    """A nurse's sign-in, the tablet having opened ``base_url``, the cookie Secure-only."""
    app = create_app(settings.model_copy(update={"cookie_secure": True, **changes}))
    with app.state.sessionmaker() as db, db.begin():
        create_clinician(db, username="nurse", password=PASSWORD, role="clinician")
    with TestClient(app, base_url=base_url) as tablet:
        return tablet.post("/api/auth/token", data={"username": "nurse", "password": PASSWORD})


def test_a_tablet_on_plain_http_is_told_what_to_ask_its_administrator(settings):
    answer = sign_in(settings, "http://192.168.1.20:8000")
    assert answer.status_code == 200
    warning = answer.json()["connection_warning"]
    assert "The password is right" in warning and "(http://192.168.1.20:8000)" in warning
    assert "Ask your administrator for Attune's secure address" in warning
    assert "https://" in warning and "ATTUNE_" not in warning  # no operator's words


def test_the_warning_names_the_secure_address_when_the_server_knows_it(settings):
    answer = sign_in(settings, "http://attune", public_url="https://attune.clinic.local")
    assert "Open https://attune.clinic.local instead" in answer.json()["connection_warning"]


@pytest.mark.parametrize("base_url", ["https://attune.clinic.local", "http://localhost:8000"])
def test_no_warning_where_the_browser_keeps_the_cookie(settings, base_url):
    assert sign_in(settings, base_url).json()["connection_warning"] is None
