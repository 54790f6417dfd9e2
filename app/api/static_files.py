"""The dashboard's files: compressed; plotly.js cached for good, the app's own revalidated."""

from __future__ import annotations

import functools
import gzip
from pathlib import Path

import plotly
from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.middleware.gzip import GZipMiddleware

FRONTEND = Path(__file__).resolve().parents[2] / "frontend"
# plotly's Python package ships plotly.js: the dashboard needs no CDN and no build step.
PLOTLY_JS = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
# The bundle's address names its version, so a browser may keep it until plotly is upgraded.
PLOTLY_PATH = f"/vendor/plotly-{plotly.__version__}.min.js"
IMMUTABLE = "public, max-age=31536000, immutable"
# The app's own modules change with every deploy and have no version in their names: a browser
# asks each time and gets a 304 when nothing changed.
REVALIDATE = "no-cache"


@functools.cache
def _plotly_gzipped() -> bytes:
    """plotly.js (4.8 MB) gzipped once per process (1.4 MB), not again for every browser."""
    return gzip.compress(PLOTLY_JS.read_bytes(), compresslevel=9, mtime=0)


class RevalidatedFiles(StaticFiles):
    """StaticFiles whose answers say: revalidate before use (the ETag makes that a 304)."""

    def file_response(self, *args, **kwargs) -> Response:
        response = super().file_response(*args, **kwargs)
        response.headers["cache-control"] = REVALIDATE
        return response


def mount_frontend(app: FastAPI) -> None:
    """Serve the clinician's dashboard at / ; it uses only the public API."""

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js() -> RedirectResponse:
        # The unversioned name pages know, sent on to this version's cacheable address.
        return RedirectResponse(PLOTLY_PATH, status_code=307, headers={"cache-control": REVALIDATE})

    @app.get(PLOTLY_PATH, include_in_schema=False)
    def plotly_versioned(request: Request) -> Response:
        headers = {"cache-control": IMMUTABLE, "vary": "Accept-Encoding"}
        if "gzip" in request.headers.get("accept-encoding", ""):
            headers["content-encoding"] = "gzip"
            return Response(_plotly_gzipped(), media_type="text/javascript", headers=headers)
        return FileResponse(PLOTLY_JS, media_type="text/javascript", headers=headers)

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon() -> RedirectResponse:
        # Browsers ask for /favicon.ico on any page without an icon link (a report, a JSON
        # answer): without this every such page logs a 404 in the console and the server.
        return RedirectResponse(
            "/favicon.svg", status_code=307, headers={"cache-control": REVALIDATE}
        )

    if FRONTEND.is_dir():
        files = RevalidatedFiles(directory=FRONTEND, html=True)
        app.mount("/", GZipMiddleware(files, minimum_size=1024), name="frontend")
