"""The embedded store: SQLite in WAL mode in the storage directory.

Uploaded meshes (by content hash: the bytes and their summary), custom tasks, uploaded
hands (the full description, its summary and the import parameters; the model files of an
archive upload are kept in ``hands/<id>/`` of the storage directory) and plans (the request,
the result and, once asked for, the rendered PNG and GLB of the best grasp) survive a restart.
One connection guarded by a lock, usable from any thread.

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

The schema of an existing database is brought up to date on opening: ``SCHEMA`` creates what
is missing, then the steps of :data:`MIGRATIONS` beyond ``PRAGMA user_version`` run, in order.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, Request

__all__ = [
    "JOB_ACTIVE",
    "JOB_STATES",
    "PLAN_ACTIVE",
    "PLAN_STATES",
    "Store",
    "StoreDep",
    "get_store",
    "try_lock",
]

SCHEMA = """
CREATE TABLE IF NOT EXISTS meshes (
    id TEXT PRIMARY KEY,
    format TEXT NOT NULL,
    scale REAL NOT NULL,
    filename TEXT,
    size INTEGER NOT NULL,
    content BLOB NOT NULL,
    summary TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS tasks (
    id TEXT PRIMARY KEY,
    entry TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS hands (
    id TEXT PRIMARY KEY,
    format TEXT NOT NULL,
    filename TEXT,
    size INTEGER NOT NULL,
    parameters TEXT NOT NULL,
    description TEXT NOT NULL,
    summary TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY,
    request TEXT NOT NULL,
    result TEXT NOT NULL,
    render_png BLOB,
    scene_glb BLOB,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    state TEXT NOT NULL,
    total INTEGER NOT NULL,
    manifest TEXT NOT NULL,
    items TEXT NOT NULL,
    refs TEXT NOT NULL,
    created REAL NOT NULL,
    started REAL,
    resumed REAL,
    resumed_done INTEGER NOT NULL DEFAULT 0,
    finished REAL,
    error TEXT
);
CREATE INDEX IF NOT EXISTS jobs_state ON jobs (state, seq);
CREATE TABLE IF NOT EXISTS job_results (
    job_id TEXT NOT NULL,
    key TEXT NOT NULL,
    seq INTEGER NOT NULL,
    ok INTEGER NOT NULL,
    found INTEGER NOT NULL,
    line TEXT NOT NULL,
    created REAL NOT NULL,
    PRIMARY KEY (job_id, key)
);
CREATE INDEX IF NOT EXISTS job_results_order ON job_results (job_id, seq);
"""

MIGRATIONS = (
    # 1: plans listed newest first and pruned by creation time
    "CREATE INDEX IF NOT EXISTS plans_created ON plans (created, id);",
    # 2: plans as resources: queued -> running -> done | failed (the plans stored before all
    # done); result is JSON null until done
    "ALTER TABLE plans ADD COLUMN status TEXT NOT NULL DEFAULT 'done'; "
    "ALTER TABLE plans ADD COLUMN progress TEXT; "
    "ALTER TABLE plans ADD COLUMN error TEXT; "
    "ALTER TABLE plans ADD COLUMN started REAL; "
    "ALTER TABLE plans ADD COLUMN finished REAL; "
    "ALTER TABLE plans ADD COLUMN owner TEXT; "
    "CREATE INDEX IF NOT EXISTS plans_status ON plans (status, owner);",
)
"""Schema steps; step ``i`` (from 1) brings ``PRAGMA user_version`` ``i - 1`` to ``i``. Each
must also work on a database that older code has written since (``IF NOT EXISTS``; a column
added has a default that older code's inserts get). :data:`SCHEMA` keeps each table as version 0
had it, so that a new database runs every step too."""

JOB_STATES = ("queued", "running", "done", "cancelled", "failed")
JOB_ACTIVE = ("queued", "running")
"""States of a job the runner still has to take (or resume after a restart)."""

PLAN_STATES = ("queued", "running", "done", "failed", "cancelled")
PLAN_ACTIVE = ("queued", "running")
"""States of a plan not finished yet: never pruned, not deleted, no artifacts."""

PLAN_ARTIFACTS = ("render_png", "scene_glb")


class Store:
    """``storage_dir/grasp-planner.sqlite3``, created on first use."""

    def __init__(self, storage_dir: str | Path):
        self.directory = Path(storage_dir)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / "grasp-planner.sqlite3"
        self._lock = threading.Lock()
        self.closed = False
        """True once :meth:`close` ran (a plan still running then records nothing)."""
        self._db = sqlite3.connect(self.path, check_same_thread=False, timeout=10)
        self._db.row_factory = sqlite3.Row
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(SCHEMA)
            self._migrate()
            self._db.commit()

    def _migrate(self) -> None:
        """Run the steps of :data:`MIGRATIONS` the database has not had (lock held)."""
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        for number, step in enumerate(MIGRATIONS[version:], start=version + 1):
            self._db.executescript(
                f"BEGIN IMMEDIATE; {step} PRAGMA user_version = {number}; COMMIT;"
            )

    @property
    def schema_version(self) -> int:
        """``PRAGMA user_version``: the migrations applied."""
        with self._lock:
            return self._db.execute("PRAGMA user_version").fetchone()[0]

    def close(self) -> None:
        with self._lock:
            self._db.close()
            self.closed = True

    def ping(self) -> bool:
        """True when the database answers a query."""
        try:
            with self._lock:
                self._db.execute("SELECT 1").fetchone()
            return True
        except sqlite3.Error:
            return False

    # meshes ---------------------------------------------------------------------------------

    def put_mesh(
        self,
        mesh_id: str,
        *,
        file_format: str,
        scale: float,
        filename: str | None,
        content: bytes,
        summary: dict[str, Any],
    ) -> bool:
        """Store a mesh; False when it was already there (same content, format and scale)."""
        with self._lock, self._db:
            cursor = self._db.execute(
                "INSERT OR IGNORE INTO meshes VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    mesh_id,
                    file_format,
                    scale,
                    filename,
                    len(content),
                    content,
                    json.dumps(summary, allow_nan=False),
                    time.time(),
                ),
            )
            return cursor.rowcount == 1

    def get_mesh(self, mesh_id: str) -> dict[str, Any] | None:
        """``{id, format, scale, filename, size, summary}`` or None."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, format, scale, filename, size, summary FROM meshes WHERE id = ?",
                (mesh_id,),
            ).fetchone()
        if row is None:
            return None
        out = dict(row)
        out["summary"] = json.loads(out["summary"])
        return out

    def get_mesh_content(self, mesh_id: str) -> bytes | None:
        with self._lock:
            row = self._db.execute("SELECT content FROM meshes WHERE id = ?", (mesh_id,)).fetchone()
        return None if row is None else bytes(row["content"])

    # tasks ----------------------------------------------------------------------------------

    def put_task(self, task_id: str, entry: dict[str, Any]) -> bool:
        """Store a custom task entry; False when the id exists."""
        with self._lock, self._db:
            cursor = self._db.execute(
                "INSERT OR IGNORE INTO tasks VALUES (?, ?, ?)",
                (task_id, json.dumps(entry, allow_nan=False), time.time()),
            )
            return cursor.rowcount == 1

    def get_task(self, task_id: str) -> dict[str, Any] | None:
        with self._lock:
            row = self._db.execute("SELECT entry FROM tasks WHERE id = ?", (task_id,)).fetchone()
        return None if row is None else json.loads(row["entry"])

    def list_tasks(self) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute("SELECT entry FROM tasks ORDER BY id").fetchall()
        return [json.loads(row["entry"]) for row in rows]

    # hands ----------------------------------------------------------------------------------

    def put_hand(
        self,
        hand_id: str,
        *,
        file_format: str,
        filename: str | None,
        size: int,
        parameters: dict[str, Any],
        description: dict[str, Any],
        summary: dict[str, Any],
    ) -> bool:
        """Store an uploaded hand; False when it was already there (same id)."""
        with self._lock, self._db:
            cursor = self._db.execute(
                "INSERT OR IGNORE INTO hands VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    hand_id,
                    file_format,
                    filename,
                    size,
                    json.dumps(parameters, allow_nan=False),
                    json.dumps(description, allow_nan=False),
                    json.dumps(summary, allow_nan=False),
                    time.time(),
                ),
            )
            return cursor.rowcount == 1

    def get_hand(self, hand_id: str) -> dict[str, Any] | None:
        """``{id, format, filename, size, parameters, summary}`` or None."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, format, filename, size, parameters, summary FROM hands WHERE id = ?",
                (hand_id,),
            ).fetchone()
        if row is None:
            return None
        out = dict(row)
        out["parameters"] = json.loads(out["parameters"])
        out["summary"] = json.loads(out["summary"])
        return out

    def get_hand_description(self, hand_id: str) -> dict[str, Any] | None:
        """The full description (``hand_to_dict``): ``hand_from_dict`` of it rebuilds the hand."""
        with self._lock:
            row = self._db.execute(
                "SELECT description FROM hands WHERE id = ?", (hand_id,)
            ).fetchone()
        return None if row is None else json.loads(row["description"])

    def list_hands(self) -> list[dict[str, Any]]:
        """``{id, format, summary}`` of every uploaded hand, oldest first."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, format, summary FROM hands ORDER BY created, id"
            ).fetchall()
        return [{**dict(row), "summary": json.loads(row["summary"])} for row in rows]

    # plans ----------------------------------------------------------------------------------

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

    # jobs -----------------------------------------------------------------------------------

    _JOB_COLUMNS = (
        "j.id, j.state, j.total, j.created, j.started, j.resumed, j.resumed_done, j.finished, "
        "j.error, COUNT(r.key) AS done, COALESCE(SUM(1 - r.ok), 0) AS failed, "
        "COALESCE(SUM(r.found), 0) AS found"
    )

    def put_job(
        self,
        job_id: str,
        manifest: dict[str, Any],
        items: list[dict[str, Any]],
        refs: dict[str, str],
    ) -> None:
        """Store a queued job: the manifest as given, the resolved items (with their keys) and
        the server paths of uploaded meshes and hands -> their references."""
        with self._lock, self._db:
            self._db.execute(
                "INSERT INTO jobs (id, state, total, manifest, items, refs, created) "
                "VALUES (?, 'queued', ?, ?, ?, ?, ?)",
                (
                    job_id,
                    len(items),
                    json.dumps(manifest, allow_nan=False),
                    json.dumps(items, allow_nan=False),
                    json.dumps(refs),
                    time.time(),
                ),
            )

    def get_job(self, job_id: str) -> dict[str, Any] | None:
        """The job's row with its counts ``done``, ``failed``, ``found``, or None."""
        with self._lock:
            row = self._db.execute(
                f"SELECT {self._JOB_COLUMNS} FROM jobs j LEFT JOIN job_results r "
                "ON r.job_id = j.id WHERE j.id = ? GROUP BY j.id",
                (job_id,),
            ).fetchone()
        return None if row is None else dict(row)

    def list_jobs(self, offset: int, limit: int) -> list[dict[str, Any]]:
        """Jobs in the order they were created (the order the runner takes them)."""
        with self._lock:
            rows = self._db.execute(
                f"SELECT {self._JOB_COLUMNS} FROM "
                "(SELECT * FROM jobs ORDER BY seq LIMIT ? OFFSET ?) j "
                "LEFT JOIN job_results r ON r.job_id = j.id GROUP BY j.id ORDER BY j.seq",
                (limit, offset),
            ).fetchall()
        return [dict(row) for row in rows]

    def job_state(self, job_id: str) -> str | None:
        with self._lock:
            row = self._db.execute("SELECT state FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else row["state"]

    def job_items(self, job_id: str) -> tuple[list[dict[str, Any]], dict[str, str]]:
        """The resolved items and the path -> reference map of a job."""
        with self._lock:
            row = self._db.execute(
                "SELECT items, refs FROM jobs WHERE id = ?", (job_id,)
            ).fetchone()
        if row is None:
            raise KeyError(job_id)
        return json.loads(row["items"]), json.loads(row["refs"])

    def next_job(self) -> str | None:
        """The oldest job still queued or running (left running by a stopped server)."""
        with self._lock:
            row = self._db.execute(
                "SELECT id FROM jobs WHERE state IN ('queued', 'running') ORDER BY seq LIMIT 1"
            ).fetchone()
        return None if row is None else row["id"]

    def start_job(self, job_id: str) -> bool:
        """queued/running -> running (first start or a resume); False when it was cancelled."""
        now = time.time()
        with self._lock, self._db:
            cursor = self._db.execute(
                "UPDATE jobs SET state = 'running', started = COALESCE(started, ?), "
                "resumed = ?, resumed_done = "
                "(SELECT COUNT(*) FROM job_results WHERE job_id = ?) "
                "WHERE id = ? AND state IN ('queued', 'running')",
                (now, now, job_id, job_id),
            )
            return cursor.rowcount == 1

    def finish_job(self, job_id: str, state: str, error: str | None = None) -> bool:
        """running -> done or failed; False when it is no longer running (cancelled)."""
        if state not in ("done", "failed"):
            raise ValueError(state)
        with self._lock, self._db:
            cursor = self._db.execute(
                "UPDATE jobs SET state = ?, finished = ?, error = ? "
                "WHERE id = ? AND state = 'running'",
                (state, time.time(), error, job_id),
            )
            return cursor.rowcount == 1

    def cancel_job(self, job_id: str) -> bool:
        """queued/running -> cancelled; False when the job is finished (or unknown).

        A queued job is finished at once; a running one gets its ``finished`` time from the
        runner, once the items already running are recorded (:meth:`settle_cancelled`)."""
        with self._lock, self._db:
            cursor = self._db.execute(
                "UPDATE jobs SET state = 'cancelled', "
                "finished = CASE WHEN state = 'queued' THEN ? ELSE NULL END "
                "WHERE id = ? AND state IN ('queued', 'running')",
                (time.time(), job_id),
            )
            return cursor.rowcount == 1

    def settle_cancelled(self, job_id: str | None = None) -> None:
        """Give cancelled jobs whose last items are recorded (one, or all) a finished time."""
        where, args = ("AND id = ?", (job_id,)) if job_id is not None else ("", ())
        with self._lock, self._db:
            self._db.execute(
                "UPDATE jobs SET finished = ? WHERE state = 'cancelled' AND finished IS NULL "
                + where,
                (time.time(), *args),
            )

    def result_keys(self, job_id: str) -> set[str]:
        with self._lock:
            rows = self._db.execute(
                "SELECT key FROM job_results WHERE job_id = ?", (job_id,)
            ).fetchall()
        return {row["key"] for row in rows}

    def put_result(self, job_id: str, line: dict[str, Any]) -> bool:
        """Record one finished item (a ``run_item`` line) in its own transaction; False when
        its key was already recorded for the job (INSERT OR IGNORE on (job_id, key))."""
        text = json.dumps(line, allow_nan=False, separators=(",", ":"))
        ok = bool(line.get("ok"))
        found = ok and bool((line.get("result") or {}).get("found"))
        with self._lock, self._db:
            cursor = self._db.execute(
                "INSERT OR IGNORE INTO job_results (job_id, key, seq, ok, found, line, created) "
                "SELECT ?, ?, COALESCE(MAX(seq), -1) + 1, ?, ?, ?, ? "
                "FROM job_results WHERE job_id = ?",
                (job_id, line["key"], int(ok), int(found), text, time.time(), job_id),
            )
            return cursor.rowcount == 1

    def job_results(self, job_id: str, offset: int, limit: int) -> list[str]:
        """Result lines (JSON text) in the order they were recorded."""
        with self._lock:
            rows = self._db.execute(
                "SELECT line FROM job_results WHERE job_id = ? ORDER BY seq LIMIT ? OFFSET ?",
                (job_id, limit, offset),
            ).fetchall()
        return [row["line"] for row in rows]


def _json(value: Any) -> str:
    return json.dumps(value, allow_nan=False)


def _named(field: str) -> str:
    """SQL: the result's ``field`` (a name), else the request's when it is a reference."""
    return (
        f"COALESCE(json_extract(result, '$.{field}'), CASE WHEN "
        f"json_type(request, '$.{field}') = 'text' THEN json_extract(request, '$.{field}') END)"
    )


async def get_store(request: Request) -> Store:
    """The store of the app serving the request (a FastAPI dependency)."""
    return request.app.state.store


StoreDep = Annotated[Store, Depends(get_store)]


def try_lock(path: Path):
    """An open file holding an exclusive flock on ``path`` (released by the kernel when the
    process dies), or None when another open file holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: one process is assumed
        return open(path, "a")
    handle = open(path, "a")
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle
