"""Logging that a flood of bad input cannot turn into a flood of log lines."""

from __future__ import annotations

import logging
import threading
import time


class RateLimitedLog:
    """Logs at most `per_second` messages a second; says how many it left out.

    Thread-safe: the server's threads share one.
    """

    def __init__(self, log: logging.Logger, per_second: int = 10) -> None:
        self.log = log
        self.per_second = per_second
        self._lock = threading.Lock()
        self._window = 0.0
        self._count = 0
        self._suppressed = 0

    def __call__(self, level: int, msg: str, *args: object) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._window >= 1.0:
                if self._suppressed:
                    self.log.log(level, "… %d similar messages left out", self._suppressed)
                self._window, self._count, self._suppressed = now, 0, 0
            self._count += 1
            if self._count > self.per_second:
                self._suppressed += 1
                return
        self.log.log(level, msg, *args)
