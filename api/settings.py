"""Service settings: one BaseSettings, environment variables prefixed ``GRASP_PLANNER_``.

A ``GRASP_PLANNER_*`` variable that is neither a setting nor one of :data:`OTHER_VARIABLES`
(read elsewhere) is most likely misspelt: pydantic ignores it, so :func:`setting_warnings`
names it, with the closest known name, for ``grasp-planner serve`` to print at start-up.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request
from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = [
    "OTHER_VARIABLES",
    "PREFIX",
    "Settings",
    "SettingsDep",
    "default_storage_dir",
    "get_settings",
    "setting_warnings",
    "store_line",
]

PREFIX = "GRASP_PLANNER_"

OTHER_VARIABLES: dict[str, str] = {
    "GRASP_PLANNER_CACHE": "the cache of downloaded meshes and hands (planner.geometry.ycb)",
    "GRASP_PLANNER_NO_DISK_CACHE": "no on-disk cache of sampled surfaces (planner.search)",
}
"""The ``GRASP_PLANNER_*`` variables that are not settings but are read elsewhere (by the
planner, which never imports this module), with what they do: the one list of them, so that
they are never taken for misspelt settings. A new such variable belongs here."""


def default_storage_dir(environ: Mapping[str, str] | None = None) -> Path:
    """The store's default folder, after the XDG base directory specification:
    ``$XDG_DATA_HOME/grasp-planner`` when ``XDG_DATA_HOME`` is set and absolute (a relative
    one is to be ignored), else ``~/.local/share/grasp-planner``."""
    environ = os.environ if environ is None else environ
    data_home = environ.get("XDG_DATA_HOME", "")
    if data_home and Path(data_home).is_absolute():
        return Path(data_home) / "grasp-planner"
    return Path.home() / ".local" / "share" / "grasp-planner"


class Settings(BaseSettings):
    """Every limit and location of the service, e.g. ``GRASP_PLANNER_STORAGE_DIR=/data``."""

    model_config = SettingsConfigDict(env_prefix="GRASP_PLANNER_", extra="ignore")

    storage_dir: Path = Field(
        default_factory=default_storage_dir,
        description="directory of the SQLite store (created); default "
        "$XDG_DATA_HOME/grasp-planner, else ~/.local/share/grasp-planner",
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


def setting_warnings(environ: Mapping[str, str] | None = None) -> list[str]:
    """One warning per ``GRASP_PLANNER_*`` variable of ``environ`` (default: the process's)
    that nothing reads, with the closest known name when one is close enough. Names are
    compared without regard to case, as the settings are read."""
    environ = os.environ if environ is None else environ
    settings = {PREFIX + name.upper() for name in Settings.model_fields}
    known = sorted(settings | set(OTHER_VARIABLES))
    suffixes = {name.removeprefix(PREFIX): name for name in known}
    warnings = []
    for variable in sorted(environ):
        name = variable.upper()
        if not name.startswith(PREFIX) or name in settings or name in OTHER_VARIABLES:
            continue
        # the prefix is shared by every name: compare what follows it
        close = difflib.get_close_matches(name.removeprefix(PREFIX), suffixes, n=1)
        hint = f"; did you mean {suffixes[close[0]]}?" if close else ""
        warnings.append(f"{variable} is not a setting of grasp-planner and is ignored{hint}")
    return warnings


def store_line(settings: Settings) -> str:
    """The start-up line that says where the store is (an absolute path) and why there."""
    where = os.path.abspath(settings.storage_dir)
    if "storage_dir" in settings.model_fields_set:  # from the environment, or given
        return f"store: {where}"
    return f"store: {where} (the default; {PREFIX}STORAGE_DIR moves it)"


async def get_settings(request: Request) -> Settings:
    """The settings of the app serving the request (a FastAPI dependency)."""
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]
