"""Jobs: a ``planner.batch`` manifest, as ``POST /v1/jobs`` takes it, and the job's records and
progress (the options of its items are :class:`api.models.options.JobOptionsModel`)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic.config import JsonDict

__all__ = ["JobCreated", "JobList", "JobManifest", "JobRecord"]


JOB_EXAMPLE: JsonDict = {
    "defaults": {"options": {"candidates": 128, "refine": 0}},
    "product": {
        "mesh": ["sample:box", "sample:mug"],
        "hand": ["three-finger"],
        "task": ["lift_and_place", "pour"],
    },
}


class JobManifest(BaseModel):
    """A ``planner.batch`` manifest (``grasp-planner batch``): ``defaults`` merged into every
    item, explicit ``items`` and/or a ``product`` of lists. An item has ``mesh`` (an uploaded
    mesh id, ``sample:<name>`` or ``ycb:<id>``; never a path), ``hand`` (a built-in or fetched
    vendor hand's name or an uploaded hand id; default three-finger), ``task`` (a library task
    id or null), ``seed`` (default: derived from the item) and ``options`` (those of a plan,
    and ``pool_size``)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [JOB_EXAMPLE]})

    defaults: dict[str, Any] | None = Field(None, description="fields merged into every item")
    items: list[dict[str, Any]] | None = Field(None, description="explicit items")
    product: dict[str, list[Any]] | None = Field(
        None, description="lists of mesh, hand, task and seed whose product is added as items"
    )


JobState = Literal["queued", "running", "done", "cancelled", "failed"]


class JobCreated(BaseModel):
    id: str = Field(description="uuid4 hex")
    state: JobState
    total: int = Field(description="items in the job")


class JobRecord(BaseModel):
    """A job and its progress. ``done`` counts the recorded items (``failed`` of them with
    ``ok`` false, ``found`` with a grasp); a cancelled job has ``finished`` null until the
    items that were running when it was cancelled are recorded."""

    id: str = Field(description="uuid4 hex, given when the job was created")
    state: JobState = Field(
        description="queued -> running -> done | cancelled; failed only when the runner itself "
        "failed (an item that fails is a result with ok false)"
    )
    total: int
    done: int = Field(description="items recorded")
    failed: int = Field(description="items recorded with ok false")
    found: int = Field(description="items whose plan found a grasp")
    progress: float = Field(description="done / total")
    rate: float | None = Field(
        None, description="items per second since the runner (re)started the job"
    )
    eta_seconds: float | None = Field(None, description="seconds left at that rate")
    created: float = Field(description="Unix time")
    started: float | None = Field(None, description="Unix time the runner first took the job")
    finished: float | None = Field(None, description="Unix time the job ended")
    error: str | None = Field(None, description="why the runner failed (state failed)")


class JobList(BaseModel):
    jobs: list[JobRecord] = Field(description="in the order they were created (and are run)")
