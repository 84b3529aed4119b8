r"""What the URDF and MJCF importers (:mod:`planner.hands.urdf`, :mod:`planner.hands.mjcf`)
share: their error, :class:`HandImportError`; the checks of the arguments both take (``palm``,
``tips``, ``tip_radius``, ``tip_offset``, ``pad_direction`` and ``pad_cone``,
``patch_radius``) and of what both read from a file (joint limits and axes, a moving joint on
two fingers' chains); the fingertip (the file's sphere radius or the given one, the far end of
a tip capsule, the usable side); the entries of ``Hand.extra["link_frames"]``; and the files a
model references, which must lie inside the model's folders (:func:`model_root`,
:func:`resolve_model_file`: ``package://NAME/rest``, relative and absolute paths; no path
traversal, the check is lexical).
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal, overload

import numpy as np

from planner.errors import PlannerError
from planner.hands.model import Finger, Fingertip

__all__ = [
    "CONTINUOUS_LIMITS",
    "DEFAULT_PATCH_RADIUS",
    "HandImportError",
    "resolve_model_file",
]

CONTINUOUS_LIMITS = (-math.pi, math.pi)
"""Limits (rad) given to a URDF ``continuous`` joint (and an unlimited MuJoCo hinge)."""
DEFAULT_PATCH_RADIUS = 0.005
"""Contact patch radius a of Appendix A (m) when ``patch_radius`` is not given."""
_MAX_LISTED = 40
"""At most this many names are listed in an error message."""


class HandImportError(PlannerError):
    """A hand file (URDF, MJCF or a vendor archive) cannot be imported; the message says why."""


# ---------------------------------------------------------------------------------------------
# Checks shared by the URDF and MJCF importers
# ---------------------------------------------------------------------------------------------


def check_model_file(path: str | os.PathLike, kind: str) -> Path:
    """The absolute, normalised path of an existing model file, else :class:`HandImportError`."""
    try:
        resolved = Path(os.path.abspath(os.fspath(path)))
    except TypeError:
        raise HandImportError(f"{kind} path must be a path, got {path!r}") from None
    if not resolved.is_file():
        raise HandImportError(f"{kind} file not found: {resolved}")
    return resolved


def check_names(tips: Sequence[str], palm: str) -> list[str]:
    """``tips`` as a list of distinct non-empty names other than ``palm``."""
    if not isinstance(palm, str) or not palm:
        raise HandImportError(f"palm must be a non-empty name, got {palm!r}")
    if isinstance(tips, str) or not isinstance(tips, Sequence) or not tips:
        raise HandImportError(f"tips must be a non-empty list of names, got {tips!r}")
    names = list(tips)
    for tip in names:
        if not isinstance(tip, str) or not tip:
            raise HandImportError(f"tips must be non-empty names, got {tip!r}")
    repeated = sorted({t for t in names if names.count(t) > 1})
    if repeated:
        raise HandImportError(f"tips must be distinct; repeated: {', '.join(repeated)}")
    if palm in names:
        raise HandImportError(f"the palm {palm!r} cannot also be a fingertip")
    return names


def vector3(v: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats (a :class:`Fingertip`'s pad direction)."""
    x, y, z = (float(c) for c in v)
    return x, y, z


@overload
def check_length(value: float | None, what: str, *, optional: Literal[False]) -> float: ...
@overload
def check_length(value: float | None, what: str, *, optional: bool) -> float | None: ...
def check_length(value: float | None, what: str, *, optional: bool) -> float | None:
    """A finite length > 0 (m), or None when ``value`` is None and ``optional``."""
    if value is None:
        if optional:
            return None
        raise HandImportError(f"{what} must be a number in m, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise HandImportError(f"{what} must be a number in m, got {value!r}") from None
    if not (math.isfinite(number) and number > 0):
        raise HandImportError(f"{what} must be a finite length > 0 (m), got {value!r}")
    return number


def check_tip_radii(value: float | Sequence[float] | None, count: int) -> list[float | None]:
    """``tip_radius`` as one radius (or None) per tip: a number for all, or a list of
    ``count``."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != count:
            raise HandImportError(
                f"tip_radius: a list needs one radius per tip ({count}), got {len(value)}"
            )
        return [check_length(v, f"tip_radius[{i}]", optional=True) for i, v in enumerate(value)]
    return [check_length(value, "tip_radius", optional=True)] * count


def check_tip_offsets(value, count: int, what: str = "tip_offset") -> list[np.ndarray | None]:
    """``tip_offset`` (or another per-tip vector ``what``) as one (3,) vector (or None) per
    tip: a vector for all, or a list of ``count`` vectors or None."""
    if value is None:
        return [None] * count
    try:
        single = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        single = None
    if single is not None and single.shape == (3,):
        return [_offset(single, what)] * count
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != count:
        raise HandImportError(
            f"{what} must be (x, y, z) or a list of one per tip ({count}), got {value!r}"
        )
    return [None if v is None else _offset(v, f"{what}[{i}]") for i, v in enumerate(value)]


def check_pads(direction, cone, count: int) -> list[tuple[np.ndarray | None, float] | None]:
    """``pad_direction`` and ``pad_cone`` as one (direction, cone) (or None: the file's) per
    tip; a direction for all tips or a list of one per tip (None entries keep the file's)."""
    if cone is not None:
        cone = float(cone)
        if not (math.isfinite(cone) and 0 < cone <= math.pi):
            raise HandImportError(f"pad_cone must be an angle in (0, pi] rad, got {cone!r}")
    kept: tuple[np.ndarray | None, float] | None = None if cone is None else (None, cone)
    if direction is None:
        return [kept] * count
    vectors = check_tip_offsets(direction, count, "pad_direction")
    out: list[tuple[np.ndarray | None, float] | None] = []
    for i, v in enumerate(vectors):
        if v is None:
            out.append(kept)
            continue
        norm = float(np.linalg.norm(v))
        if norm < 1e-12:
            raise HandImportError(f"pad_direction[{i}] must be a non-zero vector, got {v.tolist()}")
        out.append((v / norm, math.pi / 2 if cone is None else cone))
    return out


def _offset(value, what: str) -> np.ndarray:
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        vector = np.empty(0)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise HandImportError(f"{what} must be a finite (x, y, z) in m, got {value!r}")
    return vector


def check_distinct_joints(fingers: Sequence[Finger]) -> None:
    """Refuse a moving joint on two fingers' chains (each joint variable belongs to one
    finger in (2.2-12))."""
    owner: dict[str, str] = {}
    for finger in fingers:
        for joint in finger.driven_joints:
            if joint.name in owner:
                raise HandImportError(
                    f"joint {joint.name!r} is on the chains to both {owner[joint.name]!r} and "
                    f"{finger.name!r}; fingers must not share moving joints (choose a palm "
                    "below the branching link)"
                )
            owner[joint.name] = finger.name


def unknown_name(name: str, what: str, known: Sequence[str]) -> HandImportError:
    """The error for an unknown link/body name, with close matches and the known names."""
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return HandImportError(f"unknown {what} {name!r}{hint}; known: {listing(known)}")


def listing(names: Sequence[str]) -> str:
    """Names joined by commas, cut after :data:`_MAX_LISTED` of them."""
    names = list(names)
    shown = ", ".join(names[:_MAX_LISTED]) or "(none)"
    more = len(names) - _MAX_LISTED
    return f"{shown}, ... ({more} more)" if more > 0 else shown


def check_limits(joint: str, lower: float, upper: float) -> tuple[float, float]:
    """Finite ``lower <= upper`` joint limits, else :class:`HandImportError`."""
    if not (math.isfinite(lower) and math.isfinite(upper)):
        raise HandImportError(f"joint {joint!r}: limits must be finite, got [{lower}, {upper}]")
    if lower > upper:
        raise HandImportError(f"joint {joint!r}: lower limit {lower} > upper limit {upper}")
    return float(lower), float(upper)


def unit_axis(joint: str, axis: np.ndarray) -> np.ndarray:
    """``axis`` normalised; a zero or non-finite axis is a :class:`HandImportError`."""
    axis = np.asarray(axis, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
    if not (math.isfinite(norm) and norm > 1e-12):
        raise HandImportError(f"joint {joint!r}: the axis {axis.tolist()} is zero or invalid")
    return axis / norm


def translation(p: np.ndarray) -> np.ndarray:
    """The 4x4 pose of a pure translation by ``p`` (3,)."""
    X = np.eye(4)
    X[:3, 3] = p
    return X


def fingertip(radius: float | None, default: float | None, tip: str, patch: float) -> Fingertip:
    """The sphere fingertip: the file's radius, else the default, else an error."""
    if radius is None:
        radius = default
    if radius is None:
        raise HandImportError(
            f"fingertip {tip!r} has no collision sphere, so its radius is unknown; pass "
            "tip_radius= (--tip-radius on the command line, tip_radius in a hand YAML)"
        )
    return Fingertip(shape="sphere", radius=float(radius), patch_radius=patch)


def fingertip_with_pad(
    made: Fingertip, direction: Sequence[float] | np.ndarray | None, cone: float
) -> Fingertip:
    """``made`` with its usable side: around ``direction`` (in the fingertip frame; None, the
    whole fingertip), within the half-angle ``cone`` (rad)."""
    return Fingertip(made.shape, made.radius, made.patch_radius,
                     None if direction is None else vector3(direction), float(cone))  # fmt: skip


def capsule_ends(X: np.ndarray, half_length: float) -> tuple[np.ndarray, np.ndarray]:
    """The centres of the two end caps of a capsule (or cylinder) whose axis is the z axis of
    its frame ``X`` (4, 4), ``half_length`` from its centre on either side."""
    half = half_length * X[:3, 2]
    return X[:3, 3] - half, X[:3, 3] + half


def capsule_far_end(X: np.ndarray, half_length: float) -> tuple[np.ndarray, np.ndarray | None]:
    """The end of a capsule (:func:`capsule_ends`, ``X`` its pose in a link's or body's
    frame) farther from that frame's origin, and the unit axis towards it (None for a capsule
    of length 0): a tip capsule's fingertip and usable side."""
    ends = capsule_ends(X, half_length)
    far = int(np.linalg.norm(ends[1]) >= np.linalg.norm(ends[0]))
    axis = ends[far] - ends[1 - far]
    norm = float(np.linalg.norm(axis))
    return ends[far], (axis / norm if norm > 0 else None)


def frame_entry(finger: int, joint: int, pose: np.ndarray) -> dict:
    """An entry of ``Hand.extra["link_frames"]``: the link (body) frame is ``pose`` in the
    moving frame of joint ``joint`` of finger ``finger`` (-1 and -1 for the palm)."""
    return {"finger": finger, "joint": joint, "pose": np.asarray(pose, dtype=float).tolist()}


# ---------------------------------------------------------------------------------------------
# Referenced files
# ---------------------------------------------------------------------------------------------


def model_root(model_file: Path, root: str | os.PathLike | None) -> Path:
    """The folder referenced files must lie in: ``root``, else the nearest folder at or above
    the model file's that holds a ``package.xml``, else the model file's folder."""
    if root is not None:
        folder = Path(os.path.abspath(os.fspath(root)))
        if not folder.is_dir():
            raise HandImportError(f"root folder not found: {folder}")
        return folder
    for folder in (model_file.parent, *model_file.parent.parents):
        if (folder / "package.xml").is_file():
            return folder
    return model_file.parent


def resolve_model_file(reference: str, model_file: Path, root: Path) -> Path:
    """The file a URDF/MJCF reference names, refusing any path outside the model's folders.

    Parameters
    ----------
    reference : str
        ``package://NAME/rest``, ``file://path``, or a relative or absolute path.
    model_file : Path
        The (absolute) URDF or MJCF file that holds the reference.
    root : Path
        The model root (:func:`model_root`).

    Returns
    -------
    Path
        For ``package://NAME/rest``: ``rest`` inside the package folder, which is the nearest
        folder named NAME at or above ``model_file``'s folder, else a folder NAME inside a
        folder between ``model_file``'s folder and ``root`` (inclusive), else ``model_file``'s
        folder itself (packages flattened into the model's folder). Otherwise the path (relative
        to ``model_file``'s folder), which must lie inside ``root``. Not checked for existence.

    Raises
    ------
    HandImportError
        The path leaves its package folder or the model root, or has an unsupported scheme.
    """
    if reference.startswith("package://"):
        package, _, rest = reference[len("package://") :].partition("/")
        if not package or not rest:
            raise HandImportError(f"{reference!r}: expected package://NAME/path")
        return _inside(_package_folder(package, model_file.parent, root), rest, reference)
    if reference.startswith("file://"):
        reference_path = reference[len("file://") :]
    elif "://" in reference:
        raise HandImportError(f"{reference!r}: unsupported URL scheme (use a file path)")
    else:
        reference_path = reference
    return _inside(root, model_file.parent / reference_path, reference)


def _package_folder(package: str, start: Path, root: Path) -> Path:
    ancestors = (start, *start.parents)
    for folder in ancestors:
        if folder.name == package:
            return folder
    bounded = ancestors[: ancestors.index(root) + 1] if root in ancestors else (start,)
    for folder in bounded:
        if (folder / package).is_dir():
            return folder / package
    return start


def _inside(base: Path, path: str | Path, reference: str) -> Path:
    base = Path(os.path.normpath(base))
    target = Path(os.path.normpath(base / path))
    if target != base and base not in target.parents:
        raise HandImportError(
            f"file reference {reference!r} resolves to {target}, outside the model's folder "
            f"{base}: refused (no path traversal; pass root= to widen the model's folder)"
        )
    return target
