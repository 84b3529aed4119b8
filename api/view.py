"""``grasp-planner view PLAN.json``: the web page (:mod:`api.web`) for one saved plan.

The plan (the JSON ``grasp-planner plan --out`` writes) is stored in a fresh store in a
temporary folder, with a request naming what the service needs to draw it again: the mesh
(``sample:``/``ycb:`` references as they are; a mesh file is read and stored as an upload)
and the hand (a built-in name, or a hand description file given with ``--hand``, kept
inline). The service then listens on 127.0.0.1 (a free port unless one is given) and the
page's address, ``/?plan=<id>``, is printed; the folder is removed when it stops. A
``GRASP_PLANNER_API_KEY`` in the environment does not apply (the page sends none).
"""

from __future__ import annotations

import json
import socket
import sys
import tempfile
import uuid
from pathlib import Path
from typing import Any

import yaml

from api.store import Store
from planner.errors import InputError

__all__ = ["prepare_plan", "read_plan", "view"]

REFERENCES = ("sample:", "ycb:")
"""Mesh references the service resolves itself."""
SAVED_OPTIONS = ("measure", "gamma", "curvature", "cone_edges", "seed")
"""The plan options a saved plan records under their own names (the request's, rebuilt)."""


def read_plan(path: str | Path) -> dict[str, Any]:
    """A plan's saved JSON (``grasp-planner plan --out``).

    Raises
    ------
    InputError
        The file cannot be read, is not JSON, or is not a plan that found a grasp.
    """
    try:
        data = json.loads(Path(path).read_text())
    except OSError as error:
        raise InputError(f"view: {path}: cannot read: {error.strerror}") from None
    except json.JSONDecodeError as error:
        raise InputError(f"view: {path}: not JSON ({error})") from None
    if not isinstance(data, dict) or not data.get("found") or not data.get("top"):
        raise InputError(f"view: {path} holds no found grasp (a plan's --out JSON)")
    return data


def _mesh_reference(store: Store, data: dict[str, Any], mesh: str | None, scale: float) -> str:
    """The mesh as the store names it: a reference, or the id of the stored mesh file."""
    from api.routers.meshes import store_mesh
    from api.settings import Settings

    source = mesh or data.get("mesh")
    if not source:
        raise InputError("view: the plan does not name its mesh; give it with --mesh FILE")
    if source.startswith(REFERENCES):
        return source
    path = Path(source)
    try:
        content = path.read_bytes()
    except OSError as error:
        raise InputError(f"view: mesh {source}: cannot read: {error.strerror}") from None
    file_format = path.suffix.lower().removeprefix(".")
    max_faces = Settings().max_faces
    record, _ = store_mesh(store, content, file_format, scale, path.name, max_faces)
    return record["id"]


def _hand_reference(data: dict[str, Any], hand: str | None) -> str | dict[str, Any]:
    """A built-in hand's name, or a hand description file's content (kept inline)."""
    from planner.hands.description import builtin_hands

    if hand is None:
        if data.get("hand") not in builtin_hands():
            raise InputError(
                f"view: the plan's hand {data.get('hand')!r} is not built in; give its "
                "description with --hand HAND.yaml"
            )
        return data["hand"]
    try:
        return yaml.safe_load(Path(hand).read_text())
    except OSError as error:
        raise InputError(f"view: hand {hand}: cannot read: {error.strerror}") from None


def prepare_plan(
    store: Store,
    data: dict[str, Any],
    mesh: str | None = None,
    hand: str | None = None,
    scale: float = 1.0,
) -> str:
    """Store a saved plan so that the service serves and draws it; its id.

    Parameters
    ----------
    store
        The service's store.
    data
        The plan's JSON (:func:`read_plan`).
    mesh
        The mesh file (or reference), when not the one the plan names.
    hand
        A hand description file, for a plan whose hand is not built in.
    scale
        Multiplies a mesh file's coordinates to metres.
    """
    from api.resolve import resolve_hand

    hand_reference = _hand_reference(data, hand)
    request = {
        "mesh": _mesh_reference(store, data, mesh, scale),
        "hand": hand_reference,
        "task": data.get("task"),
        "options": {key: data[key] for key in SAVED_OPTIONS if data.get(key) is not None},
    }
    resolve_hand(store, hand_reference)  # a bad description fails here, not in the page
    plan_id = uuid.uuid4().hex
    store.put_plan(plan_id, request, {**data, "mesh": request["mesh"]})
    return plan_id


def _listening(host: str, port: int) -> socket.socket:
    """A socket listening on ``host:port`` (port 0: a free one)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.listen(128)
    return sock


def view(
    path: str | Path,
    port: int = 0,
    mesh: str | None = None,
    hand: str | None = None,
    scale: float = 1.0,
    host: str = "127.0.0.1",
) -> None:
    """Serve the page for the saved plan at ``path`` until interrupted; print its address.

    Raises
    ------
    InputError
        A bad plan file, mesh or hand (:func:`prepare_plan`).
    OSError
        The port cannot be listened on.
    """
    import uvicorn

    from api.app import create_app
    from api.settings import Settings

    data = read_plan(path)
    with tempfile.TemporaryDirectory(prefix="grasp-view-") as folder:
        # loopback only, and the page sends no API key: none is asked for
        app = create_app(Settings(storage_dir=Path(folder), pin_cpu=False, api_key=None))
        plan_id = prepare_plan(app.state.store, data, mesh, hand, scale)
        sock = _listening(host, port)
        url = f"http://{host}:{sock.getsockname()[1]}/?plan={plan_id}"
        print(f"the plan's page: {url} (Ctrl-C stops)", flush=True)
        server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
        try:
            server.run(sockets=[sock])
        finally:
            sock.close()
            sys.stdout.flush()
