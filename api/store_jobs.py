"""The store's jobs (:class:`api.store.Store`): the ``jobs`` table (the manifest as given, the
resolved items with their keys, the server paths of uploaded meshes and hands with their
references, the state: :data:`JOB_STATES`) and ``job_results``, one line per finished item,
recorded once per key in its own transaction, listed in the order recorded; a job's counts
``done``, ``failed`` and ``found`` are those of its lines.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from typing import Any

__all__ = ["JOB_ACTIVE", "JOB_STATES", "JobRecords"]

JOB_STATES = ("queued", "running", "done", "cancelled", "failed")
JOB_ACTIVE = ("queued", "running")
"""States of a job the runner still has to take (or resume after a restart)."""


class JobRecords:
    """The ``jobs`` and ``job_results`` tables; a part of :class:`api.store.Store`, whose
    connection and lock it uses."""

    _lock: threading.Lock
    _db: sqlite3.Connection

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
