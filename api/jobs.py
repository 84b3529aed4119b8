"""Jobs: a ``planner.batch`` manifest run by the service, one result per item in the store.

:func:`resolve_manifest` checks a manifest up front (``load_manifest``, then every option and,
by :mod:`api.resolve`, every reference) and turns uploaded meshes and hands into files the
service writes under its storage directory (``meshes/<id>.<format>``, ``job-hands/<id>.json``);
a path from the client is refused, so a job reads no file the client names.

:class:`JobRunner` is one background thread of the service process. It takes the jobs that are
queued or running (left running by a stopped or killed server), oldest first, and runs each
with ``run_batch(items, None, executor, record=..., skip=..., should_stop=...)``: ``record``
inserts the item's line into ``job_results`` (primary key ``(job_id, key)``, INSERT OR IGNORE)
in its own transaction, ``skip`` is the set of keys already stored for the job, ``should_stop``
is true once the job is cancelled or the service stops. Items that were running when the
server died are simply run again after the restart: their key is not stored, and a key that
is stored is never run or recorded again.

Only one process per storage directory runs jobs: the runner holds an exclusive ``flock`` on
``<storage>/jobs.lock`` (released by the kernel when the process dies), so a service run with
several uvicorn processes runs each job once.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from typing import Any

from pydantic import ValidationError

from api.errors import PayloadTooLarge
from api.models.options import JobOptionsModel
from api.resolve import in_options, job_error, job_hand, job_mesh, job_task, resolve_hand
from api.settings import Settings
from api.store import Store, try_lock
from planner.batch import ManifestError, ProcessExecutor, load_manifest, run_batch
from planner.errors import InputError
from planner.hands.model import Hand
from planner.plan import PlanOptions, check_inputs
from planner.tasks import get_task

__all__ = ["JobRunner", "ServiceProcessExecutor", "job_view", "resolve_manifest"]

log = logging.getLogger("api.jobs")

MAX_SEED = 2**63 - 1
POLL_SECONDS = 1.0
"""How often an idle runner looks for jobs (a POST wakes it at once)."""
STOP_SECONDS = 10.0
"""How long the app's shutdown waits for the items that are running to be recorded; then
their worker processes are terminated (the items run again when the job is resumed)."""


# --------------------------------------------------------------------------------------------
# manifests -> resolved items
# --------------------------------------------------------------------------------------------


def _count(manifest: dict[str, Any]) -> int:
    """Items the manifest expands to, counted without expanding it (a product can be huge)."""
    count = len(manifest.get("items") or [])
    product = manifest.get("product")
    if isinstance(product, dict) and product:
        size = 1
        for values in product.values():
            size *= len(values) if isinstance(values, list) else 1
        count += size
    return count


def _check_options(options: dict[str, Any], settings: Settings, where: str) -> None:
    try:
        checked = JobOptionsModel.model_validate(options)
    except ValidationError as error:
        first = error.errors()[0]
        field = ".".join(str(p) for p in first.get("loc", ()))
        raise job_error(where, f"options.{field}: {first.get('msg', 'invalid')}") from None
    if checked.time_budget > settings.max_plan_seconds:
        raise job_error(
            where,
            f"options.time_budget: at most {settings.max_plan_seconds:g} s on this server "
            f"(GRASP_PLANNER_MAX_PLAN_SECONDS), got {checked.time_budget:g}",
        )
    if checked.candidates > settings.max_plan_candidates:
        raise job_error(
            where,
            f"options.candidates: at most {settings.max_plan_candidates} on this server "
            f"(GRASP_PLANNER_MAX_PLAN_CANDIDATES), got {checked.candidates}",
        )


def _check_inputs(store: Store, item: dict[str, Any], hands: dict[str, Hand], where: str) -> None:
    """What :func:`planner.plan.check_inputs` refuses (fingers the hand does not have, a hand
    without link geometry, a task of the wrong dimension), refused now rather than as an
    error line per item; ``item`` still names the client's references, ``hands`` caches the
    hands loaded for them."""
    reference = item["hand"]
    if reference not in hands:
        hands[reference] = resolve_hand(store, reference)
    task = None if item["task"] is None else get_task(item["task"])
    try:
        check_inputs(hands[reference], task, PlanOptions(**item["options"]), mesh=True)
    except InputError as exc:
        raise job_error(where, str(in_options(exc))) from None


def resolve_manifest(
    manifest: dict[str, Any], store: Store, settings: Settings
) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """The items of a manifest, checked and ready to run, and the map of the server paths
    they use (uploaded meshes and hands) back to the client's references.

    Keys and derived seeds are those of ``load_manifest(manifest)`` (of the references, not
    the server paths), so they do not depend on the storage directory.

    Raises
    ------
    ManifestError
        The first problem, as ``item <i>: <field>: <message>`` (422).
    PayloadTooLarge
        More items than ``max_job_items`` (413).
    """
    limit = settings.max_job_items
    count = _count(manifest)
    if count > limit:
        raise PayloadTooLarge(
            f"the manifest has {count} items; at most {limit} per job on this server "
            "(GRASP_PLANNER_MAX_JOB_ITEMS)"
        )
    try:
        items = load_manifest(manifest)
    except ManifestError as error:
        raise ManifestError(str(error).removeprefix("<manifest>: ")) from None
    if len(items) > limit:  # pragma: no cover - _count is exact
        raise PayloadTooLarge(f"the manifest has {len(items)} items; at most {limit} per job")
    refs: dict[str, str] = {}
    hands: dict[str, Hand] = {}
    for i, item in enumerate(items):
        where = f"item {i}"
        mesh = job_mesh(store, item["mesh"], where)
        hand = job_hand(store, item["hand"], where)
        job_task(store, item["task"], where)
        if item["seed"] > MAX_SEED:
            raise job_error(where, f"seed: at most 2**63 - 1, got {item['seed']}")
        _check_options(item["options"], settings, where)
        _check_inputs(store, item, hands, where)
        if mesh is not None:
            refs[str(mesh)] = item["mesh"]
            item["mesh"] = str(mesh)
        if hand is not None:
            refs[str(hand)] = item["hand"]
            item["hand"] = str(hand)
    return items, refs


def public_line(line: dict[str, Any], refs: dict[str, str]) -> dict[str, Any]:
    """A ``run_item`` line as the client sees it: its references instead of server paths, and
    the result's ``mesh`` the item's reference (as ``POST /v1/plans`` gives it)."""
    item = dict(line["item"])
    for field in ("mesh", "hand"):
        item[field] = refs.get(item[field], item[field])
    out = {**line, "item": item}
    result = line.get("result")
    if isinstance(result, dict) and "mesh" in result:
        out["result"] = {**result, "mesh": item["mesh"]}
    return out


def job_view(row: dict[str, Any], now: float | None = None) -> dict[str, Any]:
    """A job's row (:meth:`Store.get_job`) as the API gives it, with progress, rate and ETA."""
    now = time.time() if now is None else now
    total, done, state = row["total"], row["done"], row["state"]
    rate = eta = None
    if row["resumed"] is not None and state != "queued":
        end = row["finished"] if row["finished"] is not None else now
        elapsed = end - row["resumed"]
        recorded = done - row["resumed_done"]
        if recorded > 0 and elapsed > 0:
            rate = recorded / elapsed
    if state == "done":
        eta = 0.0
    elif state == "running" and rate:
        eta = (total - done) / rate
    return {
        "id": row["id"],
        "state": state,
        "total": total,
        "done": done,
        "failed": row["failed"],
        "found": row["found"],
        "progress": done / total if total else 1.0,
        "rate": rate,
        "eta_seconds": eta,
        "created": row["created"],
        "started": row["started"],
        "finished": row["finished"],
        "error": row["error"],
    }


# --------------------------------------------------------------------------------------------
# the runner
# --------------------------------------------------------------------------------------------


def _worker_init() -> None:
    """In each worker process: a Ctrl-C of the server is the server's to handle (it lets the
    running items finish); a worker must not die of it and break the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def ServiceProcessExecutor(workers: int) -> ProcessExecutor:
    """``planner.batch.ProcessExecutor`` whose workers ignore SIGINT (:func:`_worker_init`)."""
    return ProcessExecutor(workers, initializer=_worker_init)


class JobRunner:
    """The one thread that runs jobs (module docstring)."""

    def __init__(self, store: Store, settings: Settings):
        self.store = store
        self.settings = settings
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._executor: ProcessExecutor | None = None
        self.current: str | None = None
        """The id of the job being run, if any."""

    def start(self) -> None:
        if self.alive:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._main, name="grasp-jobs", daemon=True)
        self._thread.start()

    def wake(self) -> None:
        """Look for jobs now (a job was created)."""
        self._wake.set()

    def stop(self, timeout: float = STOP_SECONDS) -> None:
        """Stop taking items; wait for the running ones to be recorded. The job stays running
        and is resumed at the next start."""
        self._stop.set()
        self._wake.set()
        if self._thread is None:
            return
        self._thread.join(timeout)
        executor = self._executor
        if self._thread.is_alive() and executor is not None:
            log.warning("stopping: terminating the items still running (they are run again)")
            executor.terminate()
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _main(self) -> None:
        lock = None
        try:
            while not self._stop.is_set():
                try:
                    if lock is None:
                        lock = try_lock(self.store.directory / "jobs.lock")
                        if lock is None:  # another process of this service runs the jobs
                            self._stop.wait(POLL_SECONDS)
                            continue
                        # cancelled while a killed server ran them: nothing runs them any more
                        self.store.settle_cancelled()
                    job_id = self.store.next_job()
                    if job_id is None:
                        self._wake.wait(POLL_SECONDS)
                        self._wake.clear()
                        continue
                    self._run_orjob_error(job_id)
                except Exception:  # the store itself (e.g. closed, disk full): try again later
                    log.exception("the job runner cannot reach the store")
                    self._stop.wait(POLL_SECONDS)
        finally:
            if lock is not None:
                lock.close()

    def _run_orjob_error(self, job_id: str) -> None:
        try:
            self._run(job_id)
        except Exception as error:  # the runner failed, not an item
            if self._stop.is_set():  # its pool was terminated: resumed at the next start
                log.info("job %s: stopped with the service", job_id)
                return
            log.exception("job %s: the runner failed", job_id)
            self.store.finish_job(job_id, "failed", f"{type(error).__name__}: {error}")
            self.store.settle_cancelled(job_id)

    def _run(self, job_id: str) -> None:
        if not self.store.start_job(job_id):
            return  # cancelled meanwhile
        self.current = job_id
        try:
            items, refs = self.store.job_items(job_id)
            skip = self.store.result_keys(job_id)
            store = self.store

            def should_stop() -> bool:
                return self._stop.is_set() or store.job_state(job_id) != "running"

            def record(line: dict[str, Any]) -> None:
                store.put_result(job_id, public_line(line, refs))

            if len(skip) < len(items):
                self._executor = ServiceProcessExecutor(self.settings.job_workers)
                run_batch(
                    items,
                    None,
                    self._executor,
                    record=record,
                    skip=skip,
                    should_stop=should_stop,
                )
        finally:
            self.current = None
            self._executor = None
        state = store.job_state(job_id)
        if state == "cancelled":
            store.settle_cancelled(job_id)
        elif state == "running":
            recorded = len(store.result_keys(job_id))
            if recorded >= len(items):
                store.finish_job(job_id, "done")
            elif not self._stop.is_set():
                store.finish_job(
                    job_id, "failed", f"the batch ended with {recorded} of {len(items)} items"
                )
            # else: the service is stopping; the job stays running and is resumed
