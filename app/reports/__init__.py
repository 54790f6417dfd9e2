"""Session and study reports: PDF, HTML, CSV, JSON and FHIR exports, and session import."""

from importlib import metadata


def attune_version() -> str:
    """The installed Attune's version, written into every export."""
    try:
        return metadata.version("attune")
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"
