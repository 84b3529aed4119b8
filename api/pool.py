"""Bounded thread pools for CPU-bound calls (numpy/scipy release the GIL in LAPACK).

At most ``workers`` jobs run and ``queue_limit`` wait; a submission beyond that raises
:class:`api.errors.PoolFull` at once (mapped to 429 with Retry-After) instead of stalling.

The service has two: the default pool (settings ``workers``, ``queue_limit``) for evaluations,
mesh uploads and hand imports, and the plan pool (``plan_workers``, ``plan_queue_limit``) for
plans and their drawings, so that multi-second plans never hold up millisecond evaluations.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Request

from api.errors import PoolFull

__all__ = ["PlanPoolDep", "PoolDep", "WorkerPool", "get_plan_pool", "get_pool"]

T = TypeVar("T")


class WorkerPool:
    """``workers`` threads and room for ``queue_limit`` waiting jobs.

    Parameters
    ----------
    workers, queue_limit
        Threads, and jobs that may wait beyond the busy threads.
    retry_after
        Seconds, the Retry-After of the 429 when full.
    name
        The pool's name: its metrics label (``pool="default"``) and its threads' prefix.
    busy
        The detail of the 429, formatted with ``capacity`` (workers + queue slots).
    initializer
        Called in each thread as it starts (:mod:`api.affinity` pins it to a core).
    """

    def __init__(
        self,
        workers: int,
        queue_limit: int,
        retry_after: int = 1,
        *,
        name: str = "default",
        busy: str = "the service is busy ({capacity} jobs running or queued)",
        initializer: Callable[[], None] | None = None,
    ):
        self.workers = workers
        self.capacity = workers + queue_limit
        self.retry_after = retry_after
        self.name = name
        self.busy = busy
        self._executor = ThreadPoolExecutor(
            max_workers=workers, thread_name_prefix=f"grasp-pool-{name}", initializer=initializer
        )
        self._slots = threading.BoundedSemaphore(self.capacity)
        self._lock = threading.Lock()
        self._pending = 0
        self._running = 0
        self.rejected = 0
        self.listener: Callable[[bool], None] | None = None
        """Called after each change of the counts, under the pool's lock, with whether a job
        was refused (:meth:`api.metrics.Metrics.watch`)."""

    def _changed(self, refused: bool = False) -> None:
        if self.listener is not None:
            self.listener(refused)

    @property
    def pending(self) -> int:
        """Jobs accepted and not finished (running + queued)."""
        return self._pending

    @property
    def running(self) -> int:
        return self._running

    @property
    def queued(self) -> int:
        return max(0, self._pending - self._running)

    def submit(self, fn: Callable[..., T], *args: Any) -> Future[T]:
        """Start ``fn(*args)`` or raise :class:`PoolFull`."""
        if not self._slots.acquire(blocking=False):
            with self._lock:
                self.rejected += 1
                self._changed(refused=True)
            raise PoolFull(
                self.busy.format(capacity=self.capacity) + "; retry later", self.retry_after
            )
        with self._lock:
            self._pending += 1
            self._changed()

        def job() -> T:
            with self._lock:
                self._running += 1
                self._changed()
            try:
                return fn(*args)
            finally:
                with self._lock:
                    self._running -= 1
                    self._pending -= 1
                    self._changed()
                self._slots.release()

        try:
            return self._executor.submit(job)
        except RuntimeError:  # shut down
            with self._lock:
                self._pending -= 1
                self._changed()
            self._slots.release()
            raise

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """Await ``fn(*args)`` run in the pool."""
        return await asyncio.wrap_future(self.submit(fn, *args))

    def shutdown(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)


async def get_pool(request: Request) -> WorkerPool:
    """The worker pool of the app serving the request (a FastAPI dependency)."""
    return request.app.state.pool


PoolDep = Annotated[WorkerPool, Depends(get_pool)]


async def get_plan_pool(request: Request) -> WorkerPool:
    """The plan pool of the app serving the request: plans, their PNG and GLB (a FastAPI
    dependency)."""
    return request.app.state.plan_pool


PlanPoolDep = Annotated[WorkerPool, Depends(get_plan_pool)]
