r"""Batch planning: a manifest of plan requests run on a local process pool or on Ray, with
results recorded one JSON line per item, resumable.

Manifest (YAML, JSON, or JSON lines; unknown fields are errors)::

    defaults:                 # optional, merged into every item (item fields win)
      hand: three-finger
      options: {candidates: 512, refine: 1}
    items:                    # an explicit list of plan requests ...
      - {mesh: sample:box, task: lift_and_place}
    product:                  # ... and/or a product of lists (meshes x hands x tasks x seeds)
      mesh: [sample:box, sample:mug]
      hand: [three-finger, four-finger]
      task: [lift_and_place, pour]
      seed: [0, 1]            # optional

A JSON-lines manifest is one item per line (no defaults, no product). An item has ``mesh``
(a file, relative paths from the manifest's folder, or ``sample:<name>`` / ``ycb:<id>``),
``hand`` (a built-in or vendor hand's name, or a hand file), ``task`` (a library id or null),
``seed`` and ``options`` (:data:`OPTION_FIELDS`: the fields of :class:`planner.plan.PlanOptions`
that a JSON document can hold, but ``seed``).

Every item gets a **key**: the SHA-256 of its canonical JSON (mesh, hand, task, seed and
options). An item without a seed gets one derived from its key, so a seed never depends on
the order of execution or on the machine: a resumed or redistributed run gives the same
results. The output file holds one JSON line per finished item
``{"key", "item", "ok", "result" | "error", "seconds"}``; each line is written whole and flushed
to disk before the next, so a killed run leaves at most one torn last line, which a resumed
run drops; items whose key is already in the file are skipped. Failures (bad meshes, planner
errors) are recorded as lines with ``ok: false`` and never stop the batch.

Executors: :class:`ProcessExecutor` (a local process pool, the default) and
:class:`RayExecutor` (``ray.init(address=...)``, a local Ray when no address is given). Both
run :func:`run_item` and hand results back to the one loop (:func:`run_batch`) that decides
what to run and records what finished.
"""

from __future__ import annotations

import hashlib
import importlib.util
import itertools
import json
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, fields
from pathlib import Path
from typing import IO, Any

import yaml

from planner.errors import InputError, PlannerError
from planner.options import option_names
from planner.schema import unknown_fields

__all__ = [
    "BatchSummary",
    "ManifestError",
    "ProcessExecutor",
    "RayExecutor",
    "finished_keys",
    "item_key",
    "load_manifest",
    "run_batch",
    "run_item",
]

ITEM_FIELDS = ("mesh", "hand", "task", "seed", "options")
TOP_FIELDS = ("defaults", "items", "product")
PRODUCT_FIELDS = ("mesh", "hand", "task", "seed")
DEFAULT_HAND = "three-finger"
OPTION_FIELDS = tuple(name for name in option_names() if name not in ITEM_FIELDS)
"""The options an item may set: the option table's (:func:`planner.options.option_specs`) but
``seed``, which is the item's own field."""
SEED_MODULUS = 2**31
"""Derived seeds lie in [0, SEED_MODULUS)."""


class ManifestError(PlannerError):
    """A manifest that cannot be used; the message names the source and the field."""


# --------------------------------------------------------------------------------------------
# manifests
# --------------------------------------------------------------------------------------------


def _fail(source: str, where: str, message: str) -> ManifestError:
    return ManifestError(f"{source}: {where}: {message}")


def _only(value: dict, fields: tuple[str, ...], source: str, where: str, at: str = "") -> None:
    """Refuse the unknown fields of a manifest mapping, all named
    (:func:`planner.schema.unknown_fields`)."""
    unknown = sorted(unknown_fields(value, fields))
    if unknown:
        raise _fail(source, where, f"{at}unknown field(s) {unknown}; allowed: {list(fields)}")


def _check_item(item: Any, source: str, where: str, base: Path | None) -> dict[str, Any]:
    if not isinstance(item, dict):
        raise _fail(source, where, f"expected a mapping, got {type(item).__name__}")
    _only(item, ITEM_FIELDS, source, where)
    if "mesh" not in item:
        raise _fail(source, where, "field 'mesh' is required")
    mesh = item["mesh"]
    if not isinstance(mesh, str) or not mesh:
        raise _fail(source, where, f"mesh: expected a non-empty string, got {mesh!r}")
    if base is not None and ":" not in mesh.split("/")[0] and not Path(mesh).is_absolute():
        mesh = str((base / mesh).resolve())
    hand = item.get("hand", DEFAULT_HAND)
    if not isinstance(hand, str) or not hand:
        raise _fail(source, where, f"hand: expected a non-empty string, got {hand!r}")
    task = item.get("task")
    if task is not None and not isinstance(task, str):
        raise _fail(source, where, f"task: expected a task id or null, got {task!r}")
    seed = item.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise _fail(source, where, f"seed: expected an integer >= 0, got {seed!r}")
    options = item.get("options") or {}
    if not isinstance(options, dict):
        raise _fail(source, where, f"options: expected a mapping, got {type(options).__name__}")
    _only(options, OPTION_FIELDS, source, where, "options: ")
    out: dict[str, Any] = {
        "mesh": mesh,
        "hand": hand,
        "task": task,
        "options": dict(sorted(options.items())),
    }
    out["seed"] = seed if seed is not None else derived_seed(out)
    return out


def _merged(defaults: dict, item: dict) -> dict:
    out = {**defaults, **item}
    if "options" in defaults or "options" in item:
        out["options"] = {**(defaults.get("options") or {}), **(item.get("options") or {})}
    return out


def _product(product: Any, source: str) -> list[dict]:
    if not isinstance(product, dict):
        raise _fail(source, "product", f"expected a mapping of lists, got {type(product).__name__}")
    _only(product, PRODUCT_FIELDS, source, "product")
    if "mesh" not in product:
        raise _fail(source, "product", "field 'mesh' is required")
    axes = []
    for name in PRODUCT_FIELDS:
        if name not in product:
            continue
        values = product[name]
        if not isinstance(values, list) or not values:
            raise _fail(source, f"product.{name}", "expected a non-empty list")
        axes.append([(name, v) for v in values])
    return [dict(combo) for combo in itertools.product(*axes)]


def load_manifest(source: str | os.PathLike | dict | list) -> list[dict[str, Any]]:
    """The items of a manifest (module docstring), resolved and keyed.

    Parameters
    ----------
    source : path, or an already parsed mapping (or list of items)

    Returns
    -------
    items : list of dict
        Each with ``mesh``, ``hand``, ``task``, ``seed``, ``options`` and ``key``, in manifest
        order (explicit items first, then the product in row-major order).

    Raises
    ------
    ManifestError
        Unreadable file, bad syntax, unknown or missing fields, bad values, duplicate items.
    """
    base = None
    if isinstance(source, dict | list):
        label, data = "<manifest>", source
    else:
        path = Path(source)
        label, base = str(path), path.resolve().parent
        try:
            text = path.read_text()
        except OSError as error:
            raise ManifestError(f"{label}: cannot read: {error.strerror}") from None
        data = _parse(text, label, path.suffix.lower())
    if isinstance(data, list):
        data = {"items": data}
    if not isinstance(data, dict):
        raise _fail(label, "the top level", "expected a mapping with 'items' and/or 'product'")
    _only(data, TOP_FIELDS, label, "the top level")
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise _fail(label, "defaults", "expected a mapping")
    raw = list(data.get("items") or [])
    if "product" in data:
        raw += _product(data["product"], label)
    if not raw:
        raise _fail(label, "the top level", "no items: give 'items' or 'product'")
    items: list[dict[str, Any]] = []
    seen: dict[str, int] = {}
    for i, item in enumerate(raw):
        where = f"item {i}"
        resolved = _check_item(
            _merged(defaults, item) if isinstance(item, dict) else item, label, where, base
        )
        resolved["key"] = item_key(resolved)
        if resolved["key"] in seen:
            raise _fail(label, where, f"duplicates item {seen[resolved['key']]}")
        seen[resolved["key"]] = i
        items.append(resolved)
    return items


def _parse(text: str, label: str, suffix: str) -> Any:
    try:
        if suffix == ".jsonl":
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        if suffix == ".json":
            return json.loads(text)
        return yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as error:
        raise ManifestError(f"{label}: cannot parse: {error}") from None


def _canonical(item: dict) -> str:
    core = {name: item.get(name) for name in ITEM_FIELDS}
    return json.dumps(core, sort_keys=True, separators=(",", ":"))


def derived_seed(item: dict) -> int:
    """The seed of an item that gives none: from the SHA-256 of its other fields."""
    core = {name: item.get(name) for name in ("mesh", "hand", "task", "options")}
    digest = hashlib.sha256(json.dumps(core, sort_keys=True).encode()).digest()
    return int.from_bytes(digest[:8], "big") % SEED_MODULUS


def item_key(item: dict) -> str:
    """The item's key: SHA-256 (hex, 24 characters) of its canonical JSON."""
    return hashlib.sha256(_canonical(item).encode()).hexdigest()[:24]


# --------------------------------------------------------------------------------------------
# one item
# --------------------------------------------------------------------------------------------


def run_item(item: dict) -> dict[str, Any]:
    """Plan one item; never raises: errors come back as ``{"ok": False, "error": ...}``.

    Returns
    -------
    dict
        ``key``, ``item`` (without the key), ``ok``, ``result`` (``PlanResult.to_dict()``) and
        ``held`` (with the ``verify`` option: whether the returned grasp held in MuJoCo, else
        None) or ``error`` (``{"type", "message"}``), ``seconds``.
    """
    from planner.plan import PlanOptions, plan

    start = time.perf_counter()
    record: dict[str, Any] = {"key": item["key"], "item": {k: item[k] for k in ITEM_FIELDS}}
    try:
        options = PlanOptions(seed=item["seed"], **item["options"])
        result = plan(item["mesh"], item["hand"], item["task"], options)
        verified = result.verification
        record |= {
            "ok": True,
            "result": result.to_dict(),
            "held": None if verified is None else bool(verified["held"]),
        }
    except Exception as error:  # every failure is recorded, none stops the batch
        record |= {"ok": False, "error": {"type": type(error).__name__, "message": str(error)}}
    record["seconds"] = time.perf_counter() - start
    return record


# --------------------------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------------------------


NUMERICS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-count variables of the BLAS/OpenMP libraries: one thread per worker, since the
workers are the parallelism."""


class ProcessExecutor:
    """A local pool of ``workers`` processes (spawned, one BLAS thread each).

    ``initializer`` runs in each worker before its first item (the service makes its
    workers ignore Ctrl-C this way).
    """

    name = "process"

    def __init__(self, workers: int | None = None, initializer: Callable[[], None] | None = None):
        self.workers = workers or os.cpu_count() or 1
        if self.workers < 1:
            raise InputError(f"workers: expected an integer >= 1, got {workers!r}")
        self.initializer = initializer
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> ProcessExecutor:
        import multiprocessing

        self._pool = ProcessPoolExecutor(
            self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=self.initializer,
        )
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def submit(self, item: dict) -> Future:
        # workers are spawned on demand, at a submit: they inherit the environment then
        saved = {k: os.environ.get(k) for k in NUMERICS}
        for k in NUMERICS:
            os.environ.setdefault(k, "1")
        assert self._pool is not None, "submit inside the executor's with block"
        try:
            return self._pool.submit(run_item, item)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def terminate(self) -> None:
        """Kill the worker processes (a stop that cannot wait): the items running are lost,
        unrecorded, and run again by the next resume."""
        processes = getattr(self._pool, "_processes", None) or {}
        for process in list(processes.values()):
            try:
                process.terminate()
            except (OSError, ValueError):  # already gone
                pass

    def wait_any(self, pending: set) -> tuple[set, set]:
        return wait(pending, return_when=FIRST_COMPLETED)

    @staticmethod
    def result(handle: Future) -> dict:
        return handle.result()


RAY_MISSING = "--ray needs Ray: pip install 'grasp-planner[ray]' (or pip install ray)"


class RayExecutor:
    """Ray: ``ray.init(address=address)``; a local Ray with ``workers`` CPUs when no address
    is given. Each item is one Ray task running :func:`run_item` (the meshes must be
    readable on the nodes: ``sample:``/``ycb:`` references are, files must be on shared
    storage)."""

    name = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None):
        if importlib.util.find_spec("ray") is None:  # said at once, before any progress shows
            raise InputError(RAY_MISSING)
        self.address, self.workers = address, workers
        self._started = False

    def __enter__(self) -> RayExecutor:
        try:
            import ray
        except ImportError:
            raise InputError(RAY_MISSING) from None
        self._ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if self.address:
                kwargs["address"] = self.address
            elif self.workers:
                kwargs["num_cpus"] = self.workers
            env = {k: "1" for k in NUMERICS}
            ray.init(runtime_env={"env_vars": env}, **kwargs)
            self._started = True
        self._remote = ray.remote(run_item)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._started:
            self._ray.shutdown()

    def submit(self, item: dict) -> Any:  # a Ray ObjectRef
        return self._remote.remote(item)

    def wait_any(self, pending: set) -> tuple[set, set]:
        done, rest = self._ray.wait(list(pending), num_returns=1)
        return set(done), set(rest)

    def result(self, handle: Any) -> dict:
        return self._ray.get(handle)


# --------------------------------------------------------------------------------------------
# the loop
# --------------------------------------------------------------------------------------------


def finished_keys(out: Path) -> set[str]:
    """Keys recorded in an output file; a torn last line (a killed run) is cut off."""
    if not out.exists():
        return set()
    keys, good = set(), 0
    with out.open("rb") as handle:
        for line in handle:
            if not line.endswith(b"\n"):
                break
            try:
                keys.add(json.loads(line)["key"])
            except (json.JSONDecodeError, KeyError, TypeError):
                break
            good += len(line)
    if good != out.stat().st_size:
        with out.open("r+b") as handle:
            handle.truncate(good)
    return keys


@dataclass
class BatchSummary:
    """What :func:`run_batch` did."""

    total: int
    skipped: int
    done: int
    failed: int
    seconds: float
    held: int = 0
    """Items planned with ``verify`` whose grasp held in MuJoCo."""

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def run_batch(
    items: list[dict],
    out: str | os.PathLike | None,
    executor: ProcessExecutor | RayExecutor | None = None,
    *,
    progress: Callable[[int, int, dict], None] | None = None,
    in_flight: int | None = None,
    should_stop: Callable[[], bool] | None = None,
    record: Callable[[dict], None] | None = None,
    skip: set[str] | None = None,
) -> BatchSummary:
    """Run the items not yet in ``out`` and append one JSON line per finished item.

    Parameters
    ----------
    items : list of dict, from :func:`load_manifest`
    out : path of the JSON-lines output (created, or resumed)
    executor : ProcessExecutor or RayExecutor, default a process pool on every CPU
    progress : callable(finished, total, record), optional
        Called after each item is recorded.
    in_flight : int, optional
        Items submitted at once (default twice the workers).
    should_stop : callable() -> bool, optional
        Polled between items: True stops submitting (a cancel); running items finish and are
        recorded.
    record : callable(record), optional
        Replaces the JSON-lines file (then ``out`` may be None): the service records into its
        store through this.
    skip : set of str, optional
        Keys already recorded elsewhere (with ``record``), skipped as if in ``out``.
    """
    start = time.perf_counter()
    path = None
    if record is None:
        assert out is not None, "out is needed without record"
        path = Path(out)
        done_keys = finished_keys(path)
    else:
        done_keys = set(skip or ())
    todo: Iterator[dict] = iter([i for i in items if i["key"] not in done_keys])
    skipped = sum(1 for i in items if i["key"] in done_keys)
    summary = BatchSummary(len(items), skipped, 0, 0, 0.0)
    executor = ProcessExecutor() if executor is None else executor
    with executor as ex:
        limit = in_flight or 2 * max(getattr(ex, "workers", None) or os.cpu_count() or 1, 1)
        handle = None if path is None else path.open("a", encoding="utf-8")
        try:
            pending: set = set()
            _fill(ex, todo, pending, limit, should_stop)
            while pending:
                finished, pending = ex.wait_any(pending)
                for h in finished:
                    line = ex.result(h)
                    if record is not None:
                        record(line)
                    else:
                        assert handle is not None  # opened when there is no record
                        _write(handle, line)
                    summary.done += 1
                    summary.failed += 0 if line["ok"] else 1
                    summary.held += 1 if line.get("held") else 0
                    if progress is not None:
                        progress(skipped + summary.done, len(items), line)
                _fill(ex, todo, pending, limit, should_stop)
        finally:
            if handle is not None:
                handle.close()
    summary.seconds = time.perf_counter() - start
    return summary


def _fill(
    ex: ProcessExecutor | RayExecutor,
    todo: Iterator[dict],
    pending: set,
    limit: int,
    should_stop: Callable[[], bool] | None,
) -> None:
    while len(pending) < limit:
        if should_stop is not None and should_stop():
            return
        item = next(todo, None)
        if item is None:
            return
        pending.add(ex.submit(item))


def _write(handle: IO[str], line: dict) -> None:
    """One whole line, flushed and synced before the next (so a kill tears at most one)."""
    handle.write(json.dumps(line, allow_nan=False, separators=(",", ":")) + "\n")
    handle.flush()
    os.fsync(handle.fileno())
