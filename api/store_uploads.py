"""The store's uploads (:class:`api.store.Store`): meshes by content hash (the bytes and their
summary), custom tasks (their entries) and uploaded hands (the full description, its summary
and the import parameters; the model files of an archive upload are kept in ``hands/<id>/`` of
the storage directory, not here). Each is written once (INSERT OR IGNORE on its id) and read
back as JSON types.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from typing import Any

__all__ = ["UploadRecords"]


class UploadRecords:
    """The ``meshes``, ``tasks`` and ``hands`` tables; a part of :class:`api.store.Store`, whose
    connection and lock it uses."""

    _lock: threading.Lock
    _db: sqlite3.Connection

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
