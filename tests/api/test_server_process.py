"""A server process (uvicorn's factory) keeps its start-up out of the garbage collector's
full passes, which stop every thread for as long as they scan."""

from __future__ import annotations

import gc
import sys

from app.main import app_from_environment


def test_a_server_process_leaves_its_start_up_objects_out_of_full_collections(
    database_url, tmp_path, monkeypatch
):
    monkeypatch.setenv("ATTUNE_DATABASE_URL", database_url)
    monkeypatch.setenv("ATTUNE_DATA_DIR", str(tmp_path))
    monkeypatch.setattr(sys, "setswitchinterval", lambda seconds: None)  # this process's own
    gc.unfreeze()
    try:
        app = app_from_environment()
        # What a full pass still scans: only objects made since the app was built.
        assert len(gc.get_objects()) < gc.get_freeze_count() / 10
    finally:
        gc.unfreeze()
    app.state.engine.dispose()
