"""The robot's speed and yaw rate over time, from a scene's base values and its speed changes.

Each :class:`~hardware.sim.events.SpeedChange` ramps the value linearly from what it is at the
change's ``at_s`` to the new value over ``ramp_s`` (a change that starts during an earlier ramp
cuts it short). Between knots the value is linear, so its integral — the travel in metres, the
yaw in degrees — is exact (trapezoids).
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable

from lightwell.hardware.sim.events import Event, SpeedChange


class Ramp:
    """A piecewise-linear function of time with its exact integral from 0."""

    def __init__(self, start: float, changes: Iterable[tuple[float, float, float]]) -> None:
        """``changes``: (at_s, value, ramp_s), in any order."""
        self._t, self._v = [0.0], [float(start)]
        for at_s, value, ramp_s in sorted(changes):
            now = self.value(at_s)
            while len(self._t) > 1 and self._t[-1] > at_s:  # cut an unfinished ramp short
                self._t.pop()
                self._v.pop()
            self._t += [at_s, at_s + ramp_s]
            self._v += [now, float(value)]
        self._area = [0.0]
        for i in range(1, len(self._t)):
            dt = self._t[i] - self._t[i - 1]
            self._area.append(self._area[-1] + 0.5 * (self._v[i] + self._v[i - 1]) * dt)

    def value(self, t_s: float) -> float:
        i = bisect.bisect_right(self._t, t_s)
        if i == 0:
            return self._v[0]
        if i == len(self._t):
            return self._v[-1]
        t0, t1, v0, v1 = self._t[i - 1], self._t[i], self._v[i - 1], self._v[i]
        return v0 + (v1 - v0) * (t_s - t0) / (t1 - t0) if t1 > t0 else v1

    def integral(self, t_s: float) -> float:
        """∫₀ᵗ value dt (before 0: the start value times t)."""
        if t_s <= 0.0:
            return self._v[0] * t_s
        i = bisect.bisect_right(self._t, t_s) - 1
        t0, v0 = self._t[i], self._v[i]
        return self._area[i] + 0.5 * (v0 + self.value(t_s)) * (t_s - t0)


class MotionProfile:
    """Speed (m/s) and yaw rate (°/s) of the robot: ``speed_mps``/``yaw_rate_deg_s`` at first,
    then as the scene's :class:`SpeedChange` events set them."""

    def __init__(self, speed_mps: float, yaw_rate_deg_s: float,
                 events: Iterable[Event] = ()) -> None:
        changes = [e for e in events if isinstance(e, SpeedChange)]
        self.changes = changes
        self._speed = Ramp(speed_mps, [(e.at_s, e.speed_mps, e.ramp_s) for e in changes
                                       if e.speed_mps is not None])
        self._yaw = Ramp(yaw_rate_deg_s, [(e.at_s, e.yaw_rate_deg_s, e.ramp_s) for e in changes
                                          if e.yaw_rate_deg_s is not None])

    @property
    def turns(self) -> bool:
        return any(v != 0.0 for v in self._yaw._v)

    def speed_mps(self, t_s: float) -> float:
        return self._speed.value(t_s)

    def travel_m(self, t_s: float) -> float:
        return self._speed.integral(t_s)

    def yaw_rate_deg_s(self, t_s: float) -> float:
        return self._yaw.value(t_s)

    def yaw_deg(self, t_s: float) -> float:
        return self._yaw.integral(t_s)
