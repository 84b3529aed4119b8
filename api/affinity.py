"""One core per server process (Linux): its event loop and its default pool share it.

A request hops from the event-loop thread to a pool thread and back, and an evaluation
releases and retakes the GIL many times (around each LAPACK, qhull and HiGHS call). When
the two threads run on different cores every handoff wakes the other core, which on a small
VM costs more than the evaluation itself (BENCHMARKS.md, "Service load"). So each process of
the service claims a core of its own, with an flock on ``<storage>/cpu-<n>.lock`` (released
by the kernel when the process dies), and runs its event loop and its default-pool threads
there; the plan pool and the job runner keep every core the process was given. More
processes than cores: the later ones stay unpinned.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO

from api.store import try_lock

__all__ = ["available_cores", "claim_core", "pin_thread"]


def available_cores() -> frozenset[int]:
    """The cores this process may run on (empty where the OS does not say)."""
    if not hasattr(os, "sched_getaffinity"):  # pragma: no cover - not Linux
        return frozenset()
    return frozenset(os.sched_getaffinity(0))


def claim_core(folder: Path, cores: frozenset[int]) -> tuple[int, IO] | None:
    """The first of ``cores`` no other process (or open claim) holds, with the open lock
    file that holds it; None when every core is taken or affinity is not supported."""
    if not cores or not hasattr(os, "sched_setaffinity"):
        return None
    for core in sorted(cores):
        handle = try_lock(folder / f"cpu-{core}.lock")
        if handle is not None:
            return core, handle
    return None


def pin_thread(cores: frozenset[int]) -> None:
    """Run the calling thread on ``cores`` only (Linux applies affinity per thread; threads
    it starts later inherit it). Nothing happens where that is not supported."""
    if cores and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, cores)
        except OSError:  # a core taken away by a container's cpuset meanwhile
            pass
