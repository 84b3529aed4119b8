"""Running the service: ``grasp-planner serve`` (one uvicorn process, or one per core).

Several processes share the port with ``SO_REUSEPORT``: each binds its own listening socket
and the kernel spreads new connections over them by their addresses. (uvicorn's own
``--workers`` shares one socket, and whichever process wakes first accepts: a burst of
keep-alive clients can land on one process while the other idles, which halves the
throughput of a 2-core machine; BENCHMARKS.md, "Service load".) The parent only supervises:
it restarts a process that dies (unless it died while starting: then it stops them all and
exits with status 1) and stops them all on SIGINT or SIGTERM. Where the platform
has no ``SO_REUSEPORT`` the processes fall back to uvicorn's shared socket.

The processes of one server share a fresh folder for their metrics, removed when the server
stops, so that ``/metrics`` reports the server's totals whichever process answers
(:mod:`api.metrics`). At start-up ``serve`` names on stderr each ``GRASP_PLANNER_*`` variable
that nothing reads (a misspelt setting) and says where the store is.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import sys
import threading
import time

__all__ = ["serve"]

RESTART_PAUSE = 1.0
"""Seconds before a process that died is started again (no restart storm)."""
STARTUP_GRACE = 20.0
"""A process that dies sooner after its start stops the service instead of restarting."""


def serve(
    host: str = "127.0.0.1",
    port: int = 8000,
    workers: int | None = None,
    processes: int = 1,
    access_log: bool = True,
) -> None:
    """Run the service until interrupted.

    Parameters
    ----------
    host, port
        Where to listen.
    workers
        Threads of each process's default pool (default: the setting
        ``GRASP_PLANNER_WORKERS``).
    processes
        Server processes. The evaluations are mostly Python and hold the GIL, so only
        processes use more than one core; they share the port and the SQLite store (WAL), and
        each runs its event loop on a core of its own (:mod:`api.affinity`).
    access_log
        uvicorn's line per request on stderr.
    """
    if workers is not None:  # read by Settings() in every process
        os.environ["GRASP_PLANNER_WORKERS"] = str(workers)
    _check_settings()
    # the metrics of one process stay in memory; those of several go to a folder of this
    # server's own (api.metrics), never one from the environment that another may share.
    # Before anything imports prometheus_client: it reads the variable as it is imported.
    for name in ("PROMETHEUS_MULTIPROC_DIR", "prometheus_multiproc_dir"):
        os.environ.pop(name, None)
    if processes <= 1:
        _run(host, port, access_log, None)
        return
    from api.metrics import server_directory

    with server_directory() as directory:
        if not hasattr(socket, "SO_REUSEPORT"):  # pragma: no cover - not Linux or BSD
            import uvicorn

            uvicorn.run(
                "api.app:create_app",
                factory=True,
                host=host,
                port=port,
                workers=processes,
                access_log=access_log,
            )
        else:
            _supervise(host, port, processes, access_log, directory)


def _say(line: str) -> None:
    print(f"grasp-planner serve: {line}", file=sys.stderr, flush=True)


def _check_settings() -> None:
    """Read the settings once here, so that a bad one stops ``serve`` at once with a message
    (an :class:`~planner.errors.InputError`) instead of failing in every server process; warn
    of the variables nothing reads first (a misspelt name may be why a setting is bad), then
    say where the store is."""
    from pydantic import ValidationError

    from api.settings import Settings, setting_warnings, store_line
    from planner.errors import InputError

    for warning in setting_warnings():
        _say(f"warning: {warning}")
    try:
        settings = Settings()
    except ValidationError as error:
        problems = "; ".join(
            f"GRASP_PLANNER_{'_'.join(str(p) for p in e['loc']).upper()}: {e['msg']}"
            for e in error.errors()
        )
        raise InputError(f"settings: {problems}") from None
    _say(store_line(settings))


def _shared_socket(host: str, port: int, listen: bool = True) -> socket.socket:
    """A TCP socket bound to (host, port) that other processes may bind too; listening
    unless ``listen`` is false (a bound socket that does not listen is given no
    connections)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    sock.bind((host, port))
    if listen:
        sock.listen(2048)
    return sock


def _run(host: str, port: int, access_log: bool, sock: socket.socket | None) -> None:
    """One uvicorn server of the app, on its own socket when given one."""
    import uvicorn

    from api.app import create_app
    from api.settings import Settings

    # the settings given: create_app() would report them again, in each process
    config = uvicorn.Config(create_app(Settings()), host=host, port=port, access_log=access_log)
    server = uvicorn.Server(config)
    server.run(sockets=None if sock is None else [sock])


def _child(host: str, port: int, access_log: bool) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us with SIGTERM
    # uvicorn stops on SIGTERM, then raises it again to end the process: as SystemExit here,
    # so that the cleanup below runs
    signal.signal(signal.SIGTERM, _terminated)
    parent = os.getppid()
    threading.Thread(target=_orphan_watch, args=(parent,), daemon=True).start()
    try:
        _run(host, port, access_log, _shared_socket(host, port))
    finally:
        if os.getppid() != parent:  # the supervisor was killed: it removes no folder now
            from api.metrics import leave_directory

            leave_directory()


def _terminated(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def _orphan_watch(parent: int) -> None:
    """Stop this server (gracefully, SIGTERM) once its supervisor is gone, even killed."""
    while os.getppid() == parent:
        time.sleep(1.0)
    os.kill(os.getpid(), signal.SIGTERM)


def _supervise(host: str, port: int, processes: int, access_log: bool, metrics: str) -> None:
    """Start ``processes`` servers, keep them running, stop them on SIGINT or SIGTERM;
    ``metrics`` is the folder of their metric files."""
    from api.metrics import process_gone

    # bound (not listening) here first: a port in use fails at once, in the parent
    probe = _shared_socket(host, port, listen=False)
    context = multiprocessing.get_context("spawn")
    stopping = False

    def stop(*_: object) -> None:
        nonlocal stopping
        stopping = True

    def started() -> multiprocessing.process.BaseProcess:
        # not a daemon: a server has job processes of its own
        child = context.Process(target=_child, args=(host, port, access_log))
        child.start()
        return child

    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    children: list[multiprocessing.process.BaseProcess] = []
    try:
        children = [started() for _ in range(processes)]
        births = [time.monotonic()] * processes
        while not stopping:
            for i, child in enumerate(children):
                if child.is_alive() or stopping:
                    continue
                lived = time.monotonic() - births[i]
                if lived < STARTUP_GRACE:  # it cannot start: restarting would only repeat it
                    raise SystemExit(
                        f"grasp-planner serve: a server process exited {lived:.1f} s after it "
                        f"started (exit code {child.exitcode}); its error is above"
                    )
                assert child.pid is not None  # a started process has its pid
                process_gone(metrics, child.pid)  # its gauges go, its counts stay
                time.sleep(RESTART_PAUSE)
                children[i], births[i] = started(), time.monotonic()
            time.sleep(0.2)
    finally:
        probe.close()
        for child in children:
            if child.is_alive():
                child.terminate()  # uvicorn shuts down gracefully on SIGTERM
        for child in children:
            child.join(timeout=30)
            if child.is_alive():
                child.kill()
        for s, handler in previous.items():
            signal.signal(s, handler)
