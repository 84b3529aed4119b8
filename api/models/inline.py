"""What a request names a mesh, a hand or a task by: a reference (a string, never a file path)
or an inline object (a mesh file, a hand description, a task entry), told apart by the value's
JSON type (``oneOf``); the syntax of a reference is :mod:`api.resolve`'s."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Annotated, Any, Literal, TypeAlias, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag

from api.resolve import HAND_REFERENCE

__all__ = ["InlineHand", "InlineMesh", "InlineTask"]


class InlineMesh(BaseModel):
    """A mesh file sent in the request, base64-encoded; it is stored as an upload to
    ``POST /v1/meshes`` would be (same id), and the plan names it by that id."""

    model_config = ConfigDict(extra="forbid", strict=True)

    data: str = Field(
        description="the file's bytes, base64 (RFC 4648, standard alphabet; whitespace ignored); "
        "decoded at most MAX_UPLOAD_BYTES"
    )
    format: Literal["stl", "obj", "ply", "off", "glb"] = Field(description="the file's format")
    scale: float = Field(
        1.0, gt=0, allow_inf_nan=False, description="multiplies coordinates to metres"
    )


class InlineHand(BaseModel):
    """A hand description (the schema of ``planner.hands.description``, as ``POST /v1/hands``
    takes it); ``hand_from_dict`` checks every field, so unknown ones are refused by it. A
    description with a ``source`` block (a URDF or MJCF import) is refused."""

    model_config = ConfigDict(extra="allow", strict=True)

    name: str
    description: str = ""
    planar: bool = False
    contact_model: Literal["frictionless", "pcwf", "soft"] = "pcwf"
    mu: float = Field(0.5, description="Coulomb coefficient, >= 0")
    mu_torsion: float = Field(0.0, description="torsional coefficient (m), >= 0")
    palm: dict[str, Any] = Field(default_factory=dict, description="{capsules: [...]}")
    fingers: list[dict[str, Any]] = Field(description="{name, joints, tip} of every finger")


class InlineTask(BaseModel):
    """A task entry (the schema of ``tasks_library``, as ``POST /v1/tasks`` takes it), used
    for this plan only (not stored as a custom task); ``task_from_dict`` checks every field."""

    model_config = ConfigDict(extra="allow", strict=True)

    id: str
    title: str
    description: str
    dimension: int = Field(6, description="3 (planar) or 6 (spatial)")
    frame: Literal["mesh_at_com", "principal_axes"] = "mesh_at_com"
    axes: str
    wrench: dict[str, Any] = Field(description="{radii, center?, gravity?}")
    twist: dict[str, Any] = Field(description="{radii}")
    gamma: float = Field(description="PM weight, in [0, 1]")
    rationale: str


def _reference_or_inline(value: Any) -> str | None:
    """The union member of a ``mesh``, ``hand`` or ``task`` value: a reference (a string), an
    inline object, or null; None (an error) for anything else."""
    if value is None:
        return "null"
    if isinstance(value, str):
        return "reference"
    if isinstance(value, dict | BaseModel):
        return "inline"
    return None


def _choice(inline: type[BaseModel], nullable: bool = False) -> Any:
    """``reference | inline (| null)``, one of them by the value's JSON type (oneOf)."""
    members: list[Any] = [
        Annotated[Annotated[str, Field(max_length=100)], Tag("reference")],
        Annotated[inline, Tag("inline")],
    ]
    if nullable:
        members.append(Annotated[None, Tag("null")])
    expected = "a reference (a string) or an inline object" + (" or null" if nullable else "")
    return Annotated[
        Union[tuple(members)],  # noqa: UP007 (built from a list)
        Discriminator(
            _reference_or_inline,
            custom_error_type="reference_or_inline",
            custom_error_message=f"expected {expected}",
        ),
    ]


if TYPE_CHECKING:  # what the discriminated unions built by _choice hold
    MeshChoice: TypeAlias = str | InlineMesh
    HandChoice: TypeAlias = str | InlineHand
    TaskChoice: TypeAlias = str | InlineTask | None
else:
    MeshChoice = _choice(InlineMesh)
    HandChoice = _choice(InlineHand)
    TaskChoice = _choice(InlineTask, nullable=True)


def hand_reference(value: Any) -> Any:
    """A hand field's check: a string must be a hand's name or an uploaded id, never a
    path (inline descriptions pass)."""
    if isinstance(value, str) and not re.fullmatch(HAND_REFERENCE, value):
        raise ValueError(
            "expected a built-in or vendor hand's name or an uploaded hand's id (GET /v1/hands), "
            "or an inline hand description; file paths are not accepted"
        )
    return value
