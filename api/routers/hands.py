"""Hands: the built-in ones, the vendor ones (by name, once fetched into the cache: the
service never downloads them) and uploaded ones, stored in SQLite and read back by id.

An upload is a hand description (``planner.hands.description``: a JSON body, or a YAML/JSON
file) or a URDF/MJCF model in a ``.zip``/``.tar.gz`` archive with the names the importer needs
(``planner.hands.urdf.hand_from_urdf``, ``planner.hands.mjcf.hand_from_mjcf``). The planner
parses and checks; this module reads the upload, extracts archives safely into
``<storage>/hands/<id>/`` (:mod:`api.archives`), stores the result and maps errors to HTTP.
An id is the sha256 hex of what was uploaded and the import parameters, so the same upload
again is answered 200 with the stored record.
"""

from __future__ import annotations

import hashlib
import json
import uuid
from dataclasses import replace
from functools import cache
from pathlib import Path, PurePosixPath
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, File, Form, UploadFile
from fastapi import Path as PathParam
from fastapi.responses import JSONResponse

from api.archives import extract_archive, member_path, remove_tree
from api.errors import InvalidArchive, NotFound, PayloadTooLarge, UnsupportedMediaType
from api.models.common import Problem
from api.models.resources import HandInfo, HandList, HandRecord, HandSummary
from api.pool import PoolDep
from api.resolve import description_hand, unknown_hand
from api.settings import Settings, SettingsDep
from api.store import Store, StoreDep
from planner.errors import PlannerError
from planner.hands.catalogue import VENDOR_CATALOGUE
from planner.hands.description import (
    HandError,
    builtin_hands,
    hand_entries,
    hand_from_dict,
    load_hand,
)
from planner.hands.description import _parse_text as parse_description_text
from planner.hands.description_writer import hand_summary, hand_to_dict
from planner.hands.importing import HandImportError
from planner.hands.mjcf import hand_from_mjcf
from planner.hands.model import Hand
from planner.hands.urdf import hand_from_urdf
from planner.serialize import jsonable

router = APIRouter(prefix="/hands", tags=["hands"])

DESCRIPTION_SUFFIXES = (".yaml", ".yml", ".json")
MODEL_SUFFIXES = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf"}

HAND_EXAMPLE = {
    "name": "pinch",
    "description": "Two one-joint planar fingers.",
    "planar": True,
    "fingers": [
        {
            "name": side,
            "joints": [
                {
                    "name": f"{side}_0",
                    "type": "revolute",
                    "axis": [0, 0, 1],
                    "origin": {"xyz": [x, 0, 0]},
                    "limits": {"lower": -1.5, "upper": 1.5},
                }
            ],
            "tip": {
                "origin": {"xyz": [0, 1, 0]},
                "shape": "sphere",
                "radius": 0.0,
                "patch_radius": 0.01,
            },
        }
        for side, x in (("left", -0.5), ("right", 0.5))
    ],
}


def hand_id(kind: str, content: bytes, parameters: dict[str, Any]) -> str:
    """sha256 hex of the kind, the content and the parameters (each part length-delimited)."""
    digest = hashlib.sha256()
    canonical = json.dumps(parameters, sort_keys=True, separators=(",", ":")).encode()
    for part in (kind.encode(), content, canonical):
        digest.update(len(part).to_bytes(8, "big"))
        digest.update(part)
    return digest.hexdigest()


@cache
def _builtin_summary(name: str) -> dict[str, Any]:
    return jsonable(hand_summary(load_hand(name)))


def _record(row: dict[str, Any]) -> HandRecord:
    return HandRecord(
        id=row["id"],
        format=row["format"],
        filename=row["filename"],
        size=row["size"],
        parameters=row["parameters"],
        summary=HandSummary(**row["summary"]),
    )


def _answer(store: Store, identifier: str, *, created: bool) -> Any:
    row = store.get_hand(identifier)
    assert row is not None  # the caller stored it, or found it stored
    record = _record(row)
    if created:
        return record
    return JSONResponse(record.model_dump(), status_code=200)


def _store_description(
    store: Store, data: Any, label: str, filename: str | None, size: int
) -> tuple[str, bool]:
    hand, description = description_hand(data, label)
    canonical = json.dumps(description, sort_keys=True, separators=(",", ":")).encode()
    identifier = hand_id("description", canonical, {})
    created = store.put_hand(
        identifier,
        file_format="description",
        filename=filename,
        size=size,
        parameters={},
        description=description,
        summary=jsonable(hand_summary(hand)),
    )
    return identifier, created


# --------------------------------------------------------------------------------------------
# routes
# --------------------------------------------------------------------------------------------


@router.get(
    "",
    operation_id="list_hands",
    summary="the built-in, the vendor and the uploaded hands",
    response_model_exclude_none=True,  # fingers, fetched, source, licence: where they apply
)
def list_hands(store: StoreDep) -> HandList:
    hands = [_named_info(entry) for entry in hand_entries()]
    for row in store.list_hands():
        summary = row["summary"]
        hands.append(
            HandInfo(
                id=row["id"],
                origin="uploaded",
                format=row["format"],
                name=summary["name"],
                dof=summary["dof"],
            )
        )
    return HandList(hands=hands)


def _named_info(entry: dict[str, Any]) -> HandInfo:
    """The list entry of a built-in or vendor hand (:func:`planner.hands.description.hand_entries`);
    only vendor hands carry fetched, source and licence."""
    vendor = entry["kind"] == "vendor"
    return HandInfo(
        id=entry["name"],
        origin=entry["kind"],
        format=entry["format"],
        name=entry["name"],
        dof=entry["dof"],
        fingers=entry["fingers"],
        **({k: entry[k] for k in ("fetched", "source", "licence")} if vendor else {}),
    )


@router.get(
    "/{hand_id}",
    operation_id="get_hand",
    summary="one hand's summary: a built-in or fetched vendor hand's name, or an uploaded "
    "hand's id",
    responses={404: {"model": Problem}},
)
def get_hand(hand_id: Annotated[str, PathParam(max_length=100)], store: StoreDep) -> HandSummary:
    # only known names reach load_hand: it would otherwise read a file path
    if hand_id in builtin_hands():
        return HandSummary(**_builtin_summary(hand_id))
    if hand_id in VENDOR_CATALOGUE:
        try:
            return HandSummary(**jsonable(hand_summary(load_hand(hand_id))))
        except HandError as exc:  # not fetched on this server
            raise NotFound(str(exc)) from None
    row = store.get_hand(hand_id)
    if row is None:
        raise NotFound(unknown_hand(hand_id))
    return HandSummary(**row["summary"])


UPLOAD_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"model": HandRecord, "description": "already stored"},
    413: {"model": Problem},
    415: {"model": Problem},
    422: {"model": Problem},
    429: {"model": Problem},
}


@router.post(
    "",
    operation_id="create_hand",
    summary="store a hand description (JSON)",
    status_code=201,
    response_model=HandRecord,
    responses={200: UPLOAD_RESPONSES[200], 422: UPLOAD_RESPONSES[422]},
)
def create_hand(
    description: Annotated[
        dict[str, Any],
        Body(examples=[HAND_EXAMPLE], description="planner.hands.description schema"),
    ],
    store: StoreDep,
) -> Any:
    size = len(json.dumps(description, default=str))
    identifier, created = _store_description(store, description, "body", None, size)
    return _answer(store, identifier, created=created)


@router.post(
    "/descriptions",
    operation_id="upload_hand_description",
    summary="upload a hand description file (.yaml, .yml or .json)",
    status_code=201,
    response_model=HandRecord,
    responses=UPLOAD_RESPONSES,
)
async def upload_hand_description(
    file: Annotated[UploadFile, File(description="the description, .yaml, .yml or .json")],
    store: StoreDep,
    settings: SettingsDep,
) -> Any:
    filename = file.filename or ""
    suffix = PurePosixPath(filename).suffix.lower()
    if suffix not in DESCRIPTION_SUFFIXES:
        raise UnsupportedMediaType(
            f"hand description file {filename!r}: the name must end in "
            f"{', '.join(DESCRIPTION_SUFFIXES)} (YAML or JSON); a URDF or MJCF model goes "
            "in an archive to POST /v1/hands/archives"
        )
    content = await file.read(settings.max_hand_file_bytes + 1)
    if len(content) > settings.max_hand_file_bytes:
        raise PayloadTooLarge(
            f"the hand description exceeds {settings.max_hand_file_bytes} bytes "
            "(GRASP_PLANNER_MAX_HAND_FILE_BYTES)"
        )
    label = PurePosixPath(filename).name
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise HandError(f"{label}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    data = parse_description_text(text, label, suffix)
    identifier, created = _store_description(store, data, label, label, len(content))
    return _answer(store, identifier, created=created)


def _split_names(values: list[str]) -> list[str]:
    return [name.strip() for value in values for name in value.split(",") if name.strip()]


def _model_format(declared: str | None, model: PurePosixPath) -> str:
    if declared:
        return declared
    fmt = MODEL_SUFFIXES.get(model.suffix.lower())
    if fmt is None:
        raise InvalidArchive(
            f"format: not given and not known from the model file name {str(model)!r}; give "
            "format=urdf or format=mjcf (known suffixes: .urdf, .xml, .mjcf)"
        )
    return fmt


def _public_message(exc: PlannerError, folder: Path) -> PlannerError:
    """The importer's error without the server's folder in it."""
    message = str(exc).replace(f"{folder}/", "").replace(str(folder), "<archive>")
    cls = type(exc) if type(exc) in (HandError, HandImportError) else HandImportError
    return cls(message)


def _import_archive(
    store: Store,
    settings: Settings,
    content: bytes,
    filename: str | None,
    identifier: str,
    parameters: dict[str, Any],
) -> None:
    """Extract, import, keep the files in ``hands/<id>`` and store the hand (in the pool)."""
    hands_dir = store.directory / "hands"
    staging = hands_dir / f".upload-{uuid.uuid4().hex}"
    staging.mkdir(parents=True)
    try:
        files = extract_archive(
            content,
            filename,
            staging,
            max_members=settings.max_archive_members,
            max_bytes=settings.max_archive_bytes,
        )
        model = parameters.get("description") or parameters["model"]
        if model not in files:
            models = [f for f in files if PurePosixPath(f).suffix.lower() in MODEL_SUFFIXES]
            listed = ", ".join(models[:20]) + (", ..." if len(models) > 20 else "")
            raise InvalidArchive(
                f"model: no file {model!r} in the archive; its model files (.urdf, .xml, "
                f".mjcf): {listed or 'none'}"
            )
        path = staging.joinpath(*PurePosixPath(model).parts)
        try:
            if "description" in parameters:
                hand, file_format = _described_hand(path, model, staging)
                if "name" in parameters:
                    hand = replace(hand, name=parameters["name"])
            else:
                importer = hand_from_urdf if parameters["format"] == "urdf" else hand_from_mjcf
                options = {
                    k: parameters[k]
                    for k in ("tip_radius", "patch_radius", "name")
                    if k in parameters
                }
                hand = importer(
                    path, palm=parameters["palm"], tips=parameters["tips"], root=staging, **options
                )
                file_format = parameters["format"]
        except PlannerError as exc:  # the importer's; anything else is a bug (500)
            raise _public_message(exc, staging) from None
        hand = replace(hand, source=model)
        description = json.loads(json.dumps(jsonable(hand_to_dict(hand)), default=str))
        final = hands_dir / identifier
        if not final.exists():
            try:
                staging.rename(final)
            except OSError:  # the same upload, finished meanwhile
                if not final.exists():
                    raise
        store.put_hand(
            identifier,
            file_format=file_format,
            filename=filename,
            size=len(content),
            parameters=parameters,
            description=description,
            summary=jsonable(hand_summary(hand)),
        )
    finally:
        remove_tree(staging)


def _described_hand(path: Path, member: str, staging: Path) -> tuple[Hand, str]:
    """The hand of a description inside an archive (what ``grasp-planner hands import``
    writes, its ``source.file`` relative to it), and its model's format. Its files must lie
    in the archive: ``source.file`` and ``source.root`` relative and inside, mesh and
    ``package://`` references confined to the archive (``root`` defaults to its top)."""
    data = parse_description_text(
        path.read_text(encoding="utf-8", errors="replace"), member, PurePosixPath(member).suffix
    )
    if not isinstance(data, dict) or not isinstance(data.get("source"), dict):
        return description_hand(data, member)[0], "description"
    source = dict(data["source"])
    for key in ("file", "root"):
        if key in source:
            value = source[key]
            if not isinstance(value, str) or not value or "\x00" in value or "\\" in value:
                raise HandError(f"{member}: source.{key}: expected a relative path, got {value!r}")
            resolved = path.parent.joinpath(value).resolve()
            if PurePosixPath(value).is_absolute() or not resolved.is_relative_to(staging.resolve()):
                raise InvalidArchive(
                    f"{member}: source.{key} {value!r}: must be a path relative to the "
                    "description that stays inside the archive"
                )
            source[key] = str(staging / resolved.relative_to(staging.resolve()))
    source.setdefault("root", str(staging))
    hand = hand_from_dict({**data, "source": source}, member, base_dir=path.parent)
    return hand, str(source.get("format", "description"))


def _description_parameters(model_path: PurePosixPath, given: dict[str, Any]) -> dict[str, Any]:
    """The import parameters of a hand description inside the archive; the fields its source
    block gives (``given``) must be left out."""
    for key, value in given.items():
        if value is not None:
            raise InvalidArchive(
                f"{key}: the description {str(model_path)!r} gives it (its source block); "
                "leave the field out, or give the model file as model"
            )
    return {"description": str(model_path)}


def _model_parameters(
    model_path: PurePosixPath,
    palm: str | None,
    tips: list[str] | None,
    declared: str | None,
    tip_radius: float | None,
    patch_radius: float | None,
) -> dict[str, Any]:
    """The import parameters of a URDF or MJCF model file: its format (``declared``, else from
    its suffix), path, palm and tips (both required), and the radii given."""
    for key, value in (("palm", palm), ("tips", tips)):
        if not value:
            raise InvalidArchive(
                f"{key}: required with a model file ({str(model_path)!r}); or give a hand "
                "description inside the archive as model"
            )
    assert tips is not None  # required: checked above
    parameters: dict[str, Any] = {
        "format": _model_format(declared, model_path),
        "model": str(model_path),
        "palm": palm,
        "tips": _split_names(tips),
    }
    for key, radius in (("tip_radius", tip_radius), ("patch_radius", patch_radius)):
        if radius is not None:
            parameters[key] = radius
    return parameters


def _archive_parameters(
    model_path: PurePosixPath,
    palm: str | None,
    tips: list[str] | None,
    declared: str | None,
    tip_radius: float | None,
    patch_radius: float | None,
    name: str | None,
) -> dict[str, Any]:
    """The import parameters of an archive upload (what its id hashes): a description's path
    when ``model_path`` is a hand description, else the model file's
    (:func:`_model_parameters`), and the hand's name when given."""
    if model_path.suffix.lower() in DESCRIPTION_SUFFIXES:
        given = {"palm": palm, "tips": tips, "format": declared, "tip_radius": tip_radius}
        given |= {"patch_radius": patch_radius}
        parameters = _description_parameters(model_path, given)
    else:
        parameters = _model_parameters(model_path, palm, tips, declared, tip_radius, patch_radius)
    if name:
        parameters["name"] = name
    return parameters


@router.post(
    "/archives",
    operation_id="upload_hand_archive",
    summary="upload a URDF or MJCF hand model in a .zip or .tar.gz archive",
    status_code=201,
    response_model=HandRecord,
    responses=UPLOAD_RESPONSES,
)
async def upload_hand_archive(
    archive: Annotated[
        UploadFile, File(description="a .zip or .tar.gz of the model file and its meshes")
    ],
    model: Annotated[
        str,
        Form(
            description="the URDF or MJCF file's path inside the archive; or a hand "
            "description's (.yaml, .yml, .json: what `grasp-planner hands import` writes, its "
            "source.file relative to it), which then gives palm, tips and the rest",
            max_length=1000,
        ),
    ],
    pool: PoolDep,
    store: StoreDep,
    settings: SettingsDep,
    palm: Annotated[
        str | None,
        Form(description="the palm link (URDF) or body (MJCF); required with a model file"),
    ] = None,
    tips: Annotated[
        list[str] | None,
        Form(
            description="fingertip links (URDF) or bodies/sites (MJCF): repeated or a,b,c; "
            "required with a model file"
        ),
    ] = None,
    format: Annotated[
        Literal["urdf", "mjcf"] | None,
        Form(description="default: from the model file's suffix (.urdf; .xml, .mjcf)"),
    ] = None,
    tip_radius: Annotated[
        float | None, Form(description="fingertip radius (m) for tips without a sphere")
    ] = None,
    patch_radius: Annotated[float | None, Form(description="contact patch radius (m)")] = None,
    name: Annotated[str | None, Form(description="the hand's name", max_length=200)] = None,
) -> Any:
    content = await archive.read(settings.max_upload_bytes + 1)
    if len(content) > settings.max_upload_bytes:
        raise PayloadTooLarge(f"the archive exceeds {settings.max_upload_bytes} bytes")
    parameters = _archive_parameters(
        member_path(model, "model"), palm, tips, format, tip_radius, patch_radius, name
    )
    filename = PurePosixPath(archive.filename).name if archive.filename else None
    identifier = hand_id("archive", content, parameters)
    if store.get_hand(identifier) is not None:
        return _answer(store, identifier, created=False)
    await pool.run(_import_archive, store, settings, content, filename, identifier, parameters)
    return _answer(store, identifier, created=True)
