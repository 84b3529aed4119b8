"""The embedded store: SQLite in WAL mode in the storage directory.

Uploaded meshes (by content hash: the bytes and their summary), custom tasks, uploaded
hands (the full description, its summary and the import parameters; the model files of an
archive upload are kept in ``hands/<id>/`` of the storage directory) and plans (the request,
the result and, once asked for, the rendered PNG and GLB of the best grasp) survive a restart.
One connection guarded by a lock, usable from any thread.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, Request

__all__ = ["Store", "StoreDep", "get_store"]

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
"""

PLAN_ARTIFACTS = ("render_png", "scene_glb")


class Store:
    """``storage_dir/grasp-planner.sqlite3``, created on first use."""

    def __init__(self, storage_dir: str | Path):
        self.directory = Path(storage_dir)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / "grasp-planner.sqlite3"
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, timeout=10)
        self._db.row_factory = sqlite3.Row
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(SCHEMA)
            self._db.commit()

    def close(self) -> None:
        with self._lock:
            self._db.close()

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

    def put_plan(self, plan_id: str, request: dict[str, Any], result: dict[str, Any]) -> None:
        """Store a plan: the request as given (defaults filled in) and ``PlanResult.to_dict()``."""
        with self._lock, self._db:
            self._db.execute(
                "INSERT INTO plans (id, request, result, created) VALUES (?, ?, ?, ?)",
                (
                    plan_id,
                    json.dumps(request, allow_nan=False),
                    json.dumps(result, allow_nan=False),
                    time.time(),
                ),
            )

    def get_plan(self, plan_id: str) -> dict[str, Any] | None:
        """``{id, request, result, created}`` or None."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, request, result, created FROM plans WHERE id = ?", (plan_id,)
            ).fetchone()
        if row is None:
            return None
        out = dict(row)
        out["request"] = json.loads(out["request"])
        out["result"] = json.loads(out["result"])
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


async def get_store(request: Request) -> Store:
    """The store of the app serving the request (a FastAPI dependency)."""
    return request.app.state.store


StoreDep = Annotated[Store, Depends(get_store)]
