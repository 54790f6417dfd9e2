"""Who files a session's report, where and when: what the readable reports print beside it."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from zoneinfo import ZoneInfo

UTC_ZONE = ZoneInfo("UTC")


@dataclass(frozen=True)
class Filing:
    """The export's moment, the clinic's time zone and name, and the session's clinician."""

    exported_at: datetime
    zone: ZoneInfo = UTC_ZONE
    clinician: str | None = None
    site: str | None = None  # the clinic's name (setting site_name); None: not set

    def local(self, at: datetime) -> datetime:
        """``at`` on the clinic's clock."""
        return at.astimezone(self.zone)

    @property
    def zone_name(self) -> str:
        return self.zone.key
