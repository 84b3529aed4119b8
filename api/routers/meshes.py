"""Meshes: upload (stored in SQLite by content hash) and read back; sample references."""

from __future__ import annotations

import hashlib
from pathlib import PurePosixPath
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, Path, UploadFile
from fastapi.responses import JSONResponse

from api.errors import NotFound, PayloadTooLarge
from api.models.common import Problem
from api.models.resources import MeshList, MeshRecord
from api.pool import PoolDep
from api.settings import SettingsDep
from api.store import Store, StoreDep
from planner.geometry.body import body_frame
from planner.geometry.mesh import FILE_TYPES, MeshError, load_mesh
from planner.geometry.summary import mesh_summary
from planner.serialize import jsonable

router = APIRouter(prefix="/meshes", tags=["meshes"])

MESH_ID = r"^([0-9a-f]{64}|sample:[a-z0-9_]{1,64})$"


def mesh_id(content: bytes, file_format: str, scale: float) -> str:
    """sha256 hex of the bytes, the format and the scale (each part length-delimited)."""
    digest = hashlib.sha256()
    for part in (content, file_format.encode(), repr(float(scale)).encode()):
        digest.update(len(part).to_bytes(8, "big"))
        digest.update(part)
    return digest.hexdigest()


def _summarise(source: str | bytes, file_format: str | None, scale: float, max_faces: int):
    obj = load_mesh(source, file_type=file_format, scale=scale, max_faces=max_faces)
    return jsonable(mesh_summary(obj, body_frame(obj)))


def store_mesh(
    store: Store,
    content: bytes,
    file_format: str,
    scale: float,
    filename: str | None,
    max_faces: int,
) -> tuple[dict[str, Any], bool]:
    """Parse (``load_mesh`` of the bytes, so ``mesh_from_bytes``), summarise and store a mesh
    file; ``(record, created)``, the stored record when the same content, format and scale
    are already there. CPU-bound: run it in the pool. Used by the uploads and by the inline
    meshes of ``POST /v1/plans``."""
    identifier = mesh_id(content, file_format, scale)
    existing = store.get_mesh(identifier)
    if existing is not None:
        return existing, False
    summary = _summarise(content, file_format, scale, max_faces)
    created = store.put_mesh(
        identifier,
        file_format=file_format,
        scale=scale,
        filename=filename,
        content=content,
        summary=summary,
    )
    record = store.get_mesh(identifier)
    assert record is not None  # stored above, or already there
    return record, created


def _format(declared: str | None, filename: str | None) -> str:
    if declared:
        return declared.strip().lower().removeprefix(".")
    suffix = PurePosixPath(filename or "").suffix.lower().removeprefix(".")
    if suffix in FILE_TYPES:
        return suffix
    raise MeshError(
        f"format: not given and not known from the file name {filename!r}; "
        f"give format=one of {', '.join(FILE_TYPES)}"
    )


@router.post(
    "",
    operation_id="upload_mesh",
    summary="upload a mesh file (STL, OBJ, PLY, OFF, GLB)",
    status_code=201,
    response_model=MeshRecord,
    responses={
        200: {"model": MeshRecord, "description": "already stored"},
        413: {"model": Problem},
        422: {"model": Problem},
        429: {"model": Problem},
    },
)
async def upload_mesh(
    file: Annotated[UploadFile, File(description="the mesh file")],
    pool: PoolDep,
    store: StoreDep,
    settings: SettingsDep,
    format: Annotated[str | None, Form(description=f"one of {', '.join(FILE_TYPES)}")] = None,
    scale: Annotated[float, Form(description="multiplies coordinates to metres")] = 1.0,
) -> Any:
    content = await file.read(settings.max_upload_bytes + 1)
    if len(content) > settings.max_upload_bytes:
        raise PayloadTooLarge(f"the file exceeds {settings.max_upload_bytes} bytes")
    file_format = _format(format, file.filename)
    identifier = mesh_id(content, file_format, scale)
    existing = store.get_mesh(identifier)
    if existing is None:
        existing, created = await pool.run(
            store_mesh, store, content, file_format, scale, file.filename, settings.max_faces
        )
        if created:
            return MeshRecord(**existing)
    return JSONResponse(MeshRecord(**existing).model_dump(), status_code=200)


@router.get(
    "",
    operation_id="list_meshes",
    summary="the sample meshes (sample:<name>); an upload is named by the id POST gave",
)
def list_meshes() -> MeshList:
    from planner.geometry.samples import SAMPLES

    samples = [
        {"id": f"sample:{name}", "description": s.description} for name, s in SAMPLES.items()
    ]
    return MeshList(samples=samples)


@router.get(
    "/{mesh_id}",
    operation_id="get_mesh",
    summary="a stored mesh's summary, or a sample's (sample:box)",
    responses={404: {"model": Problem}, 422: {"model": Problem}},
)
async def get_mesh(
    mesh_id: Annotated[str, Path(pattern=MESH_ID, description="sha256 hex or sample:<name>")],
    pool: PoolDep,
    store: StoreDep,
    settings: SettingsDep,
) -> MeshRecord:
    if mesh_id.startswith("sample:"):
        from planner.geometry.samples import SAMPLES

        if mesh_id.removeprefix("sample:") not in SAMPLES:
            raise NotFound(f"unknown sample {mesh_id!r}; samples: {', '.join(SAMPLES)}")
        summary = await pool.run(_summarise, mesh_id, None, 1.0, settings.max_faces)
        return MeshRecord(id=mesh_id, format="stl", scale=1.0, summary=summary)
    record = store.get_mesh(mesh_id)
    if record is None:
        raise NotFound(f"unknown mesh id {mesh_id!r}")
    return MeshRecord(**record)
