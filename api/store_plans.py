"""The store's plans (:class:`api.store.Store`): the ``plans`` table, the request, the result
and, once asked for, the rendered PNG and GLB of the best grasp.

A plan is a resource with a status (:data:`PLAN_STATES`): ``queued`` when ``POST /v1/plans``
accepts it, ``running`` in the plan pool (with its latest ``progress``), then ``done`` (its
result), ``failed`` (its ``error``, the problem a synchronous call would have answered) or
``cancelled`` (``DELETE /v1/plans/{id}`` while it was queued or running; :meth:`Store.cancel_plan`:
the status is a text column, so that state needed no schema step). The
process that runs a plan names itself its ``owner``; a plan whose owner is gone is failed at
the next startup (:func:`api.plan_runner.fail_orphaned_plans`).

Plans can be deleted and are pruned (:meth:`Store.prune_plans`: the oldest beyond a count, those
older than a retention); nothing else refers to a plan (a job records its items' results in
``job_results`` itself), so a pruned plan leaves no dangling reference.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from typing import Any

__all__ = ["PLAN_ACTIVE", "PLAN_STATES", "PlanRecords"]

PLAN_STATES = ("queued", "running", "done", "failed", "cancelled")
PLAN_ACTIVE = ("queued", "running")
"""States of a plan not finished yet: never pruned, not deleted, no artifacts."""

PLAN_ARTIFACTS = ("render_png", "scene_glb")


class PlanRecords:
    """The ``plans`` table; a part of :class:`api.store.Store`, whose connection and lock it
    uses."""

    _lock: threading.Lock
    _db: sqlite3.Connection

    def put_plan(
        self,
        plan_id: str,
        request: dict[str, Any],
        result: dict[str, Any],
        *,
        created: float | None = None,
    ) -> None:
        """Store a plan: the request as given (defaults filled in) and ``PlanResult.to_dict()``.

        ``created`` is the creation time (Unix seconds; default: now)."""
        with self._lock, self._db:
            self._db.execute(
                "INSERT INTO plans (id, request, result, created) VALUES (?, ?, ?, ?)",
                (
                    plan_id,
                    json.dumps(request, allow_nan=False),
                    json.dumps(result, allow_nan=False),
                    time.time() if created is None else created,
                ),
            )

    def delete_plan(self, plan_id: str, *, unfinished: bool = False) -> bool:
        """Delete a finished plan and its artifacts; False when there was no such plan, or
        it is still queued or running (unless ``unfinished``: a plan the pool refused)."""
        where = "" if unfinished else f" AND {self._FINISHED}"
        with self._lock, self._db:
            cursor = self._db.execute("DELETE FROM plans WHERE id = ?" + where, (plan_id,))
            return cursor.rowcount == 1

    _FINISHED = "status NOT IN ('queued', 'running')"

    def queue_plan(
        self, plan_id: str, request: dict[str, Any], progress: dict[str, Any], owner: str
    ) -> float:
        """Store a plan ``queued`` (no result yet), to be run by ``owner``; its creation time."""
        created = time.time()
        with self._lock, self._db:
            self._db.execute(
                "INSERT INTO plans (id, request, result, created, status, progress, owner) "
                "VALUES (?, ?, 'null', ?, 'queued', ?, ?)",
                (plan_id, json.dumps(request, allow_nan=False), created, _json(progress), owner),
            )
        return created

    def _update_plan(self, plan_id: str, states: tuple[str, ...], **columns: Any) -> bool:
        """Set ``columns`` of a plan whose status is one of ``states``; False when it is not."""
        names = ", ".join(f"{name} = ?" for name in columns)
        marks = ", ".join("?" for _ in states)
        with self._lock, self._db:
            cursor = self._db.execute(
                f"UPDATE plans SET {names} WHERE id = ? AND status IN ({marks})",
                (*columns.values(), plan_id, *states),
            )
            return cursor.rowcount == 1

    def start_plan(self, plan_id: str) -> bool:
        """queued -> running; False when it is not queued (failed by a restart)."""
        return self._update_plan(plan_id, ("queued",), status="running", started=time.time())

    def set_plan_progress(self, plan_id: str, progress: dict[str, Any]) -> bool:
        """The latest progress of a running plan; False when it is not running."""
        return self._update_plan(plan_id, ("running",), progress=_json(progress))

    def finish_plan(
        self, plan_id: str, result: dict[str, Any], progress: dict[str, Any] | None
    ) -> bool:
        """running -> done with its ``PlanResult.to_dict()``; False when it is not running."""
        columns: dict[str, Any] = {"status": "done", "result": _json(result)}
        if progress is not None:
            columns["progress"] = _json(progress)
        return self._update_plan(plan_id, ("running",), finished=time.time(), **columns)

    def fail_plan(
        self, plan_id: str, error: dict[str, Any], progress: dict[str, Any] | None = None
    ) -> bool:
        """queued/running -> failed with ``error`` (a problem: type, title, status, detail);
        False when it is finished already."""
        columns: dict[str, Any] = {"status": "failed", "error": _json(error)}
        if progress is not None:
            columns["progress"] = _json(progress)
        return self._update_plan(plan_id, PLAN_ACTIVE, finished=time.time(), **columns)

    def cancel_plan(self, plan_id: str) -> bool:
        """queued/running -> cancelled (its latest progress kept); False when it is finished
        already. The plan's runner sees it at its next progress report
        (:class:`api.plan_runner.ProgressWriter`) and stops."""
        return self._update_plan(plan_id, PLAN_ACTIVE, status="cancelled", finished=time.time())

    def plan_status(self, plan_id: str) -> str | None:
        """A plan's status; None when there is no such plan."""
        with self._lock:
            row = self._db.execute("SELECT status FROM plans WHERE id = ?", (plan_id,)).fetchone()
        return None if row is None else row[0]

    def unfinished_plan_owners(self) -> set[str | None]:
        """The owners of the plans still queued or running."""
        with self._lock:
            rows = self._db.execute(
                "SELECT DISTINCT owner FROM plans WHERE status IN ('queued', 'running')"
            ).fetchall()
        return {row["owner"] for row in rows}

    def fail_plans_of(self, owner: str | None, error: dict[str, Any]) -> int:
        """Fail every plan ``owner`` left queued or running (None: those without an owner);
        the number failed."""
        with self._lock, self._db:
            return self._db.execute(
                "UPDATE plans SET status = 'failed', error = ?, finished = ? "
                "WHERE status IN ('queued', 'running') AND owner IS ?",
                (_json(error), time.time(), owner),
            ).rowcount

    def prune_plans(
        self,
        max_plans: int | None = None,
        retention_days: float | None = None,
        *,
        now: float | None = None,
    ) -> int:
        """Delete the plans older than ``retention_days`` and the oldest beyond the newest
        ``max_plans`` (None: no such limit); the number deleted. A plan still queued or running
        is never deleted (it counts among the newest).

        Parameters
        ----------
        max_plans
            Plans kept at most, the newest by creation time (ties: by id).
        retention_days
            Age in days beyond which a plan is deleted.
        now
            The present, Unix seconds (default: the clock).
        """
        deleted = 0
        with self._lock, self._db:
            if retention_days is not None:
                cutoff = (time.time() if now is None else now) - retention_days * 86400.0
                deleted += self._db.execute(
                    f"DELETE FROM plans WHERE created < ? AND {self._FINISHED}", (cutoff,)
                ).rowcount
            if max_plans is not None:
                deleted += self._db.execute(
                    "DELETE FROM plans WHERE id IN (SELECT id FROM plans "
                    f"ORDER BY created DESC, id DESC LIMIT -1 OFFSET ?) AND {self._FINISHED}",
                    (max_plans,),
                ).rowcount
        return deleted

    def list_plans(self, offset: int, limit: int) -> list[dict[str, Any]]:
        """``{id, created, status, mesh, hand, task, pm}`` of the stored plans, newest first
        (``pm``: the best grasp's, None when the plan found none or has no result yet; a plan
        not done names its hand and task by the request's references, None when inline)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, created, status, "
                "COALESCE(json_extract(result, '$.mesh'), json_extract(request, '$.mesh')) "
                f"AS mesh, {_named('hand')} AS hand, {_named('task')} AS task, "
                "json_extract(result, '$.grasp.pm') AS pm "
                "FROM plans ORDER BY created DESC, id DESC LIMIT ? OFFSET ?",
                (limit, offset),
            ).fetchall()
        return [dict(row) for row in rows]

    def get_plan(self, plan_id: str) -> dict[str, Any] | None:
        """``{id, request, result, created, status, progress, error, started, finished}``
        or None (``result`` None until done; ``progress`` and ``error`` None when absent)."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, request, result, created, status, progress, error, started, "
                "finished FROM plans WHERE id = ?",
                (plan_id,),
            ).fetchone()
        if row is None:
            return None
        out = dict(row)
        for name in ("request", "result", "progress", "error"):
            out[name] = None if out[name] is None else json.loads(out[name])
        return out

    def get_plan_artifact(self, plan_id: str, kind: str) -> bytes | None:
        """The cached ``render_png`` or ``scene_glb`` of a plan, or None (not made yet)."""
        if kind not in PLAN_ARTIFACTS:
            raise KeyError(kind)
        with self._lock:
            row = self._db.execute(f"SELECT {kind} FROM plans WHERE id = ?", (plan_id,)).fetchone()
        return None if row is None or row[0] is None else bytes(row[0])

    def put_plan_artifact(self, plan_id: str, kind: str, content: bytes) -> None:
        if kind not in PLAN_ARTIFACTS:
            raise KeyError(kind)
        with self._lock, self._db:
            self._db.execute(f"UPDATE plans SET {kind} = ? WHERE id = ?", (content, plan_id))


def _json(value: Any) -> str:
    return json.dumps(value, allow_nan=False)


def _named(field: str) -> str:
    """SQL: the result's ``field`` (a name), else the request's when it is a reference."""
    return (
        f"COALESCE(json_extract(result, '$.{field}'), CASE WHEN "
        f"json_type(request, '$.{field}') = 'text' THEN json_extract(request, '$.{field}') END)"
    )
