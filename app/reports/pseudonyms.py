"""Researchers' pseudonyms: a keyed HMAC of the patient's id, stable for the installation."""

from __future__ import annotations

import base64
import hashlib
import hmac
import os
import secrets
import threading
from pathlib import Path
from typing import Any

from app.settings import Settings

KEY_FILE = "pseudonym.key"
PREFIX = "R-"
# 10 base32 letters are 50 bits: two of a clinic's patients sharing one is out of reach
# (about 1 in 10^6 with 30 000 patients), and a pseudonym is short enough to read aloud.
LETTERS = 10


class Pseudonyms:
    """Each patient's pseudonym under one key: the same id always gives the same name."""

    def __init__(self, key: bytes) -> None:
        self._key = key

    def of(self, patient_id: int) -> str:
        digest = hmac.new(self._key, f"patient:{patient_id}".encode(), hashlib.sha256).digest()
        return PREFIX + base64.b32encode(digest).decode()[:LETTERS]


def _stored_key(path: Path) -> bytes:
    """The installation's key file, made once with a random key if there is none."""
    if not path.exists():
        # Written aside, then linked into place: of two workers starting at once, one link
        # wins and both read its key; no one ever reads a half-written file.
        aside = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
        fd = os.open(aside, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)  # never world-readable
        with os.fdopen(fd, "w") as out:
            out.write(secrets.token_hex(32) + "\n")
        try:
            os.link(aside, path)
        except FileExistsError:
            pass
        finally:
            aside.unlink()
    return bytes.fromhex(path.read_text().strip())


def key_of(settings: Settings) -> bytes:
    if settings.pseudonym_key:
        return settings.pseudonym_key.encode()
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    return _stored_key(settings.data_dir / KEY_FILE)


_made = threading.Lock()


def for_app(state: Any) -> Pseudonyms:
    """The app's pseudonyms (``app.state``), its key read or made on first use."""
    with _made:
        if not hasattr(state, "pseudonyms"):
            state.pseudonyms = Pseudonyms(key_of(state.settings))
    return state.pseudonyms
