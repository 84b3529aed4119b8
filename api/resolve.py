"""Every reference a request makes (a mesh, a hand, a task), resolved here and only here.

A reference is checked twice: its syntax by the request models (:data:`MESH_REFERENCE`,
:data:`HAND_REFERENCE`, :data:`TASK_REFERENCE`, used by :mod:`api.models.inline` and
:mod:`api.models.plans`), and what it names by one function per kind of reference and per
consumer:

- for a plan, an evaluation or a drawing (``POST /v1/plans``, ``POST /v1/evaluations``, the
  plan's pictures), the planner's objects: :func:`resolve_mesh`, :func:`resolve_hand`,
  :func:`resolve_task`;
- for a job item (``POST /v1/jobs``), what a worker process reads, checked up front:
  :func:`job_mesh` and :func:`job_hand` (the server file of an upload, None for a name the
  worker resolves itself) and :func:`job_task`.

Names go through the planner's one resolver (:func:`planner.hands.description.load_hand`,
:func:`planner.geometry.mesh.load_mesh`, the task library). Lookups only: nothing here
downloads, and no reference is ever a server path.
"""

from __future__ import annotations

import json
import os
import re
import uuid
from pathlib import Path
from typing import Any

from api.settings import Settings
from api.store import Store
from planner.batch import ManifestError
from planner.errors import InputError
from planner.geometry.mesh import MeshError, ObjectMesh, load_mesh, mesh_from_bytes
from planner.geometry.samples import SAMPLES
from planner.geometry.ycb import YCB_IDS
from planner.hands.catalogue import (
    BUILTIN_HANDS,
    VENDOR_CATALOGUE,
    closest_name,
    hand_names,
    vendor_hand,
)
from planner.hands.description import HandError, hand_from_dict, load_hand
from planner.hands.description_writer import hand_to_dict
from planner.hands.model import Hand
from planner.options import option_specs
from planner.serialize import jsonable
from planner.tasks import Task, TaskError, get_task, task_from_dict, task_library

__all__ = [
    "HAND_REFERENCE",
    "MAX_DESCRIPTION_NODES",
    "MESH_REFERENCE",
    "TASK_REFERENCE",
    "UPLOAD_ID",
    "description_hand",
    "in_options",
    "is_upload_id",
    "job_error",
    "job_hand",
    "job_mesh",
    "job_task",
    "resolve_hand",
    "resolve_mesh",
    "resolve_task",
    "unknown_hand",
]

UPLOAD_ID = r"[0-9a-f]{64}"
"""An uploaded mesh's or hand's id: a SHA-256, in hex."""
MESH_REFERENCE = rf"^({UPLOAD_ID}|sample:[a-z0-9_]{{1,64}}|ycb:[0-9a-z_]{{1,64}})$"
"""An uploaded mesh id (sha256 hex), ``sample:<name>`` or ``ycb:<id>``; never a path."""
HAND_REFERENCE = r"^[A-Za-z0-9_.-]{1,100}$"
"""A built-in or vendor hand's name or an uploaded hand's id; never a path."""
TASK_REFERENCE = r"^[a-z0-9_]{1,100}$"
"""A library or stored task's id."""
MAX_DESCRIPTION_NODES = 200_000
"""Values (mappings, lists, scalars) in a description, counted with YAML aliases expanded."""


def is_upload_id(reference: str) -> bool:
    """Whether ``reference`` has the form of an upload's id (:data:`UPLOAD_ID`)."""
    return re.fullmatch(UPLOAD_ID, reference) is not None


def unknown_hand(reference: str) -> str:
    """Why ``reference`` names no hand: the known names (the closest first, when one is
    close) and where the uploaded ones are listed."""
    hint = closest_name(reference)
    did_you_mean = f" (did you mean {hint!r}?)" if hint else ""
    return (
        f"unknown hand {reference!r}{did_you_mean}; built-in: {', '.join(BUILTIN_HANDS)}; "
        f"vendor: {', '.join(VENDOR_CATALOGUE)}; GET /v1/hands lists the uploaded ones"
    )


def _stored_mesh(store: Store, reference: str) -> tuple[dict[str, Any], bytes] | None:
    """An uploaded mesh's record and content, or None when the store has not both."""
    record = store.get_mesh(reference)
    content = None if record is None else store.get_mesh_content(reference)
    return None if record is None or content is None else (record, content)


def _unknown_mesh(reference: str) -> str:
    return f"mesh: unknown mesh id {reference!r}; upload it with POST /v1/meshes"


# --------------------------------------------------------------------------------------------
# plans, evaluations and drawings: references -> planner objects
# --------------------------------------------------------------------------------------------


def resolve_mesh(store: Store, settings: Settings, reference: str) -> ObjectMesh:
    """The object of an uploaded mesh id, ``sample:<name>`` or ``ycb:<id>``."""
    if reference.startswith(("sample:", "ycb:")):
        try:
            return load_mesh(reference, max_faces=settings.max_faces)
        except MeshError as exc:
            raise MeshError(f"mesh: {exc}") from None
    stored = _stored_mesh(store, reference)
    if stored is None:
        raise MeshError(_unknown_mesh(reference))
    record, content = stored
    return mesh_from_bytes(
        content, record["format"], reference, scale=record["scale"], max_faces=settings.max_faces
    )


def resolve_hand(store: Store, reference: str | dict[str, Any], label: str = "hand") -> Hand:
    """A built-in or vendor hand by name (:func:`planner.hands.description.load_hand`: a vendor
    hand only once fetched, never downloading), an uploaded hand by id, or an inline
    description (never one that imports a file); errors start with ``label``, the request
    field."""
    if isinstance(reference, dict):
        return description_hand(reference, label)[0]
    if reference in hand_names():
        try:
            return load_hand(reference)
        except HandError as exc:
            raise HandError(f"{label}: {exc}") from None
    description = store.get_hand_description(reference)
    if description is None:
        raise HandError(f"{label}: {unknown_hand(reference)}")
    return hand_from_dict(description, f"hand {reference}")


OPTION_NAMES = frozenset(spec.name for spec in option_specs())


def in_options(error: InputError) -> InputError:
    """The planner's error about an option it checks against the hand (``fingers: ...``:
    unknown finger names, too few fingers) named as the request's field, ``options.fingers:
    ...``, as the service's other option errors are; any other error as it is."""
    field = str(error).split(":", 1)[0]
    if type(error) is InputError and field in OPTION_NAMES:
        return InputError(f"options.{error}")
    return error


def _count_nodes(value: Any, limit: int) -> int:
    """How many values ``value`` holds with shared (aliased) parts counted each time, stopping
    just past ``limit``."""
    count, stack = 0, [value]
    while stack:
        item = stack.pop()
        count += 1
        if count > limit:
            break
        if isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return count


def description_hand(data: Any, label: str) -> tuple[Hand, dict[str, Any]]:
    """The hand of an uploaded or inline description, and its full description as JSON data."""
    if _count_nodes(data, MAX_DESCRIPTION_NODES) > MAX_DESCRIPTION_NODES:
        raise HandError(
            f"{label}: more than {MAX_DESCRIPTION_NODES} values (YAML aliases expanded); "
            "a hand description is far smaller"
        )
    if isinstance(data, dict) and "source" in data:
        raise HandError(
            f"{label}: source: a description that imports a URDF or MJCF file cannot be "
            "uploaded alone (its files are not on the server); upload the model files as an "
            "archive with POST /v1/hands/archives"
        )
    hand = hand_from_dict(data, label)
    try:  # ``extra`` is free-form: YAML dates become strings
        description = json.loads(json.dumps(jsonable(hand_to_dict(hand)), default=str))
    except (TypeError, ValueError) as exc:
        raise HandError(f"{label}: extra: must hold JSON data only ({exc})") from None
    return hand, description


def resolve_task(store: Store, reference: str | dict[str, Any] | None) -> Task | None:
    """A library task, a stored custom task, an inline task entry, or None."""
    if reference is None:
        return None
    if isinstance(reference, dict):
        return task_from_dict(reference, source="task")
    library = task_library()
    if reference in library:
        return library[reference]
    entry = store.get_task(reference)
    if entry is None:
        raise TaskError(f"task: unknown task id {reference!r}; GET /v1/tasks lists them")
    return task_from_dict(entry, source="store")


# --------------------------------------------------------------------------------------------
# job items: references -> what a worker process reads
# --------------------------------------------------------------------------------------------


def job_error(where: str, message: str) -> ManifestError:
    """The error of a job item: ``<where>: <message>`` (422)."""
    return ManifestError(f"{where}: {message}")


def _write_once(path: Path, content: bytes) -> None:
    """Write a file under the storage directory once (atomically: no reader sees half)."""
    if path.is_file():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{uuid.uuid4().hex}")
    partial.write_bytes(content)
    os.replace(partial, path)


def job_mesh(store: Store, reference: str, where: str) -> Path | None:
    """The server file of an uploaded mesh a job item names; None for ``sample:``/``ycb:``
    references (checked here, loaded by the worker). Errors start with ``where``."""
    if reference.startswith("sample:"):
        name = reference[len("sample:") :]
        if name not in SAMPLES:
            raise job_error(
                where, f"mesh: unknown sample {name!r}; available: {', '.join(sorted(SAMPLES))}"
            )
        return None
    if reference.startswith("ycb:"):
        if reference[len("ycb:") :] not in YCB_IDS:
            raise job_error(
                where, f"mesh: unknown YCB id {reference!r} (GET /v1/meshes lists them)"
            )
        return None
    if not is_upload_id(reference):
        raise job_error(
            where,
            f"mesh: expected an uploaded mesh id (64 hex digits, from POST /v1/meshes), "
            f"sample:<name> or ycb:<id>; file paths are not accepted, got {reference!r}",
        )
    stored = _stored_mesh(store, reference)
    if stored is None:
        raise job_error(where, _unknown_mesh(reference))
    record, content = stored
    if record["scale"] != 1.0:
        # a batch item names a file and carries no scale
        raise job_error(
            where,
            f"mesh: {reference!r} was uploaded with scale {record['scale']:g}; a job takes "
            "meshes uploaded with scale 1 (upload the file scaled to metres)",
        )
    path = store.directory / "meshes" / f"{reference}.{record['format']}"
    _write_once(path, content)
    return path


def job_hand(store: Store, reference: str, where: str) -> Path | None:
    """The description file of an uploaded hand a job item names; None for a built-in or
    fetched vendor hand (the worker resolves the name itself). Errors start with ``where``."""
    if reference in BUILTIN_HANDS:
        return None
    if reference in VENDOR_CATALOGUE:
        try:
            vendor_hand(reference)  # fetched, and importable: refused now, not per item
        except HandError as exc:
            raise job_error(where, f"hand: {exc}") from None
        return None
    description = store.get_hand_description(reference) if is_upload_id(reference) else None
    if description is None:
        raise job_error(where, f"hand: {unknown_hand(reference)} (file paths are not accepted)")
    path = store.directory / "job-hands" / f"{reference}.json"
    _write_once(path, json.dumps(description, allow_nan=False).encode())
    return path


def job_task(store: Store, task: str | None, where: str) -> None:
    """Check the library task a job item names (None: unit balls). Errors start with
    ``where``."""
    if task is None:
        return
    try:
        get_task(task)
    except TaskError:
        custom = " (custom tasks from POST /v1/tasks cannot be used in jobs yet)"
        hint = custom if store.get_task(task) is not None else "; GET /v1/tasks lists them"
        raise job_error(where, f"task: unknown library task id {task!r}{hint}") from None
