"""A bounded thread pool for CPU-bound calls (numpy/scipy release the GIL in LAPACK).

At most ``workers`` jobs run and ``queue_limit`` wait; a submission beyond that raises
:class:`api.errors.PoolFull` at once (mapped to 429 with Retry-After) instead of stalling.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Request

from api.errors import PoolFull

__all__ = ["PoolDep", "WorkerPool", "get_pool"]

T = TypeVar("T")


class WorkerPool:
    """``workers`` threads and room for ``queue_limit`` waiting jobs."""

    def __init__(self, workers: int, queue_limit: int, retry_after: int = 1):
        self.workers = workers
        self.capacity = workers + queue_limit
        self.retry_after = retry_after
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="grasp-pool")
        self._slots = threading.BoundedSemaphore(self.capacity)
        self._lock = threading.Lock()
        self._pending = 0
        self._running = 0
        self.rejected = 0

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
            raise PoolFull(
                f"the service is busy ({self.capacity} jobs running or queued); retry later",
                self.retry_after,
            )
        with self._lock:
            self._pending += 1

        def job() -> T:
            with self._lock:
                self._running += 1
            try:
                return fn(*args)
            finally:
                with self._lock:
                    self._running -= 1
                    self._pending -= 1
                self._slots.release()

        try:
            return self._executor.submit(job)
        except RuntimeError:  # shut down
            with self._lock:
                self._pending -= 1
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
