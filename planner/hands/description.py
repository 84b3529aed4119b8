r"""Hand descriptions: a strict YAML/JSON schema for :class:`planner.hands.model.Hand`.

A description is a mapping; every field is checked, and an unknown field, a missing required
field or a wrong value raises :class:`HandError` naming the file and the field's dotted path
(``fingers[1].joints[0].axis``), saying what is allowed. The format (``?`` marks optional
fields, with their defaults)::

    name: three-finger                 # str
    description?: ""                   # str
    planar?: false                     # bool: revolute axes along the palm's z, in-plane origins
    contact_model?: pcwf               # frictionless | pcwf | soft (not soft when planar)
    mu?: 0.5                           # Coulomb coefficient, >= 0
    mu_torsion?: 0.0                   # torsional coefficient (m), >= 0
    default_measure?: null             # task | minmax | volume | epsilon: plans' default PM
    imported_from?: null               # str: the file an imported hand came from
    extra?: {}                         # free-form mapping, kept as is
    subset?:                           # the hand restricted to some of its fingers
      fingers: [index, thumb, ...]     # the active fingers' names (non-empty, distinct)
      idle_joints: {joint: value, ...} # every actuated joint of the other fingers, held still
    palm?:
      capsules?: [capsule, ...]        # in the palm frame
      shapes?: [shape, ...]
    fingers:                           # non-empty list
      - name: index                    # str, unique
        joints:                        # the serial chain palm -> tip (2.2-5), non-empty
          - name: index_0              # str, unique over the hand
            type: revolute             # revolute | prismatic | fixed
            axis: [0, 0, 1]            # moving joints: non-zero; normalised on load
            origin?: {xyz?: [0, 0, 0], rpy?: [0, 0, 0]}   # or a 4x4 nested list
            limits: {lower: -1.0, upper: 1.0}              # moving joints: lower <= upper
            link?:                     # the link this joint moves
              capsules?: [capsule, ...]                    # in this joint's moving frame
              shapes?: [shape, ...]
              inertial?: {mass: 1.0, com: [0, 0, 0],
                          inertia: {ixx: .., iyy: .., izz: .., ixy?: 0, ixz?: 0, iyz?: 0}}
        branches?:                     # links off the chain (a four-bar's second crank)
          - {name: .., type: .., parent: palm | <joint of this finger listed before>, ...}
                                       # a joint as above, fixed or with a mimic, placed in
                                       # its parent's moving frame (Finger.branches)
        tip:
          origin?: {xyz: [...], rpy: [...]}   # fingertip frame in the last joint's frame
          shape: sphere                # sphere | pad
          radius: 0.009                # sphere: >= 0 (0: a point finger); pad: 0 or omitted
          patch_radius: 0.004          # contact patch radius a of Appendix A, >= 0

    capsule: {a: [x, y, z], b: [x, y, z], radius: r}   # r > 0
    shape: {kind: box | cylinder | ellipsoid | mesh, origin?: {xyz, rpy},
            size: [..],             # box half-extents; cylinder [radius, half-length, 0];
                                    # ellipsoid semi-axes (MuJoCo's sizes); not for a mesh
            vertices: [[x, y, z], ..], faces: [[i, j, k], ..],   # mesh only (its convex hull
                                    # is what collides)
            name?: ""}

Joints may give ``effort`` (the actuator's largest torque or force, > 0), ``kp`` (its
position gain, > 0) and ``mimic: {joint: name, multiplier?: 1, offset?: 0}`` (a coupled joint:
it moves by ``multiplier * q[name] + offset`` of an actuated joint of the same or of another
finger and has no joint variable, :class:`planner.hands.model.Mimic`); fingertips
``pad_direction`` (the usable side, a direction in the fingertip frame) and ``pad_cone`` (its
half-angle in (0, pi] rad; default pi).

Origins follow URDF: ``rpy`` are fixed-axis roll, pitch, yaw, ``R = Rz(yaw) Ry(pitch)
Rx(roll)``, and ``xyz`` the translation, the pose of the joint frame in the previous frame.

With ``subset``, the rest of the description is the full hand and the hand built is
:func:`planner.hands.subset.subset_hand` of it, ``fingers`` active and the idle fingers at
``idle_joints`` (radians or metres, within the limits): what
:func:`planner.hands.description_writer.hand_to_dict` writes for a subset hand, so that its
idle fingers, their posture and the full hand survive.

A description written by the URDF/MJCF importer may carry, instead of ``fingers`` (and
``palm``), a ``source`` block::

    source: {format: urdf, file: hand.urdf, palm: palm_link, tips: [a_tip, b_tip],
             tip_radius?: 0.01, patch_radius?: .., tip_offset?: [..], pad_direction?: [..],
             pad_cone?: .., root?: ..}

``file`` (and ``root``) are relative to the description's folder; the hand is then built by
``planner.hands.urdf.hand_from_urdf(file, palm=, tips=, ...)`` (or
``planner.hands.mjcf.hand_from_mjcf``) with the optional keys passed only when given, and the
description's own ``name``, ``description``, ``contact_model``, ``mu``, ``mu_torsion`` and
``default_measure`` (when given) override the imported ones; its ``extra`` is merged over the
imported one.

This module reads the top level (:func:`hand_from_dict`, :func:`load_hand`) and lists the named
hands (:func:`hand_entries`); the values are checked by :mod:`planner.hands.description_values`,
the parts (joints, links, fingertips, fingers) read by :mod:`planner.hands.description_parts`,
and :mod:`planner.hands.description_writer` writes a hand back as a description.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from planner.contacts import ContactModel
from planner.errors import HandError, InputError, PlannerError
from planner.hands.catalogue import (
    BUILTIN_HANDS,
    VENDOR_CATALOGUE,
    VendorHand,
    closest_name,
    vendor_hand,
)
from planner.hands.description_parts import (
    _capsules,
    _check_planar,
    _check_unique_names,
    _finger,
    _shapes,
)
from planner.hands.description_values import (
    _bool,
    _choice,
    _Ctx,
    _kind,
    _length,
    _list,
    _mapping,
    _number,
    _string,
)
from planner.hands.model import CouplingError, Hand
from planner.hands.vendor import complete_wheels, vendor_dir
from planner.limits import MAX_FRICTION, MAX_JOINT, MAX_TORSION
from planner.quality import MEASURES

__all__ = [
    "BUILTIN_HANDS",
    "HandError",
    "builtin_hands",
    "hand_entries",
    "hand_from_dict",
    "load_hand",
]

SOURCE_FORMATS = ("urdf", "mjcf")

_TOP_FIELDS = {
    "name": True,
    "description": False,
    "planar": False,
    "contact_model": False,
    "mu": False,
    "mu_torsion": False,
    "default_measure": False,
    "imported_from": False,
    "extra": False,
    "palm": False,
    "fingers": True,
    "subset": False,
}
_SOURCE_TOP_FIELDS = {
    "name": False,
    "description": False,
    "contact_model": False,
    "mu": False,
    "mu_torsion": False,
    "default_measure": False,
    "extra": False,
    "source": True,
    "subset": False,
}
_SOURCE_FIELDS = {
    "format": True,
    "file": True,
    "palm": True,
    "tips": True,
    "tip_radius": False,
    "patch_radius": False,
    "tip_offset": False,
    "pad_direction": False,
    "pad_cone": False,
    "root": False,
}
_PALM_FIELDS = {"capsules": False, "shapes": False}
_SUBSET_FIELDS = {"fingers": True, "idle_joints": True}


# --------------------------------------------------------------------------------------------
# the public readers
# --------------------------------------------------------------------------------------------


def hand_from_dict(
    data: Any, source: str = "<dict>", *, base_dir: str | Path | None = None
) -> Hand:
    """Build a :class:`~planner.hands.model.Hand` from a parsed description.

    Parameters
    ----------
    data : mapping
        The description (see the module docstring for the schema).
    source : str
        The file (or other label) it came from; every error message starts with it.
    base_dir : path, optional
        Folder against which a ``source.file`` of an importer description is resolved
        (default: the current directory).

    Raises
    ------
    HandError
        Naming ``source`` and the dotted path of the offending field.
    """
    ctx = _Ctx(source)
    if not isinstance(data, dict):
        raise ctx.error(
            "", f"a hand description must be a mapping (name:, fingers:), got {_kind(data)}"
        )
    if "subset" in data:
        full = hand_from_dict(
            {k: v for k, v in data.items() if k != "subset"}, source, base_dir=base_dir
        )
        return _subset(full, data["subset"], ctx)
    if "source" in data:
        return _imported_hand(data, ctx, Path(base_dir) if base_dir is not None else Path("."))
    data = _mapping(data, "", ctx, _TOP_FIELDS)
    common = {**_DEFAULTS, **_common_fields(data, ctx)}
    planar = _bool(data.get("planar", False), "planar", ctx)
    fingers = tuple(
        _finger(item, f"fingers[{i}]", ctx)
        for i, item in enumerate(_list(data["fingers"], "fingers", ctx, nonempty=True))
    )
    _check_unique_names(fingers, ctx)
    if planar:
        _check_planar(fingers, common["contact_model"], ctx)
    palm = _mapping(data.get("palm", {}), "palm", ctx, _PALM_FIELDS)
    palm_capsules = _capsules(palm.get("capsules", []), "palm.capsules", ctx, -1)
    palm_shapes = _shapes(palm.get("shapes", []), "palm.shapes", ctx, -1)
    imported = data.get("imported_from")
    if imported is not None:
        imported = _string(imported, "imported_from", ctx)
    try:
        return Hand(
            fingers=fingers,
            planar=planar,
            palm_capsules=palm_capsules,
            palm_shapes=palm_shapes,
            source=imported,
            **common,
        )
    except CouplingError as exc:  # a coupling to a joint that is not an actuated one
        assert exc.finger is not None  # the hand's check names the finger
        chain = len(fingers[exc.finger].joints)
        where = f"joints[{exc.joint}]" if exc.joint < chain else f"branches[{exc.joint - chain}]"
        raise ctx.error(f"fingers[{exc.finger}].{where}.mimic.joint", str(exc)) from None


_DEFAULTS = {"description": "", "contact_model": "pcwf", "mu": 0.5, "mu_torsion": 0.0}


def _subset(full: Hand, value: Any, ctx: _Ctx) -> Hand:
    """``full`` restricted as the ``subset`` field says (module docstring)."""
    from planner.hands.subset import subset_hand  # it imports the hand model, not this module

    value = _mapping(value, "subset", ctx, _SUBSET_FIELDS)
    fingers = [
        _string(name, f"subset.fingers[{i}]", ctx)
        for i, name in enumerate(_list(value["fingers"], "subset.fingers", ctx, nonempty=True))
    ]
    idle = value["idle_joints"]
    if not isinstance(idle, dict):
        raise ctx.error("subset.idle_joints", f"must be a mapping, got {_kind(idle)}")
    idle = {
        str(name): _number(v, f"subset.idle_joints.{name}", ctx, maximum=MAX_JOINT)
        for name, v in idle.items()
    }
    try:
        return subset_hand(full, fingers, idle=idle)
    except InputError as exc:
        raise ctx.error("subset", str(exc)) from None


def _common_fields(data: dict, ctx: _Ctx) -> dict:
    """The fields of ``data`` among name, description, contact model, friction and extra."""
    out: dict[str, Any] = {}
    if "name" in data:
        out["name"] = _string(data["name"], "name", ctx)
    if "description" in data:
        if not isinstance(data["description"], str):
            raise ctx.error("description", f"must be a string, got {_kind(data['description'])}")
        out["description"] = data["description"]
    if "contact_model" in data:
        models = tuple(m.value for m in ContactModel)
        out["contact_model"] = _choice(data["contact_model"], "contact_model", ctx, models)
    for key, maximum, unit in (("mu", MAX_FRICTION, ""), ("mu_torsion", MAX_TORSION, " m")):
        if key in data:
            out[key] = _number(data[key], key, ctx, minimum=0.0, maximum=maximum, unit=unit)
    if "default_measure" in data:
        out["default_measure"] = _choice(data["default_measure"], "default_measure", ctx,
                                         MEASURES)  # fmt: skip
    if "extra" in data:
        if not isinstance(data["extra"], dict):
            raise ctx.error("extra", f"must be a mapping, got {_kind(data['extra'])}")
        out["extra"] = dict(data["extra"])
    return out


def _imported_hand(data: dict, ctx: _Ctx, base_dir: Path) -> Hand:
    """A description with a ``source`` block: call the URDF/MJCF importer, then override."""
    data = _mapping(data, "", ctx, _SOURCE_TOP_FIELDS)
    src = _mapping(data["source"], "source", ctx, _SOURCE_FIELDS)
    fmt = _choice(src["format"], "source.format", ctx, SOURCE_FORMATS)
    path = Path(_string(src["file"], "source.file", ctx))
    path = path if path.is_absolute() else base_dir / path
    if not path.is_file():
        raise ctx.error("source.file", f"no such file: {path}")
    palm = _string(src["palm"], "source.palm", ctx)
    tips = [
        _string(t, f"source.tips[{i}]", ctx)
        for i, t in enumerate(_list(src["tips"], "source.tips", ctx, nonempty=True))
    ]
    kwargs: dict[str, Any] = {"palm": palm, "tips": tips}
    if "tip_radius" in src:
        kwargs["tip_radius"] = _tip_radius(src["tip_radius"], len(tips), ctx)
    if "patch_radius" in src:
        kwargs["patch_radius"] = _length(
            src["patch_radius"], "source.patch_radius", ctx, minimum=0.0
        )
    for key in ("tip_offset", "pad_direction", "pad_cone"):
        if key in src:
            kwargs[key] = src[key]  # checked by the importer
    if "root" in src:
        root = Path(_string(src["root"], "source.root", ctx))
        kwargs["root"] = str(root if root.is_absolute() else base_dir / root)
    if fmt == "urdf":
        from planner.hands.urdf import hand_from_urdf as importer
    else:
        from planner.hands.mjcf import hand_from_mjcf as importer
    try:
        hand = importer(str(path), **kwargs)
    except HandError:
        raise
    except (PlannerError, OSError) as exc:  # the importer's own; anything else is a bug
        raise ctx.error("source", f"importing {path} ({fmt}) failed: {exc}") from exc
    overrides = _common_fields(data, ctx)
    if "extra" in overrides:
        overrides["extra"] = {**hand.extra, **overrides["extra"]}
    return replace(hand, **overrides)


def _tip_radius(value: Any, n: int, ctx: _Ctx) -> float | list[float]:
    if isinstance(value, list):
        if len(value) != n:
            raise ctx.error("source.tip_radius", f"a list must have one radius per tip ({n})")
        return [
            _length(v, f"source.tip_radius[{i}]", ctx, minimum=0.0) for i, v in enumerate(value)
        ]
    return _length(value, "source.tip_radius", ctx, minimum=0.0)


def _parse_text(text: str, label: str, suffix: str) -> Any:
    if suffix == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise HandError(
                f"{label}: not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
            ) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise HandError(f"{label}: not valid YAML: {problem}{where}") from None


def builtin_hands() -> list[str]:
    """Names of the built-in hands, for :func:`load_hand`."""
    return list(BUILTIN_HANDS)


@cache
def _builtin_hand(name: str) -> Hand:
    """A built-in hand, parsed once per process (a Hand is immutable)."""
    text = resources.files("planner.hands.builtin").joinpath(f"{name}.yaml").read_text()
    return hand_from_dict(_parse_text(text, name, ".yaml"), f"builtin:{name}")


def load_hand(ref: str | Path | Hand) -> Hand:
    """Load a hand: a built-in name (:func:`builtin_hands`), a vendor hand's name
    (:data:`planner.hands.catalogue.VENDOR_CATALOGUE`, once fetched) or a
    ``.yaml``/``.yml``/``.json`` description file. A :class:`Hand` is returned unchanged.

    Raises
    ------
    HandError
        Unknown name or missing file (with the known names and the closest one), a vendor hand
        not fetched (naming ``grasp-planner hands fetch NAME``), unreadable or invalid content.
    """
    if isinstance(ref, Hand):
        return ref
    if isinstance(ref, str) and ref in BUILTIN_HANDS:
        return _builtin_hand(ref)
    if isinstance(ref, str) and ref in VENDOR_CATALOGUE:
        return vendor_hand(ref)
    path = Path(ref)
    if path.suffix.lower() not in (".yaml", ".yml", ".json"):
        hint = closest_name(str(ref))
        did_you_mean = f" (did you mean {hint!r}?)" if hint else ""
        raise HandError(
            f"{ref}: not a built-in hand ({', '.join(BUILTIN_HANDS)}), a vendor hand "
            f"({', '.join(VENDOR_CATALOGUE)}){did_you_mean} nor a .yaml, .yml or "
            ".json description file"
        )
    if not path.is_file():
        raise HandError(f"{ref}: no such file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise HandError(f"{ref}: cannot be read: {exc}") from None
    data = _parse_text(text, str(path), path.suffix.lower())
    return hand_from_dict(data, str(path), base_dir=path.parent)


# --------------------------------------------------------------------------------------------
# the list
# --------------------------------------------------------------------------------------------


def hand_entries(cache_dir: str | os.PathLike | None = None) -> list[dict[str, Any]]:
    """Every named hand, built-in then vendor, as JSON-ready mappings (what
    ``grasp-planner hands list --json`` prints and ``GET /v1/hands`` builds on).

    Parameters
    ----------
    cache_dir : path-like, optional
        Where the vendor models are (:func:`planner.cache.cache_root`).

    Returns
    -------
    list of dict
        Each with ``name``, ``kind`` (``"builtin"`` or ``"vendor"``), ``format``
        (``"description"``, ``"mjcf"`` or ``"urdf"``), ``fingers``, ``dof``,
        ``description``, ``fetched`` (whether the model's wheel is in the cache; always True
        for a built-in hand), ``source`` and ``licence`` (None for a built-in hand).
    """
    fetched = complete_wheels(vendor_dir(cache_dir))
    return [*({**_builtin_entry(name)} for name in BUILTIN_HANDS),
            *(_vendor_entry(entry, entry.wheel_key in fetched)
              for entry in VENDOR_CATALOGUE.values())]  # fmt: skip


@cache
def _builtin_entry(name: str) -> dict[str, Any]:
    hand = load_hand(name)
    return {
        "name": name,
        "kind": "builtin",
        "format": "description",
        "fingers": len(hand.fingers),
        "dof": hand.dof,
        "description": hand.description,
        "fetched": True,
        "source": f"builtin:{name}",
        "licence": None,
    }


def _vendor_entry(entry: VendorHand, fetched: bool) -> dict[str, Any]:
    return {
        "name": entry.name,
        "kind": "vendor",
        "format": entry.format,
        "fingers": entry.fingers,
        "dof": entry.dof,
        "description": entry.description,
        "fetched": fetched,
        "source": entry.source,
        "licence": entry.licence,
    }
