"""Plans run: ``planner.plan.plan`` of a resolved request (:class:`api.plan_requests.PlanInputs`),
at once and stored done (:func:`make_plan`, ``POST /v1/plans?wait=true``) or in the plan pool
after it was stored queued (:func:`run_plan`: running with its latest progress, then done,
failed or cancelled). :class:`ProgressWriter` is a plan's progress callback: it writes the
latest report to the store and raises :class:`PlanCancelled` once the plan is cancelled
(:data:`CANCELLED` in this process, the store's status across processes), which ends the plan.

The plans a process runs are marked with its owner id, alive while the owner's lock is held
(:func:`claim_owner`, :func:`release_owner`); those of a process that is gone are failed at the
next startup (:func:`fail_orphaned_plans`), and the settings ``max_plans`` and
``plan_retention_days`` prune the finished ones (:func:`prune_plans`)."""

from __future__ import annotations

import logging
import math
import time
import uuid
from pathlib import Path
from typing import Any

from api.errors import is_client_error, problem_of
from api.models.plans import PlanRequest
from api.plan_requests import PlanInputs, prepare_plan
from api.settings import Settings
from api.store import Store, try_lock
from planner.plan import Progress, plan

__all__ = [
    "CANCELLED",
    "PROGRESS_INTERVAL",
    "QUEUED",
    "RESTARTED",
    "PlanCancelled",
    "ProgressWriter",
    "claim_owner",
    "done_record",
    "fail_orphaned_plans",
    "make_plan",
    "owner_lock_path",
    "prune_plans",
    "release_owner",
    "run_plan",
    "run_planner",
]

log = logging.getLogger("api")


def run_planner(inputs: PlanInputs, progress: Progress | None = None) -> dict[str, Any]:
    """``planner.plan.plan(...).to_dict()`` of the inputs, naming the mesh as requested."""
    result = plan(inputs.obj, inputs.hand, inputs.task, inputs.options, progress=progress)
    data = result.to_dict()
    # the planner names the source of its cached object model, which is the first mesh of
    # the same geometry it prepared (an upload of sample:box's STL reports "sample:box")
    data["mesh"] = inputs.data["mesh"]
    return data


def done_record(plan_id: str, request: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    """The full record of a done plan, as ``GET /v1/plans/{id}`` answers it."""
    return {"id": plan_id, "status": "done", "request": request, **result}


def make_plan(
    store: Store, settings: Settings, request: PlanRequest, mesh_content: bytes | None = None
) -> dict[str, Any]:
    """Resolve, plan, store (``?wait=true``, in the plan pool); the stored record."""
    inputs = prepare_plan(store, settings, request, mesh_content)
    result = run_planner(inputs)
    plan_id = uuid.uuid4().hex
    store.put_plan(plan_id, inputs.data, result)
    prune_plans(store, settings)
    return done_record(plan_id, inputs.data, result)


QUEUED = {"stage": "queued", "done": 0, "total": 0, "elapsed_s": 0.0}
"""The progress of a plan waiting for the plan pool."""
PROGRESS_INTERVAL = 0.25
"""Seconds between two progress writes of a plan at least (a new stage is written at once)."""
RESTARTED = {
    "type": "about:blank",
    "title": "Service Unavailable",
    "status": 503,
    "detail": "the service restarted before the plan finished; post it again",
}
"""The error of a plan left queued or running by a process that is gone."""


class PlanCancelled(Exception):
    """Raised by a plan's progress callback once the plan is cancelled: it ends
    ``planner.plan.plan``, which does not catch what its callback raises."""


CANCELLED: set[str] = set()
"""The plans this process was asked to cancel and may still be running (the fast path of
:class:`ProgressWriter`; the store's status is the truth across processes)."""


class ProgressWriter:
    """The progress callback of one plan: keeps the latest report and writes it to the store
    when its stage is new or ``interval`` seconds have passed since the last write (the final
    report is stored with the result, so none is lost). A failing write (the store closed or
    full) raises, which ends the plan (``planner.plan.plan`` does not catch it). A cancelled
    plan (:data:`CANCELLED`, or a write the store refuses because the plan is no longer
    running) raises :class:`PlanCancelled`.

    Parameters
    ----------
    store, plan_id
        Where the plan is kept.
    interval
        Seconds between writes at least.
    clock
        Monotonic seconds (a test's fake clock).
    """

    def __init__(
        self, store: Store, plan_id: str, interval: float = PROGRESS_INTERVAL, clock=time.monotonic
    ):
        self.store, self.plan_id, self.interval, self.clock = store, plan_id, interval, clock
        self.latest: dict[str, Any] | None = None
        self.writes = 0
        self._stage: str | None = None
        self._written = -math.inf

    def __call__(self, progress: dict[str, Any]) -> None:
        if self.plan_id in CANCELLED:
            raise PlanCancelled(self.plan_id)
        self.latest = dict(progress)
        now = self.clock()
        if progress["stage"] != self._stage or now - self._written >= self.interval:
            if not self.store.set_plan_progress(self.plan_id, self.latest):
                raise PlanCancelled(self.plan_id)  # not running: cancelled by another process
            self._stage, self._written = progress["stage"], now
            self.writes += 1


def run_plan(store: Store, settings: Settings, plan_id: str, inputs: PlanInputs) -> str:
    """In the plan pool: queued -> running -> done (its result) or failed (the problem a
    synchronous call would have answered; an unexpected error is logged as 500). The final
    status, ``"cancelled"`` (before it started, or at a progress report), or ``"gone"`` when
    the plan was no longer queued (failed by a restart) or could not be recorded (the store
    closed under it)."""
    try:
        if not store.start_plan(plan_id):
            return "cancelled" if store.plan_status(plan_id) == "cancelled" else "gone"
        writer = ProgressWriter(store, plan_id)
        try:
            result = run_planner(inputs, writer)
        except PlanCancelled:  # the store says cancelled already
            log.info("plan %s: cancelled at %s", plan_id, writer.latest)
            return "cancelled"
        except Exception as error:  # recorded as the plan's error
            if store.closed:
                raise  # the service stopped under the plan (its progress could not be written)
            if not is_client_error(error):  # a bug: its problem says only INTERNAL
                log.exception("plan %s: unexpected error", plan_id)
            store.fail_plan(plan_id, problem_of(error), writer.latest)
            return "failed"
        prune_plans(store, settings)  # first: a plan seen done has pruned the others
        if not store.finish_plan(plan_id, result, writer.latest):  # cancelled after its last report
            return "cancelled"
        return "done"
    except Exception:  # the store itself: nothing can record it; the next startup fails it
        if store.closed:  # the service stopped under a running plan
            log.warning("plan %s: the service stopped before it finished", plan_id)
        else:
            log.exception("plan %s: could not be recorded", plan_id)
        return "gone"
    finally:
        CANCELLED.discard(plan_id)


def owner_lock_path(store: Store, owner: str) -> Path:
    """The file whose flock says the process that runs ``owner``'s plans is alive."""
    return store.directory / "plan-owners" / f"{owner}.lock"


def _lock_owner(store: Store, owner: str) -> Any:
    """The owner's lock, open and held; None when another open file holds it."""
    path = owner_lock_path(store, owner)
    path.parent.mkdir(parents=True, exist_ok=True)
    return try_lock(path)


def claim_owner(store: Store) -> tuple[str, Any]:
    """A new owner id for this process's plans and the open lock that keeps it alive."""
    owner = uuid.uuid4().hex
    return owner, _lock_owner(store, owner)


def release_owner(store: Store, owner: str, lock: Any) -> None:
    """Close the owner's lock and remove its file (its plans are orphans from now on)."""
    if lock is not None:
        lock.close()
    owner_lock_path(store, owner).unlink(missing_ok=True)


def fail_orphaned_plans(store: Store) -> int:
    """Fail the plans left queued or running by a process that is gone (its owner lock is
    free), with :data:`RESTARTED`; the plans of a live process sharing the store are kept.
    The number failed."""
    failed = 0
    for owner in store.unfinished_plan_owners():
        lock = None if owner is None else _lock_owner(store, owner)
        if owner is not None and lock is None:  # held: its process still runs them
            continue
        failed += store.fail_plans_of(owner, RESTARTED)
        if owner is not None:
            release_owner(store, owner, lock)
    return failed


def prune_plans(store: Store, settings: Settings) -> int:
    """Delete the stored plans beyond ``max_plans`` and older than ``plan_retention_days``
    (after each stored plan and at startup); the number deleted."""
    if settings.max_plans is None and settings.plan_retention_days is None:
        return 0
    return store.prune_plans(settings.max_plans, settings.plan_retention_days)
