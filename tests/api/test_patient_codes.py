"""Patient codes are unique ignoring case, and the database enforces it under concurrency."""

from __future__ import annotations

import threading

from sqlalchemy import func, select

from app.accounts.models import Clinician
from app.errors import Conflict
from app.patients import service
from app.patients.models import Patient


def test_concurrent_registrations_of_one_code_in_any_case_make_one_patient(app, alice):
    variants = ["p-abc", "P-ABC", "P-abc", "p-ABC", "P-Abc", "p-aBc", "P-aBC", "p-AbC"] * 2
    barrier = threading.Barrier(len(variants))
    outcomes: list[str] = []

    def register(code: str) -> None:
        barrier.wait()
        try:
            with app.state.sessionmaker() as db, db.begin():
                clinician = db.scalar(select(Clinician).where(Clinician.username == "alice"))
                service.create_patient(db, clinician=clinician, code=code)
            outcomes.append("created")
        except Conflict:
            outcomes.append("conflict")

    threads = [threading.Thread(target=register, args=(code,)) for code in variants]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    with app.state.sessionmaker() as db:
        stored = db.scalar(select(func.count()).where(func.lower(Patient.code) == "p-abc"))
    assert stored == 1
    assert sorted(outcomes) == ["conflict"] * 15 + ["created"]
