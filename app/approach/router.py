"""The Approach API: run the paper's experiments in the background, list runs, serve figures."""

from __future__ import annotations

import threading
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Request, status
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field, model_validator

from app.api.deps import DbSession, UnitOfWorkRoute
from app.api.ids import id_in_path
from app.approach.auth import ApproachUser, visible
from app.approach.patient import settled_distance
from app.errors import Invalid, NotFound

router = APIRouter(prefix="/approach", tags=["approach"], route_class=UnitOfWorkRoute)


class RunCreate(BaseModel):
    """An experiment to run (sizes bounded: the clinic's server runs it)."""

    experiment: Literal["grid", "train"] = Field(description="grid: Sec. 5.1; train: Sec. 5.2")
    scenario: Literal["S1", "S2", "S3"] | None = Field(None, description="grid: the issuer")
    env: Literal["uncomfortable", "disagreement"] | None = Field(None, description="train")
    agents: int = Field(10, ge=1, le=100, description="agents trained at once")
    steps: int = Field(10_000, ge=1, le=50_000, description="grid: steps per agent")
    episodes: int = Field(50, ge=1, le=2_000, description="train: episodes")
    episode_steps: int = Field(1000, ge=1, le=1000, description="train: steps per episode")
    seed: int = Field(7, ge=0, le=2**32 - 1, description="random seed")

    @model_validator(mode="after")
    def _kind(self) -> RunCreate:
        if self.experiment == "grid" and self.scenario is None:
            raise ValueError("a grid run needs a scenario (S1, S2 or S3)")
        if self.experiment == "train" and self.env is None:
            raise ValueError("a train run needs an env (uncomfortable or disagreement)")
        return self

    def spec(self) -> dict[str, Any]:
        if self.experiment == "grid":
            keys = ("experiment", "scenario", "agents", "steps", "seed")
        else:
            keys = ("experiment", "env", "agents", "episodes", "episode_steps", "seed")
        return {k: getattr(self, k) for k in keys}


class PatientPlanCreate(BaseModel):
    """Train the approach with the patient's own radii."""

    agents: int = Field(10, ge=1, le=100, description="agents trained at once")
    episodes: int = Field(50, ge=1, le=2_000, description="episodes")
    episode_steps: int = Field(1000, ge=1, le=1000, description="steps per episode")
    seed: int = Field(7, ge=0, le=2**32 - 1, description="random seed")


_made = threading.Lock()


def store(request: Request):
    """The app's one run store (made on first use, under a lock: one run at a time)."""
    # Imported here: the experiments' modules need not slow every server's start.
    from app.approach.runs import RunStore

    state = request.app.state
    with _made:
        if not hasattr(state, "approach_runs"):
            state.approach_runs = RunStore(state.settings.data_dir / "approach")
    return state.approach_runs


RunId = Annotated[int, Path(ge=1, description="the run's id")]
FigureName = Annotated[str, Path(description="a figure's file name, from the run's figures")]
PatientId = id_in_path("patient")


def visible_run(request: Request, run_id: int, clinician) -> dict[str, Any]:
    run = store(request).get(run_id)
    if not visible(run, clinician):
        raise NotFound(f"approach run {run_id} not found")
    return run


@router.get("/runs", summary="Every approach run, newest first")
def list_runs(request: Request, clinician: ApproachUser) -> list[dict[str, Any]]:
    return [run for run in store(request).list() if visible(run, clinician)]


@router.post(
    "/runs",
    status_code=status.HTTP_202_ACCEPTED,
    summary="Start an experiment in the background (409 while another runs)",
)
def create_run(body: RunCreate, request: Request, clinician: ApproachUser) -> dict[str, Any]:
    return store(request).start(body.spec(), clinician_id=clinician.id)


@router.get("/runs/{run_id}", summary="One run: status, progress, results, figure names")
def get_run(run_id: RunId, request: Request, clinician: ApproachUser) -> dict[str, Any]:
    return visible_run(request, run_id, clinician)


@router.get(
    "/runs/{run_id}/figures/{name}",
    summary="A figure of a finished run (PNG)",
    response_class=FileResponse,
)
def get_figure(run_id: RunId, name: FigureName, request: Request, clinician: ApproachUser):
    visible_run(request, run_id, clinician)
    return FileResponse(store(request).figure(run_id, name), media_type="image/png")


@router.get(
    "/patients/{patient_id}",
    summary="The interaction distance the patient's sessions settled on, as approach radii",
)
def patient_distance(patient_id: PatientId, clinician: ApproachUser, db: DbSession) -> dict:
    return settled_distance(db, clinician=clinician, patient_id=patient_id)


@router.post(
    "/patients/{patient_id}/runs",
    status_code=status.HTTP_202_ACCEPTED,
    summary="Plan the patient's approach: train with their radii in the background",
)
def create_patient_run(
    patient_id: PatientId,
    body: PatientPlanCreate,
    request: Request,
    clinician: ApproachUser,
    db: DbSession,
) -> dict[str, Any]:
    plan = settled_distance(db, clinician=clinician, patient_id=patient_id)
    if plan["session_id"] is None:
        raise Invalid(
            f"patient {plan['patient_code']} has no finished session with an interaction "
            "distance yet: the approach takes the distance their sessions settled on"
        )
    spec = {
        "experiment": "train",
        "env": "uncomfortable",
        "agents": body.agents,
        "episodes": body.episodes,
        "episode_steps": body.episode_steps,
        "seed": body.seed,
        "radii": plan["radii"],
    }
    return store(request).start(spec, clinician_id=clinician.id, patient=plan)
