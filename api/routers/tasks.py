"""Tasks: the library (``tasks_library``) and custom tasks stored in SQLite."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Path

from api.errors import Conflict, NotFound
from api.models.common import Problem
from api.models.resources import TaskInfo, TaskList
from api.store import StoreDep
from planner.tasks import Task, task_from_dict, task_library

router = APIRouter(prefix="/tasks", tags=["tasks"])

TASK_EXAMPLE = {
    "id": "gentle_lift",
    "title": "Gentle lift",
    "description": "Lift a light object slowly.",
    "dimension": 6,
    "frame": "mesh_at_com",
    "axes": "z up",
    "wrench": {"radii": [1, 1, 2, 0.05, 0.05, 0.05], "center": [0, 0, 0, 0, 0, 0]},
    "twist": {"radii": [0.1, 0.1, 0.1, 0.5, 0.5, 0.5]},
    "gamma": 0.5,
    "rationale": "small forces, mostly vertical",
}


def _info(task: Task, origin: str) -> TaskInfo:
    return TaskInfo(
        id=task.id, origin=origin, title=task.title, dimension=task.dimension, entry=task.to_dict()
    )


@router.get("", operation_id="list_tasks", summary="library and custom tasks")
def list_tasks(store: StoreDep) -> TaskList:
    library = [_info(t, "library") for t in task_library().values()]
    custom = [_info(task_from_dict(e, source="store"), "custom") for e in store.list_tasks()]
    return TaskList(tasks=library + custom)


@router.get(
    "/{task_id}",
    operation_id="get_task",
    summary="one task",
    responses={404: {"model": Problem}, 422: {"model": Problem}},
)
def get_task(
    task_id: Annotated[str, Path(pattern=r"^[a-z0-9_]{1,100}$")], store: StoreDep
) -> TaskInfo:
    library = task_library()
    if task_id in library:
        return _info(library[task_id], "library")
    entry = store.get_task(task_id)
    if entry is None:
        raise NotFound(f"unknown task id {task_id!r}; GET /v1/tasks lists them")
    return _info(task_from_dict(entry, source="store"), "custom")


@router.post(
    "",
    operation_id="create_task",
    summary="store a custom task",
    status_code=201,
    responses={409: {"model": Problem}, 422: {"model": Problem}},
)
def create_task(
    entry: Annotated[dict[str, Any], Body(examples=[TASK_EXAMPLE])], store: StoreDep
) -> TaskInfo:
    task = task_from_dict(entry, source="task")
    if task.id in task_library():
        raise Conflict(f"task id {task.id!r} is a library task; choose another id")
    if not store.put_task(task.id, task.to_dict()):
        raise Conflict(f"task id {task.id!r} exists")
    return _info(task, "custom")
