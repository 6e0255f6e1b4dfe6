"""A bounded queue of pending requests that serves the newest first.

A controller wants the pose of now, not of a query it sent three control periods ago: when
requests come faster than the estimator answers, the newest is answered next and the oldest
are pushed out (and told so) once the queue is full or they have waited too long. Latency
and memory stay bounded whatever the load.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field

from bridge.origin import Origin
from bridge.protocol import Request


@dataclass(frozen=True)
class Job:
    """A request waiting for an answer: when it arrived (time.monotonic() seconds) and the
    client it came from, where the reply goes."""

    request: Request
    received: float
    origin: Origin = field(compare=False)


class Backlog:
    """Newest-first queue of at most `capacity` jobs; thread-safe."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"a backlog holds at least 1 request, not {capacity}")
        self.capacity = capacity
        self._jobs: deque[Job] = deque()
        self._ready = threading.Condition()

    def __len__(self) -> int:
        with self._ready:
            return len(self._jobs)

    def put(self, job: Job) -> list[Job]:
        """Queue `job`; returns the jobs pushed out to make room (oldest first)."""
        with self._ready:
            self._jobs.append(job)
            evicted = [self._jobs.popleft() for _ in range(len(self._jobs) - self.capacity)]
            self._ready.notify()
        return evicted

    def take(self, timeout: float) -> Job | None:
        """The newest job, waiting up to `timeout` seconds for one; None if none came."""
        with self._ready:
            if not self._jobs and not self._ready.wait(timeout):
                return None
            return self._jobs.pop() if self._jobs else None

    def expire(self, deadline: float) -> list[Job]:
        """Remove and return the jobs that arrived before `deadline` (monotonic seconds)."""
        with self._ready:
            old = [j for j in self._jobs if j.received < deadline]
            if old:
                self._jobs = deque(j for j in self._jobs if j.received >= deadline)
            return old
