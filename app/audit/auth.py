"""Who may read the audit log: admins only (the rule every audit route names)."""

from __future__ import annotations

from fastapi import Depends

from app.accounts.auth import admin_only

AuditReader = Depends(admin_only("read the audit log"))
