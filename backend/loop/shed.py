"""Load shedding: when cycles overrun the frame period, the dashboard's share of the loop goes
first.

A cycle overruns when it ends after its frames' successors were due (the oldest frame of the
cycle is more than one frame period old on the rig's clock) or when frames were missed. Each
overrun raises the shedding level by one (up to :data:`MAX_LEVEL`); ``recover_cycles`` cycles
in a row on time lower it by one. At level ``n`` the optional work — thumbnails for the
dashboard and controller diagnostics — runs at ``2**-n`` of its rate; grabbing, observing,
the controller, the outputs and the samples never do less. ``shed`` counts the thumbnails and
diagnostics not made because of it.

In virtual time (``lightwell evaluate``) a cycle takes no time on the rig's clock, so nothing
is ever shed there.
"""

from __future__ import annotations

from collections.abc import Mapping

from lightwell.hardware.base import Frame

MAX_LEVEL = 3  # thumbnails 8 Hz → 1 Hz at most


class FramePeriod:
    """The cameras' frame period, from consecutive frames' timestamps and sequence numbers (the
    fastest camera's, smoothed)."""

    def __init__(self) -> None:
        self._last: dict[str, tuple[int, float]] = {}
        self.period_s: float | None = None

    def update(self, frames: Mapping[str, Frame]) -> float | None:
        estimates = []
        for cam_id, frame in frames.items():
            last = self._last.get(cam_id)
            if last is not None and frame.sequence > last[0]:
                step_s = (frame.timestamp_s - last[1]) / (frame.sequence - last[0])
                if step_s > 0:
                    estimates.append(step_s)
            self._last[cam_id] = (frame.sequence, frame.timestamp_s)
        if estimates:
            step_s = min(estimates)
            self.period_s = step_s if self.period_s is None else (
                0.9 * self.period_s + 0.1 * step_s)
        return self.period_s


class Shedder:
    """The shedding level and its counters (see the module)."""

    def __init__(self, recover_cycles: int = 90) -> None:
        self.recover_cycles = recover_cycles
        self.level = 0
        self.overruns = 0  # cycles that overran
        self.shed = 0  # thumbnails and diagnostics not made because of the level
        self._on_time = 0

    @property
    def rate_factor(self) -> float:
        """The fraction of the optional work's rate that is kept."""
        return 2.0 ** -self.level

    def end_of_cycle(self, lag_s: float | None, period_s: float | None, missed: int) -> bool:
        """Record one cycle: ``lag_s``, how old its oldest frame is at its end; ``missed``,
        frames skipped. Returns whether it overran."""
        overrun = missed > 0 or (lag_s is not None and period_s is not None
                                 and lag_s > period_s)
        if overrun:
            self.overruns += 1
            self._on_time = 0
            self.level = min(MAX_LEVEL, self.level + 1)
        else:
            self._on_time += 1
            if self.level and self._on_time >= self.recover_cycles:
                self.level -= 1
                self._on_time = 0
        return overrun
