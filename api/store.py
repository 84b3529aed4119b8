"""The embedded store: SQLite in WAL mode in the storage directory.

Uploaded meshes (by content hash: the bytes and their summary), custom tasks, uploaded
hands (the full description, its summary and the import parameters; the model files of an
archive upload are kept in ``hands/<id>/`` of the storage directory) and plans (the request,
the result and, once asked for, the rendered PNG and GLB of the best grasp) survive a restart.
One connection guarded by a lock, usable from any thread.

:class:`Store` is the connection, the schema and its migrations; the records of each kind are
its parts: :class:`api.store_uploads.UploadRecords` (meshes, tasks, hands),
:class:`api.store_plans.PlanRecords` (plans with their status, :data:`api.store_plans.PLAN_STATES`,
and their pruning) and :class:`api.store_jobs.JobRecords` (jobs and their results).

The schema of an existing database is brought up to date on opening: ``SCHEMA`` creates what
is missing, then the steps of :data:`MIGRATIONS` beyond ``PRAGMA user_version`` run, in order.
"""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request

from api.store_jobs import JobRecords
from api.store_plans import PlanRecords
from api.store_uploads import UploadRecords

__all__ = [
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


class Store(UploadRecords, PlanRecords, JobRecords):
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
