"""The loop's clock: virtual in evaluation (the simulator's :class:`SimClock`, which grabs
advance), Unix time on real rigs (:class:`WallClock`). Frame times and stored samples are on it."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    real_time: bool  # False: virtual time, which grabs advance (the simulator's evaluation)

    def now_s(self) -> float: ...

    def sleep_until(self, t_s: float) -> float: ...


class WallClock:
    """Unix time: the loop clock of real rigs (frame times and stored samples)."""

    real_time = True

    def now_s(self) -> float:
        return time.time()

    def sleep_until(self, t_s: float) -> float:
        delay = t_s - time.time()
        if delay > 0:
            time.sleep(delay)
        return time.time()
