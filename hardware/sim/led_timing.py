"""LED latency: a duty command reaches the driver after a CAN delay, then the output ramps.

A command to duty ``d`` at time ``t_c`` changes nothing until ``t_s = t_c + can_delay_ms``; from
there the applied duty moves linearly from whatever it was at ``t_s`` to ``d`` over ``ramp_ms``
(a fixed ramp time, as a driver's soft-start), and stays at ``d``. A later command starts its own
ramp, after its own delay, from the level reached at its start: the applied duty at time t is a
function of the whole command history, which :class:`DutyHistory` keeps (bounded).

With both times zero the applied duty at t is simply the latest command given at or before t.
"""

from __future__ import annotations

import bisect

from pydantic import BaseModel, ConfigDict, Field


class LedTiming(BaseModel):
    """CAN delay before a duty change starts, then a linear ramp of ``ramp_ms``."""

    model_config = ConfigDict(extra="forbid")

    can_delay_ms: float = Field(0.0, ge=0.0, le=10_000.0)
    ramp_ms: float = Field(0.0, ge=0.0, le=10_000.0)

    @property
    def instant(self) -> bool:
        return self.can_delay_ms == 0.0 and self.ramp_ms == 0.0


class DutyHistory:
    """Commanded duty → applied duty at any time (see the module doc).

    Ramps are stored as (start_s, from_duty, to_duty); ``keep`` bounds how many are kept (the
    oldest are dropped, so times before the oldest kept ramp read its starting level).
    """

    def __init__(self, timing: LedTiming, initial_duty: float = 0.0, keep: int = 16384) -> None:
        self.delay_s = timing.can_delay_ms * 1e-3
        self.ramp_s = timing.ramp_ms * 1e-3
        self.keep = int(keep)
        self.commanded = float(initial_duty)
        self._starts: list[float] = []
        self._ramps: list[tuple[float, float]] = []  # (from, to) of the ramp starting there
        self._initial = float(initial_duty)

    def command(self, t_s: float, duty: float) -> None:
        """Duty ``duty`` commanded at ``t_s`` (times must not go backwards)."""
        duty = float(duty)
        if duty == self.commanded:
            return
        start = t_s + self.delay_s
        if self._starts and start < self._starts[-1]:
            raise ValueError(f"command at {t_s} s is earlier than a previous one")
        if self._starts and start == self._starts[-1]:  # superseded before it began
            self._starts.pop()
            self._ramps.pop()
        frm = self.at(start)
        self._starts.append(start)
        self._ramps.append((frm, duty))
        self.commanded = duty
        if len(self._starts) > self.keep:
            drop = len(self._starts) - self.keep
            self._initial = self._ramps[drop][0]
            del self._starts[:drop], self._ramps[:drop]

    def at(self, t_s: float) -> float:
        """The applied duty at ``t_s``."""
        k = bisect.bisect_right(self._starts, t_s) - 1
        if k < 0:
            return self._initial
        frm, to = self._ramps[k]
        elapsed = t_s - self._starts[k]
        if self.ramp_s <= 0.0 or elapsed >= self.ramp_s:
            return to
        return frm + (to - frm) * (elapsed / self.ramp_s)
