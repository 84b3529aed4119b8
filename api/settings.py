"""Service settings: one BaseSettings, environment variables prefixed ``GRASP_PLANNER_``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request
from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "SettingsDep", "get_settings"]


class Settings(BaseSettings):
    """Every limit and location of the service, e.g. ``GRASP_PLANNER_STORAGE_DIR=/data``."""

    model_config = SettingsConfigDict(env_prefix="GRASP_PLANNER_", extra="ignore")

    storage_dir: Path = Field(
        Path("grasp-planner-data"), description="directory of the SQLite store (created)"
    )
    max_upload_bytes: int = Field(50_000_000, gt=0, description="largest request body, bytes")
    max_faces: int = Field(500_000, gt=0, description="largest mesh accepted, triangles")
    max_contacts: int = Field(64, gt=0, description="most contacts in one evaluation")
    max_hand_file_bytes: int = Field(
        1_000_000, gt=0, description="largest uploaded hand description file, bytes"
    )
    max_archive_members: int = Field(
        2_000, gt=0, description="most entries (files and folders) in a hand model archive"
    )
    max_archive_bytes: int = Field(
        250_000_000, gt=0, description="largest total uncompressed size of a hand archive, bytes"
    )
    max_plan_seconds: float = Field(
        30.0, gt=0, description="largest time budget of one plan (POST /v1/plans), seconds"
    )
    max_plan_candidates: int = Field(
        4096, gt=0, description="most contact sets one plan may sample (options.candidates)"
    )
    workers: int = Field(
        max(1, min(4, os.cpu_count() or 1)), gt=0, description="threads for CPU-bound work"
    )
    queue_limit: int = Field(16, ge=0, description="jobs waiting beyond the busy workers")
    plan_workers: int = Field(
        1,
        gt=0,
        description="threads of the plan pool: plans (POST /v1/plans) and their render.png "
        "and scene.glb, apart from the pool of evaluations, uploads and imports (WORKERS)",
    )
    plan_queue_limit: int = Field(
        8, ge=0, description="plans waiting beyond the busy plan workers (then 429)"
    )
    plan_retention_days: float | None = Field(
        None,
        gt=0,
        description="stored plans older than this are deleted (after each new plan and at "
        "startup), days; unset: kept forever",
    )
    max_plans: int | None = Field(
        None,
        gt=0,
        description="most stored plans; the oldest beyond it are deleted (after each new plan "
        "and at startup); unset: no limit",
    )
    retry_after: int = Field(1, gt=0, description="seconds, the Retry-After of a 429")
    pin_cpu: bool = Field(
        True,
        description="run each server process's event loop and default pool on a core of its "
        "own (Linux; api.affinity): threads handing requests across cores cost up to half "
        "the throughput on small VMs",
    )
    job_workers: int = Field(
        1,
        gt=0,
        description="processes that run the items of a job (POST /v1/jobs); the service's own "
        "pool needs a core too",
    )
    max_job_items: int = Field(10_000, gt=0, description="most items in one job (manifest)")
    api_key: SecretStr | None = Field(
        None, description="when set, every /v1 route needs the header X-API-Key"
    )


async def get_settings(request: Request) -> Settings:
    """The settings of the app serving the request (a FastAPI dependency)."""
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]
