"""The dashboard's files over HTTP: plotly.js compressed and kept, the app's own revalidated."""

from __future__ import annotations

import gzip

import httpx
from harness import LiveServer


def test_plotly_is_served_gzipped_and_cached_for_good(server: LiveServer):
    with httpx.Client(base_url=server.url, timeout=30) as client:
        # The name the pages use sends the browser on to this version's address.
        named = client.get("/vendor/plotly.min.js", follow_redirects=False)
        assert named.status_code == 307
        versioned = named.headers["location"]
        assert versioned.startswith("/vendor/plotly-") and versioned.endswith(".min.js")
        with client.stream("GET", versioned, headers={"Accept-Encoding": "gzip"}) as response:
            compressed = b"".join(response.iter_raw())  # the bytes as they cross the network
            headers = response.headers
    assert headers["content-encoding"] == "gzip"
    assert (
        "immutable" in headers["cache-control"] and "max-age=31536000" in headers["cache-control"]
    )
    assert len(compressed) < 2_000_000  # 4.8 MB as it is
    assert gzip.decompress(compressed).startswith(b"/**")  # plotly's licence comment


def test_the_app_modules_are_compressed_and_revalidated(server: LiveServer):
    with httpx.Client(base_url=server.url, timeout=10) as client:
        module = client.get("/js/app.js", headers={"Accept-Encoding": "gzip"})
        assert module.status_code == 200
        assert module.headers["content-encoding"] == "gzip"
        assert module.headers["cache-control"] == "no-cache"
        again = client.get("/js/app.js", headers={"If-None-Match": module.headers["etag"]})
        assert again.status_code == 304
        page = client.get("/")
        assert page.headers["cache-control"] == "no-cache"
        assert "Attune" in page.text


def test_the_icon_a_browser_asks_for_unprompted_is_the_dashboards(server: LiveServer):
    with httpx.Client(base_url=server.url, timeout=10, follow_redirects=True) as client:
        icon = client.get("/favicon.ico")
    assert icon.status_code == 200
    assert icon.headers["content-type"].startswith("image/svg+xml")
