"""The baseline of `attune bench ingest`: a bare FastAPI endpoint taking the same JSON body.

It validates the body as Attune does and answers one result per event, and does nothing
else: the difference from Attune is what Attune's own work costs.
"""

from __future__ import annotations

from fastapi import FastAPI

from app.sessions.schemas import ExerciseBatchIn, ExerciseResults


def bare_app() -> FastAPI:
    app = FastAPI(title="bare")
    totals: dict[int, int] = {}

    @app.get("/api/health")
    def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.post("/api/sessions/{session_id}/exercise-events", response_model=ExerciseResults)
    def post(session_id: int, body: ExerciseBatchIn) -> dict:
        totals[session_id] = totals.get(session_id, 0) + sum(e.count for e in body.events)
        results = [{"id": e.id, "status": "accepted"} for e in body.events]
        return {"results": results, "exercise_total": totals[session_id]}

    return app
