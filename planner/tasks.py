r"""Task ellipsoids of Section 3 and the task library.

A task (Section 3, Examples 3-1 and 3-3) is a pair of ellipsoids and a weight:

- the wrench-space ellipsoid :math:`A = c + \{D_A u : |u| \le 1\}` of the wrenches the grasp
  must be able to apply to the object, as in (3.0-1a) and (3.0-2a);
- the twist-space ellipsoid :math:`B = \{D_B u : |u| \le 1\}` of the object twists it must be
  able to produce, as in (3.0-1b) and (3.0-2b);
- the default weight :math:`\gamma \in [0, 1]` of PM = gamma mu_t + (1 - gamma) mu_w (3.1-6).

Wrenches are ordered ``(f_x, f_y, f_z, m_x, m_y, m_z)`` (planar: ``(f_x, f_y, m_z)``) and twists
``(v_x, v_y, v_z, w_x, w_y, w_z)`` (planar: ``(v_x, v_y, w_z)``), in SI units, in the task's body
frame with its origin at the object's centre of mass. Entries live as YAML files in the
``tasks_library`` package; ``tasks_library/README.md`` documents the schema field by field.
Loading is strict: an unknown field, a missing field or a bad value raises :class:`TaskError`
naming the source and the field.
"""

from __future__ import annotations

import functools
import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

from planner.errors import PlannerError
from planner.limits import MAX_ACCELERATION, MAX_TASK_RADIUS, MIN_TASK_RADIUS
from planner.schema import check_fields

__all__ = [
    "DIMENSIONS",
    "FRAMES",
    "STANDARD_GRAVITY",
    "Gravity",
    "Task",
    "TaskError",
    "get_task",
    "load_task_file",
    "task_from_dict",
    "task_library",
]

STANDARD_GRAVITY = 9.81
"""Default gravitational acceleration, m/s^2."""
DIMENSIONS = (3, 6)
"""Allowed task dimensions: 3 (planar) and 6 (spatial)."""
FRAMES = ("mesh_at_com", "principal_axes")
"""Allowed task frames; both put the origin at the object's centre of mass."""
SUFFIXES = (".yaml", ".yml")
"""File suffixes :func:`task_library` reads."""

_ID = re.compile(r"[a-z0-9_]+")
_TOP = "the top level"
_TOP_REQUIRED = ("id", "title", "description", "axes", "wrench", "twist", "gamma", "rationale")
_TOP_OPTIONAL = ("dimension", "frame", "source")
_WRENCH_FIELDS = (("radii",), ("center", "gravity"))
_GRAVITY_FIELDS = (("direction",), ("acceleration",))
_TWIST_FIELDS = (("radii",), ())


class TaskError(PlannerError):
    """A task entry that breaks the schema, or a bad request to a task.

    The message names the source (file or ``<inline>``) and the offending field.
    """


def _read_only(values: Any) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Gravity:
    """The object's weight, which the hand must hold besides the task wrenches.

    Parameters
    ----------
    direction : ndarray, shape (3,) or (2,)
        Unit vector along which gravity acts, in the task frame (2 components for planar tasks).
    acceleration : float
        Gravitational acceleration in m/s^2.
    """

    direction: np.ndarray
    acceleration: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", _read_only(self.direction))
        object.__setattr__(self, "acceleration", float(self.acceleration))

    def to_dict(self) -> dict[str, Any]:
        """The YAML form, ``{"direction": [...], "acceleration": g}``."""
        return {"direction": self.direction.tolist(), "acceleration": self.acceleration}

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Gravity) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash((tuple(self.direction.tolist()), self.acceleration))


@dataclass(frozen=True, eq=False)
class Task:
    r"""A task: a wrench ellipsoid, a twist ellipsoid and a weight gamma (Section 3).

    Build tasks with :func:`task_from_dict` or :func:`load_task_file`, which validate; the
    constructor only converts the arrays to read-only float arrays.

    Attributes
    ----------
    id, title, description : str
        Identifier (``[a-z0-9_]+``, the file stem), a short title and what the task is.
    dimension : int
        3 (planar) or 6 (spatial); the length d of every vector below.
    frame : str
        ``"mesh_at_com"`` or ``"principal_axes"`` (the paper's body frame C_b).
    axes : str
        What each axis of the frame means for this task.
    wrench_radii : ndarray, shape (d,)
        Semi-axes of the wrench ellipsoid, N and N m: ``D_A = diag(wrench_radii)``.
    wrench_center : ndarray, shape (d,)
        The task's own centre c of the wrench ellipsoid, without the weight.
    gravity : Gravity or None
        The weight to add to c; see :meth:`wrench_centre`.
    twist_radii : ndarray, shape (d,)
        Semi-axes of the twist ellipsoid, m/s and rad/s: ``D_B = diag(twist_radii)``.
    gamma : float
        Default weight of PM (3.1-6); > 0.5 motion oriented, < 0.5 stability oriented.
    rationale : str
        Why these numbers.
    source : str or None
        Reference in the paper, if any.
    """

    id: str
    title: str
    description: str
    dimension: int
    frame: str
    axes: str
    wrench_radii: np.ndarray
    wrench_center: np.ndarray
    gravity: Gravity | None
    twist_radii: np.ndarray
    gamma: float
    rationale: str
    source: str | None = None

    def __post_init__(self) -> None:
        for name in ("wrench_radii", "wrench_center", "twist_radii"):
            object.__setattr__(self, name, _read_only(getattr(self, name)))

    def wrench_shape(self) -> np.ndarray:
        r"""The shape matrix :math:`D_A`, so that :math:`A = c + \{D_A u : |u| \le 1\}`.

        The ellipsoid's principal axes are the wrench coordinate axes, as in (3.0-1a), (3.0-2a).

        Returns
        -------
        D_A : ndarray, shape (d, d)
            ``diag(wrench_radii)``.
        """
        return np.diag(self.wrench_radii)

    def twist_shape(self) -> np.ndarray:
        r"""The shape matrix :math:`D_B`, so that :math:`B = \{D_B u : |u| \le 1\}`.

        The ellipsoid's principal axes are the twist coordinate axes, as in (3.0-1b), (3.0-2b).

        Returns
        -------
        D_B : ndarray, shape (d, d)
            ``diag(twist_radii)``.
        """
        return np.diag(self.twist_radii)

    def wrench_centre(self, mass: float | None = None) -> np.ndarray:
        r"""The centre of the wrench ellipsoid, including the weight if the task has one.

        With a gravity term (direction :math:`\hat g`, acceleration g) the hand must also apply
        :math:`-m g \hat g` to hold the object; this is the :math:`c_2` of (3.0-1a). It goes into
        the force rows only: gravity acts at the centre of mass, the frame's origin, so it has
        no moment there.

        Parameters
        ----------
        mass : float, optional
            The object's mass in kg; required when the task has a gravity term.

        Returns
        -------
        c : ndarray, shape (d,)
            ``wrench_center`` plus the weight term.

        Raises
        ------
        TaskError
            If the task has a gravity term and no mass is given, or the mass is not finite
            and positive.
        """
        where = f"task {self.id!r}"
        if mass is not None:
            if not _is_number(mass) or not math.isfinite(mass) or not mass > 0:
                raise TaskError(f"{where}: mass must be a finite number > 0 (kg), got {mass!r}")
            mass = float(mass)
        centre = self.wrench_center.copy()
        if self.gravity is None:
            return centre
        if mass is None:
            raise TaskError(
                f"{where}: the task has a gravity term, so wrench_centre needs the object's "
                "mass (kg)"
            )
        k = self.gravity.direction.shape[0]
        centre[:k] -= mass * self.gravity.acceleration * self.gravity.direction
        return centre

    def to_dict(self) -> dict[str, Any]:
        """The YAML form (plain lists and numbers); :func:`task_from_dict` inverts it."""
        wrench: dict[str, Any] = {
            "radii": self.wrench_radii.tolist(),
            "center": self.wrench_center.tolist(),
        }
        if self.gravity is not None:
            wrench["gravity"] = self.gravity.to_dict()
        data: dict[str, Any] = {
            "id": self.id,
            "title": self.title,
            "description": self.description,
            "dimension": self.dimension,
            "frame": self.frame,
            "axes": self.axes,
            "wrench": wrench,
            "twist": {"radii": self.twist_radii.tolist()},
            "gamma": self.gamma,
            "rationale": self.rationale,
        }
        if self.source is not None:
            data["source"] = self.source
        return data

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Task) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash((self.id, self.gamma, tuple(self.wrench_radii.tolist())))


# --- validation: one helper per kind of field -------------------------------------------------


def _fail(source: str, field: str, message: str) -> TaskError:
    return TaskError(f"{source}: field {field!r}: {message}")


def _describe(value: Any) -> str:
    text = repr(value)
    text = text if len(text) <= 60 else text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _fields(
    value: Any, source: str, field: str, required: tuple[str, ...], optional: tuple[str, ...]
) -> Mapping[str, Any]:
    """Check that ``value`` is a mapping with exactly the allowed keys and all required ones
    (:func:`planner.schema.check_fields`; the type error in this module's own wording)."""
    if not isinstance(value, Mapping):
        raise _fail(source, field, f"expected a mapping, got {_describe(value)}")
    path = "" if field == _TOP else field
    return check_fields(
        value, required + optional, required, where=source, error=TaskError, path=path
    )


def _text(value: Any, source: str, field: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _fail(source, field, f"expected a non-empty string, got {_describe(value)}")
    return value


def _choice(value: Any, source: str, field: str, allowed: tuple[Any, ...]) -> Any:
    if type(value) not in {type(a) for a in allowed} or value not in allowed:
        options = ", ".join(repr(a) for a in allowed)
        raise _fail(source, field, f"expected one of {options}, got {_describe(value)}")
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _hint(value: Any) -> str:
    # YAML 1.1 (PyYAML) reads 1e-3 as a string: say how to write it.
    return " (write exponents with a dot, e.g. 1.0e-3)" if isinstance(value, str) else ""


def _real(
    value: Any, source: str, field: str, check: Callable[[float], bool], allowed: str
) -> float:
    """A finite real number passing ``check``; ``allowed`` says what is allowed."""
    if not _is_number(value) or not math.isfinite(value) or not check(float(value)):
        raise _fail(source, field, f"expected {allowed}, got {_describe(value)}{_hint(value)}")
    return float(value)


def _vector(
    value: Any,
    source: str,
    field: str,
    length: int,
    check: Callable[[float], bool] = lambda x: True,
    allowed: str = "finite numbers",
) -> np.ndarray:
    """A list of ``length`` finite numbers, each passing ``check``."""
    want = f"a list of {length} {allowed}"
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.ndim == 1 else value
    if not isinstance(value, (list, tuple)):
        raise _fail(source, field, f"expected {want}, got {_describe(value)}")
    if len(value) != length:
        raise _fail(source, field, f"expected {want}, got {len(value)} values")
    for i, x in enumerate(value):
        if not _is_number(x) or not math.isfinite(x) or not check(float(x)):
            raise _fail(source, field, f"expected {want}; entry {i} is {_describe(x)}{_hint(x)}")
    return np.array(value, dtype=float)


def _unit(vector: np.ndarray, source: str, field: str) -> np.ndarray:
    """Normalise; idempotent on unit vectors so that :meth:`Task.to_dict` round-trips exactly."""
    norm = float(np.linalg.norm(vector))
    if norm == 0.0:
        raise _fail(source, field, "expected a nonzero direction, got the zero vector")
    return vector if abs(norm - 1.0) <= 4 * np.finfo(float).eps else vector / norm


# --- loading ----------------------------------------------------------------------------------


def task_from_dict(data: Mapping[str, Any], source: str = "<inline>") -> Task:
    r"""Validate a task entry (the YAML schema, as a mapping) and build the :class:`Task`.

    Parameters
    ----------
    data : Mapping
        The entry; see ``tasks_library/README.md`` for the fields.
    source : str
        Where the entry came from, for error messages.

    Returns
    -------
    Task

    Raises
    ------
    TaskError
        On an unknown or missing field or a bad value; the message names ``source`` and the field.
    """
    data = _fields(data, source, _TOP, _TOP_REQUIRED, _TOP_OPTIONAL)
    task_id = _text(data["id"], source, "id")
    if not _ID.fullmatch(task_id):
        raise _fail(source, "id", f"expected [a-z0-9_]+, got {task_id!r}")
    d = _choice(data.get("dimension", 6), source, "dimension", DIMENSIONS)
    positive: dict[str, Any] = {
        "check": lambda x: MIN_TASK_RADIUS <= x <= MAX_TASK_RADIUS,
        "allowed": f"numbers in [{MIN_TASK_RADIUS:g}, {MAX_TASK_RADIUS:g}]",
    }
    bounded: dict[str, Any] = {
        "check": lambda x: abs(x) <= MAX_TASK_RADIUS,
        "allowed": f"numbers at most {MAX_TASK_RADIUS:g} in magnitude",
    }

    wrench = _fields(data["wrench"], source, "wrench", *_WRENCH_FIELDS)
    gravity = None
    if "gravity" in wrench:
        g = _fields(wrench["gravity"], source, "wrench.gravity", *_GRAVITY_FIELDS)
        field = "wrench.gravity.direction"
        direction = _vector(g["direction"], source, field, 3 if d == 6 else 2)
        acceleration = _real(
            g.get("acceleration", STANDARD_GRAVITY),
            source,
            "wrench.gravity.acceleration",
            lambda a: 0 < a <= MAX_ACCELERATION,
            f"a number in (0, {MAX_ACCELERATION:g}] (m/s^2)",
        )
        gravity = Gravity(_unit(direction, source, field), acceleration)
    twist = _fields(data["twist"], source, "twist", *_TWIST_FIELDS)

    return Task(
        id=task_id,
        title=_text(data["title"], source, "title"),
        description=_text(data["description"], source, "description"),
        dimension=d,
        frame=_choice(data.get("frame", FRAMES[0]), source, "frame", FRAMES),
        axes=_text(data["axes"], source, "axes"),
        wrench_radii=_vector(wrench["radii"], source, "wrench.radii", d, **positive),
        wrench_center=_vector(
            wrench.get("center", [0.0] * d), source, "wrench.center", d, **bounded
        ),
        gravity=gravity,
        twist_radii=_vector(twist["radii"], source, "twist.radii", d, **positive),
        gamma=_real(data["gamma"], source, "gamma", lambda x: 0 <= x <= 1, "a number in [0, 1]"),
        rationale=_text(data["rationale"], source, "rationale"),
        source=_text(data["source"], source, "source") if "source" in data else None,
    )


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but a key repeated in one mapping is an error, not 'last wins'."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    pairs = loader.construct_pairs(node, deep=True)
    seen: set[Any] = set()
    for (key, _), (key_node, _) in zip(pairs, node.value, strict=True):
        try:
            duplicate = key in seen
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable key {key!r}", key_node.start_mark
            ) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return dict(pairs)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_task_file(path: Any) -> Task:
    """Load one task file; its ``id`` must equal the file's stem.

    Parameters
    ----------
    path : str, os.PathLike or importlib.resources.abc.Traversable

    Returns
    -------
    Task

    Raises
    ------
    TaskError
        On invalid YAML, a top level that is not a mapping, a schema violation, or an id that
        is not the file stem; the message names the file.
    """
    path = path if hasattr(path, "read_text") else Path(path)
    source = str(path)
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        raise TaskError(f"{source}: invalid YAML: {exc}") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskError(f"{source}: cannot read the file: {exc}") from exc
    if not isinstance(data, Mapping):
        raise TaskError(
            f"{source}: expected a mapping of task fields at the top level, got "
            f"{'an empty document' if data is None else type(data).__name__}"
        )
    task = task_from_dict(data, source)
    stem = path.name.rsplit(".", 1)[0]
    if task.id != stem:
        raise _fail(source, "id", f"must match the file stem {stem!r}, got {task.id!r}")
    return task


def _load_directory(directory: Any) -> dict[str, Task]:
    tasks: dict[str, Task] = {}
    files = sorted(
        (p for p in directory.iterdir() if p.name.endswith(SUFFIXES)), key=lambda p: p.name
    )
    for path in files:
        task = load_task_file(path)
        if task.id in tasks:
            raise TaskError(f"{path}: duplicate task id {task.id!r} in {directory}")
        tasks[task.id] = task
    return dict(sorted(tasks.items()))


@functools.cache
def _builtin_library() -> Mapping[str, Task]:
    return MappingProxyType(_load_directory(resources.files("tasks_library")))


def task_library(directory: Any = None) -> dict[str, Task]:
    """All tasks of a library directory, by id, sorted by id.

    Parameters
    ----------
    directory : str or os.PathLike, optional
        A directory of ``*.yaml`` (or ``*.yml``) task files; default: the ``tasks_library``
        package (read once per process).

    Returns
    -------
    dict of str to Task

    Raises
    ------
    TaskError
        If a file is invalid or two files share an id (``a.yaml`` and ``a.yml``).
    """
    if directory is None:
        return dict(_builtin_library())
    directory = Path(directory)
    if not directory.is_dir():
        raise TaskError(f"{directory}: not a directory of task files")
    return _load_directory(directory)


def get_task(task_id: str) -> Task:
    """The built-in task with this id.

    Raises
    ------
    TaskError
        If there is none; the message lists the available ids.
    """
    library = _builtin_library()
    if task_id not in library:
        raise TaskError(f"unknown task id {task_id!r}; available: {', '.join(library)}")
    return library[task_id]
