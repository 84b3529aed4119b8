r"""Real hands from URDF files (parsed with yourdfpy), into :class:`planner.hands.model.Hand`.

:func:`hand_from_urdf` takes the palm link and one fingertip link per finger, and turns the
joints on the path from the palm to each fingertip into a :class:`~planner.hands.model.Finger`.
The data model's conventions are URDF's, so the mapping is one to one:

- ``Joint.origin`` is the URDF ``<origin xyz rpy>`` of the joint (yourdfpy's matrix), ``axis``
  the URDF ``<axis>`` normalised (a zero axis is refused). ``fixed`` joints stay in the chain;
  ``continuous`` joints become ``revolute`` with limits [-pi, pi] (:data:`CONTINUOUS_LIMITS`);
  ``floating`` and ``planar`` joints are refused. A revolute or prismatic joint needs a
  ``<limit>`` (the URDF specification requires one); a missing ``lower`` or ``upper`` is 0, as
  the specification says; ``lower > upper`` is refused.
- **Mimic joints** whose leader is on a finger chain, the same or another finger's, become
  coupled joints (:class:`~planner.hands.model.Mimic`, ``q_joint = m q_leader + o``; a leader
  that mimics another joint is followed to the actuated one): they carry no joint variable,
  and forward kinematics, J_h, IK, the refinement and MuJoCo all move them with their leader.
  A mimic joint whose leader is off the chains (or in a cycle of mimics) stays an independent
  joint variable, is listed in ``Hand.extra["mimic"]`` as ``{joint: {"joint": leader,
  "multiplier": m, "offset": o}}`` and named in ``Hand.description`` as not enforced.
- The fingertip is a sphere. Its radius is the tip link's first ``<collision>`` sphere if it has
  one, else ``tip_radius`` (neither is an error). The fingertip frame is the tip link's frame,
  moved to the sphere's centre when the sphere has an ``<origin>`` (the link's orientation is
  kept), so ``Finger.tip`` is a translation. ``tip_offset`` sets that centre explicitly (a tip
  link whose frame is not at the fingertip, e.g. a distal link whose frame is at its joint).
- Collision capsules come from the ``<collision>`` cylinders, capsules and spheres of the links
  (joint index = the joint whose child the link is; the palm link's go to
  ``Hand.palm_capsules`` with joint -1). A sphere is a capsule with ``a = b``; a capsule
  (``<capsule radius length>``, an extension yourdfpy does not read, converted here) is exact; a
  cylinder of length L becomes the capsule of the same radius between its face centres, which
  encloses it and overhangs each flat face by the radius. Boxes and meshes are not converted
  (they give no capsule); the fingertip sphere is the fingertip, not a capsule.
- Inertial data of the links on the chains become :class:`~planner.hands.model.Inertial`.
- ``Hand.extra["link_frames"]`` maps every link on a chain to ``{"finger": i, "joint": k,
  "pose": X}``: its frame is the moving frame of joint ``k`` of finger ``i`` (``X`` is the 4x4
  identity, as lists, for URDF links; the palm has finger and joint -1).

**Files referenced by the URDF** (``<mesh filename>``, visual and collision) must exist and
must lie inside the model's folders (no path traversal; the check is lexical, ``..`` is
resolved on the path's text). A relative or absolute path must lie inside the *model root*:
``root`` if given, else the nearest folder at or above the URDF's that holds a ROS
``package.xml``, else the URDF's own folder. ``package://NAME/rest`` is ``rest`` inside the
package folder NAME, found by :func:`resolve_model_file`, and must stay inside it. Meshes are
only checked, not loaded.
"""

from __future__ import annotations

import difflib
import io
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal, cast, overload

import numpy as np

from planner.errors import PlannerError
from planner.hands.model import Capsule, Finger, Fingertip, Hand, Inertial, Joint, Mimic, Shape
from planner.hands.shapes import mesh_tip, visual_of

__all__ = [
    "CONTINUOUS_LIMITS",
    "DEFAULT_PATCH_RADIUS",
    "HandImportError",
    "hand_from_urdf",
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
# Public entry point
# ---------------------------------------------------------------------------------------------


def hand_from_urdf(
    path: str | os.PathLike,
    *,
    palm: str,
    tips: Sequence[str],
    tip_radius: float | Sequence[float] | None = None,
    patch_radius: float | None = None,
    name: str | None = None,
    root: str | os.PathLike | None = None,
    tip_offset: Sequence[float] | Sequence[Sequence[float] | None] | None = None,
    pad_direction: Sequence[float] | Sequence[Sequence[float] | None] | None = None,
    pad_cone: float | None = None,
) -> Hand:
    """Import a hand from a URDF file: one finger per fingertip link.

    Parameters
    ----------
    path : path-like
        The URDF file.
    palm : str
        The palm link: every finger's chain starts at its frame.
    tips : sequence of str
        One fingertip link per finger, in finger order; finger ``i`` is named ``tips[i]``.
    tip_radius : float or sequence of float, optional
        Fingertip sphere radius (m) for tip links without a collision sphere; one for all tips,
        or one per tip.
    patch_radius : float, optional
        Contact patch radius a (m); default :data:`DEFAULT_PATCH_RADIUS`.
    name : str, optional
        The hand's name; default the URDF robot's name.
    root : path-like, optional
        The folder every referenced file must lie in (see :func:`resolve_model_file`).
    tip_offset : (3,) or sequence of (3,) or None, optional
        The fingertip sphere's centre (m) in the tip link's frame, for all tips or one per tip
        (None entries keep the default); default the collision sphere's centre, else the far
        end of the tip link's collision capsule, else the link's origin.
    pad_direction : (3,) or sequence of (3,) or None, optional
        The usable side of each fingertip, a direction in the fingertip frame (for all tips or
        one per tip); default the tip capsule's axis, none (the whole sphere) for a sphere.
    pad_cone : float, optional
        Half-angle (rad) of the usable side around ``pad_direction``; default pi / 2.

    Returns
    -------
    Hand
        Joint values in the order of the fingers and their chains (theta of (2.2-12)).

    Raises
    ------
    HandImportError
        The file is missing or malformed, a link is unknown, a chain does not reach its tip, a
        joint is unsupported or has a zero axis or bad limits, a referenced mesh is missing or
        outside the model's folders, or a fingertip has no radius.
    """
    path = check_model_file(path, "URDF")
    robot, capsules = _load_robot(path)
    check_mesh_files(robot, path, root)
    tips = check_names(tips, palm)
    radii = check_tip_radii(tip_radius, len(tips))
    offsets = check_tip_offsets(tip_offset, len(tips))
    pads = check_pads(pad_direction, pad_cone, len(tips))
    patch = check_length(patch_radius, "patch_radius", optional=True) or DEFAULT_PATCH_RADIUS
    tree = _Tree(robot, capsules, _MeshLoader(path, model_root(path, root)))
    tree.check_link(palm, "palm")
    fingers, frames = [], {palm: _frame_entry(-1, -1, np.eye(4))}
    for index, tip in enumerate(tips):
        tree.check_link(tip, "fingertip")
        chain = tree.chain(palm, tip)
        given = (radii[index], offsets[index], pads[index])
        fingers.append(_finger(tree, chain, tip, given, patch))
        for k, joint in enumerate(chain):
            frames.setdefault(joint.child, _frame_entry(index, k, np.eye(4)))
    check_distinct_joints(fingers)
    fingers = _coupled(fingers, tree)
    mimic = _mimic_table(tree, fingers)
    return Hand(
        name=name or robot.name,
        fingers=tuple(fingers),
        palm_capsules=tree.pieces(palm, -1, skip=None)[0],
        palm_shapes=tree.pieces(palm, -1, skip=None)[1],
        visuals=_urdf_visuals(tree, frames),
        source=str(path),
        description=_description(path, palm, tips, mimic),
        extra={"format": "urdf", "palm": palm, "tips": list(tips), "link_frames": frames,
               "mimic": mimic},
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Checks shared with the MJCF importer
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


def _frame_entry(finger: int, joint: int, pose: np.ndarray) -> dict:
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


def check_mesh_files(robot, path: Path, root: str | os.PathLike | None) -> None:
    """Every ``<mesh filename>`` of the URDF resolves inside the model's folders and exists."""
    base = model_root(path, root)
    for link in robot.links:
        for kind, elements in (("visual", link.visuals), ("collision", link.collisions)):
            for element in elements:
                mesh = element.geometry.mesh if element.geometry is not None else None
                if mesh is None:
                    continue
                if not mesh.filename:
                    raise HandImportError(f"link {link.name!r}: a {kind} mesh has no filename")
                target = resolve_model_file(mesh.filename, path, base)
                if not target.is_file():
                    raise HandImportError(
                        f"mesh file {mesh.filename!r} ({kind} of link {link.name!r}) not found: "
                        f"{target} does not exist"
                    )


# ---------------------------------------------------------------------------------------------
# Parsing
# ---------------------------------------------------------------------------------------------


def _load_robot(path: Path):
    """Parse the URDF strictly (lxml, no entities, no network), then with yourdfpy; capsules
    are read as cylinders of the same radius and length."""
    import yourdfpy
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_blank_text=True)
    try:
        tree = etree.parse(str(path), parser=parser)
    except (etree.XMLSyntaxError, OSError) as exc:
        raise HandImportError(f"{path.name}: not well-formed XML: {exc}") from None
    if tree.docinfo.internalDTD is not None:
        raise HandImportError(f"{path.name}: a URDF with a DTD (entities) is not supported")
    xml = tree.getroot()
    tag = str(xml.tag)  # a parsed element's tag is a str (lxml's stub also allows bytes)
    if tag != "robot":
        raise HandImportError(f"{path.name}: not a URDF (root element <{tag}>, not <robot>)")
    capsules = set()
    for capsule in xml.iterfind("link/collision/geometry/capsule"):
        geometry = capsule.getparent()
        collision = None if geometry is None else geometry.getparent()
        link = None if collision is None else collision.getparent()
        assert collision is not None and link is not None  # the path found both
        capsules.add((link.get("name"), link.findall("collision").index(collision)))
        capsule.tag = "cylinder"
    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(etree.tostring(xml)), build_scene_graph=False, load_meshes=False
        )
    except (KeyError, AttributeError, ValueError, TypeError, IndexError) as exc:
        raise HandImportError(f"{path.name}: malformed URDF: {type(exc).__name__}: {exc}") from None
    return model.robot, capsules


class _Tree:
    """The URDF's kinematic tree: links by name, each link's parent joint, children."""

    def __init__(self, robot, capsules=frozenset(), meshes=None):
        self.capsule_keys = capsules
        self.meshes = meshes
        self.links = {link.name: link for link in robot.links}
        self.joints = {joint.name: joint for joint in robot.joints}
        self.parent: dict[str, Any] = {}  # yourdfpy's Joint (yourdfpy has no types)
        self.children: dict[str, list[str]] = {}
        for joint in robot.joints:
            for end in (joint.parent, joint.child):
                if end not in self.links:
                    raise HandImportError(f"joint {joint.name!r} refers to unknown link {end!r}")
            if joint.child in self.parent:
                raise HandImportError(f"link {joint.child!r} is the child of two joints")
            self.parent[joint.child] = joint
            self.children.setdefault(joint.parent, []).append(joint.child)

    def is_capsule(self, link, index: int) -> bool:
        """Whether collision ``index`` of ``link`` was a ``<capsule>`` (read as a cylinder)."""
        return (link.name, index) in self.capsule_keys

    def pieces(self, name: str, joint: int, skip) -> tuple[tuple[Capsule, ...], tuple[Shape, ...]]:
        """(capsules, shapes) of a link's collision elements (``skip`` excluded): spheres and
        capsules as :class:`Capsule`, boxes, cylinders and meshes as :class:`Shape`."""
        link = self.links[name]
        capsules, shapes = [], []
        for index, collision in enumerate(link.collisions):
            geometry = collision.geometry
            if collision is skip or geometry is None:
                continue
            X = np.eye(4) if collision.origin is None else np.asarray(collision.origin, float)
            label = collision.name or ""
            if geometry.sphere is not None:
                centre = X[:3, 3].copy()
                capsules.append(
                    Capsule(joint, centre, centre.copy(), float(geometry.sphere.radius))
                )
            elif geometry.cylinder is not None and self.is_capsule(link, index):
                half = 0.5 * float(geometry.cylinder.length) * X[:3, 2]
                capsules.append(Capsule(joint, X[:3, 3] - half, X[:3, 3] + half,
                                        float(geometry.cylinder.radius)))  # fmt: skip
            elif geometry.cylinder is not None:
                size = [float(geometry.cylinder.radius), 0.5 * float(geometry.cylinder.length), 0]
                shapes.append(Shape(joint, "cylinder", X, np.array(size), name=label))
            elif geometry.box is not None:
                half = 0.5 * np.asarray(geometry.box.size, dtype=float)
                shapes.append(Shape(joint, "box", X, half, name=label))
            elif geometry.mesh is not None and self.meshes is not None:
                vertices, faces = self.meshes.load(geometry.mesh, link.name)
                shapes.append(Shape(joint, "mesh", X, np.ones(3), vertices, faces, name=label))
        return tuple(capsules), tuple(shapes)

    def tip_capsule(self, name: str):
        """The first collision capsule of a link: (radius, far end, unit axis towards it) in
        the link frame, or None. The far end is the one farther from the link's origin."""
        link = self.links[name]
        for index, collision in enumerate(link.collisions):
            geometry = collision.geometry
            if geometry is None or geometry.cylinder is None or not self.is_capsule(link, index):
                continue
            X = np.eye(4) if collision.origin is None else np.asarray(collision.origin, float)
            half = 0.5 * float(geometry.cylinder.length) * X[:3, 2]
            ends = [X[:3, 3] - half, X[:3, 3] + half]
            far = int(np.linalg.norm(ends[1]) >= np.linalg.norm(ends[0]))
            axis = ends[far] - ends[1 - far]
            norm = float(np.linalg.norm(axis))
            return float(geometry.cylinder.radius), ends[far], (axis / norm if norm > 0 else None)
        return None

    def check_link(self, name: str, what: str) -> None:
        if name not in self.links:
            raise unknown_name(name, f"{what} link", list(self.links))

    def descendants(self, link: str) -> list[str]:
        found, stack = [], list(self.children.get(link, []))
        while stack:
            child = stack.pop(0)
            found.append(child)
            stack.extend(self.children.get(child, []))
        return found

    def chain(self, palm: str, tip: str) -> list:
        """The URDF joints from ``palm`` to ``tip``, in chain order."""
        joints: list[Any] = []
        link = tip
        while link != palm:
            joint = self.parent.get(link)
            if joint is None or len(joints) > len(self.links):
                raise HandImportError(
                    f"fingertip link {tip!r} is not reached by a chain from the palm {palm!r}; "
                    f"the palm's descendant links are: {listing(self.descendants(palm))}"
                )
            joints.append(joint)
            link = joint.parent
        return joints[::-1]


def _joint(joint) -> Joint:
    """A yourdfpy joint as a model :class:`Joint` (see the module docstring for the rules)."""
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    if joint.type == "fixed":
        return Joint(joint.name, "fixed", origin, np.array([1.0, 0.0, 0.0]), 0.0, 0.0)
    if joint.type not in ("revolute", "continuous", "prismatic"):
        raise HandImportError(
            f"joint {joint.name!r} is {joint.type!r}; a finger chain may hold only revolute, "
            "continuous, prismatic and fixed joints"
        )
    axis = unit_axis(joint.name, joint.axis)
    if joint.type == "continuous":
        lower, upper = CONTINUOUS_LIMITS
    elif joint.limit is None:
        raise HandImportError(
            f"{joint.type} joint {joint.name!r} has no <limit lower= upper=>, which URDF requires"
        )
    else:
        lower = 0.0 if joint.limit.lower is None else float(joint.limit.lower)
        upper = 0.0 if joint.limit.upper is None else float(joint.limit.upper)
    lower, upper = check_limits(joint.name, lower, upper)
    kind = "prismatic" if joint.type == "prismatic" else "revolute"
    effort = np.inf
    if joint.limit is not None and joint.limit.effort is not None and joint.limit.effort > 0:
        effort = float(joint.limit.effort)
    return Joint(joint.name, kind, origin, axis, lower, upper, effort=effort)


def _finger(tree: _Tree, chain: list, tip: str, given: tuple, patch: float) -> Finger:
    """The finger of one chain: joints, fingertip, collision pieces and inertials; ``given``
    is (tip_radius, tip_offset, pad) for this tip."""
    radius, offset, pad = given
    link = tree.links[tip]
    sphere = _tip_sphere(link)
    file_radius: float | None
    capsule = None if sphere is not None else tree.tip_capsule(tip)
    if sphere is not None:
        file_radius, centre, direction, cone = sphere[0], sphere[1], None, math.pi
    elif capsule is not None:
        file_radius, centre, direction, cone = capsule[0], capsule[1], capsule[2], math.pi / 2
    elif (mesh := _tip_mesh(tree, tip)) is not None:
        assert mesh.vertices is not None  # a mesh shape has its vertices
        centre, file_radius, direction = mesh_tip(mesh.vertices)
        file_radius, cone = (file_radius if radius is None else None), math.pi / 2
        centre = mesh.pose[:3, :3] @ centre + mesh.pose[:3, 3]
        direction = None if direction is None else mesh.pose[:3, :3] @ direction
    else:
        file_radius, centre, direction, cone = None, np.zeros(3), None, math.pi
    if pad is not None:
        direction, cone = (direction if pad[0] is None else pad[0]), pad[1]
    centre = centre if offset is None else offset
    skip = None if sphere is None else sphere[2]
    pieces = [tree.pieces(joint.child, k, skip=skip) for k, joint in enumerate(chain)]
    inertials = [
        inertial
        for k, joint in enumerate(chain)
        if (inertial := _inertial(tree.links[joint.child], k)) is not None
    ]
    made = fingertip(file_radius, radius, tip, patch)
    return Finger(
        name=tip,
        joints=tuple(_joint(joint) for joint in chain),
        tip=translation(centre),
        fingertip=Fingertip(
            made.shape,
            made.radius,
            made.patch_radius,
            None if direction is None else vector3(direction),
            float(cone),
        ),
        capsules=tuple(c for found in pieces for c in found[0]),
        inertials=tuple(inertials),
        shapes=tuple(sh for found in pieces for sh in found[1]),
    )


def _tip_mesh(tree: _Tree, tip: str) -> Shape | None:
    """The tip link's first collision mesh, or None."""
    return next((sh for sh in tree.pieces(tip, 0, skip=None)[1] if sh.kind == "mesh"), None)


def _tip_sphere(link) -> tuple[float, np.ndarray, object] | None:
    """The first collision sphere of ``link``: (radius, centre in the link frame, element)."""
    for collision in link.collisions:
        geometry = collision.geometry
        if geometry is not None and geometry.sphere is not None:
            origin = np.eye(4) if collision.origin is None else collision.origin
            radius = check_length(geometry.sphere.radius, f"sphere of link {link.name!r}",
                                  optional=False)  # fmt: skip
            return radius, np.asarray(origin, dtype=float)[:3, 3].copy(), collision
    return None


class _MeshLoader:
    """Collision meshes of a URDF, read with trimesh (resolved inside the model's folders,
    scaled by the element's ``scale``), cached by file."""

    def __init__(self, path: Path, root: Path):
        self.path, self.root = path, root
        self.cache: dict[Path, tuple[np.ndarray, np.ndarray]] = {}

    def load(self, mesh, link: str) -> tuple[np.ndarray, np.ndarray]:
        import trimesh

        target = resolve_model_file(mesh.filename, self.path, self.root)
        if target not in self.cache:
            try:
                # force="mesh": a Trimesh, which trimesh's annotation (any Geometry) misses
                loaded = cast(trimesh.Trimesh, trimesh.load(str(target), force="mesh"))
            except Exception as exc:  # trimesh raises many kinds on a bad file
                raise HandImportError(
                    f"collision mesh {mesh.filename!r} of link {link!r} cannot be read: {exc}"
                ) from None
            if len(loaded.vertices) < 4:
                raise HandImportError(
                    f"collision mesh {mesh.filename!r} of link {link!r} has fewer than 4 vertices"
                )
            self.cache[target] = (np.asarray(loaded.vertices, float), np.asarray(loaded.faces, int))
        vertices, faces = self.cache[target]
        scale = 1.0 if mesh.scale is None else np.broadcast_to(np.asarray(mesh.scale, float), (3,))
        return vertices * scale, faces.copy()


def _inertial(link, joint: int) -> Inertial | None:
    inertial = link.inertial
    if inertial is None or inertial.mass is None or not inertial.mass > 0:
        return None
    X = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
    inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia)
    R = X[:3, :3]
    return Inertial(joint, float(inertial.mass), X[:3, 3].copy(), R @ inertia @ R.T)


def _urdf_mimic(tree: _Tree, name: str) -> Mimic | None:
    mimic = tree.joints[name].mimic
    if mimic is None:
        return None
    multiplier = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
    return Mimic(mimic.joint, multiplier, 0.0 if mimic.offset is None else float(mimic.offset))


def _coupled(fingers: Sequence[Finger], tree: _Tree) -> list[Finger]:
    """The fingers with the mimic joints whose leader is on a chain (this finger's or
    another's) coupled to it (followed through leaders that mimic others, to the actuated
    joint)."""
    on_chain = {j.name for f in fingers for j in f.driven_joints}
    return [replace(f, joints=_coupled_joints(f.joints, on_chain, tree)) for f in fingers]


def _coupled_joints(
    joints: tuple[Joint, ...], on_chain: set[str], tree: _Tree
) -> tuple[Joint, ...]:
    """One chain's joints, each mimic joint whose leader is in ``on_chain`` coupled to it."""
    out = []
    for joint in joints:
        mimic = _urdf_mimic(tree, joint.name) if joint.type != "fixed" else None
        seen = {joint.name}
        while mimic is not None and mimic.joint in on_chain and mimic.joint not in seen:
            seen.add(mimic.joint)
            leader = _urdf_mimic(tree, mimic.joint)
            if leader is None:
                break
            mimic = Mimic(
                leader.joint,
                mimic.multiplier * leader.multiplier,
                mimic.multiplier * leader.offset + mimic.offset,
            )
        if mimic is not None and mimic.joint in on_chain and _urdf_mimic(tree, mimic.joint) is None:
            joint = replace(joint, mimic=mimic)
        out.append(joint)
    return tuple(out)


def _mimic_table(tree: _Tree, fingers: Sequence[Finger]) -> dict:
    """``{joint: {"joint": leader, "multiplier": m, "offset": o}}`` for the mimic joints on the
    chains that stay independent variables (leader off the chains, or a cycle of mimics)."""
    table = {}
    for finger in fingers:
        for joint in finger.moving_joints:
            mimic = tree.joints[joint.name].mimic
            if mimic is not None:
                table[joint.name] = {
                    "joint": mimic.joint,
                    "multiplier": 1.0 if mimic.multiplier is None else float(mimic.multiplier),
                    "offset": 0.0 if mimic.offset is None else float(mimic.offset),
                }
    return table


def _description(path: Path, palm: str, tips: Sequence[str], mimic: dict) -> str:
    text = f"Imported from URDF {path.name}: palm link {palm}, fingertip links {', '.join(tips)}."
    if mimic:
        pairs = ", ".join(
            f"{j} = {m['multiplier']:g} {m['joint']} + {m['offset']:g}" for j, m in mimic.items()
        )
        text += (
            " Mimic joints whose leader is not on a finger chain, imported as independent joint "
            f"variables (their coupling is not enforced): {pairs}."
        )
    return text


def _urdf_visuals(tree: _Tree, frames: dict) -> tuple:
    """The ``<visual>`` elements of the links on the chains (``frames``: link -> finger,
    joint), as :class:`~planner.hands.model.Visual`; a visual mesh that cannot be read is
    left out with a warning (pictures only: the hand still imports)."""
    out = []
    for name, entry in frames.items():
        finger, joint = entry["finger"], entry["joint"]
        for visual in tree.links[name].visuals:
            geometry = visual.geometry
            X = np.eye(4) if visual.origin is None else np.asarray(visual.origin, dtype=float)
            piece = _visual_piece(tree, geometry, joint, name, visual.name or "")
            if piece is not None:
                out.append(visual_of(finger, piece, X))
    return tuple(out)


def _visual_piece(tree: _Tree, geometry, joint: int, link: str, label: str):
    """One visual geometry as a Capsule (sphere) or Shape in its element's frame, or None."""
    if geometry is None:
        return None
    if geometry.sphere is not None:
        return Capsule(joint, np.zeros(3), np.zeros(3), float(geometry.sphere.radius))
    if geometry.box is not None:
        half = 0.5 * np.asarray(geometry.box.size, dtype=float)
        return Shape(joint, "box", np.eye(4), half, name=label)
    if geometry.cylinder is not None:
        size = [float(geometry.cylinder.radius), 0.5 * float(geometry.cylinder.length), 0.0]
        return Shape(joint, "cylinder", np.eye(4), np.array(size), name=label)
    if geometry.mesh is None or tree.meshes is None:
        return None
    try:
        vertices, faces = tree.meshes.load(geometry.mesh, link)
    except HandImportError as exc:
        reason = str(exc).replace("collision mesh", "the mesh", 1)  # the loader's wording
        warnings.warn(f"visual of link {link!r} left out: {reason}", stacklevel=4)
        return None
    return Shape(joint, "mesh", np.eye(4), np.ones(3), vertices, faces, name=label)
