"""The duty that lit a frame, from the light's status readings and the frame's timestamps.

The loop reads the light's status once a cycle: the duty its driver applies at that moment
(``LightStatus.duty``; with a CAN delay and a soft-start ramp it lags the command). A frame was
exposed over ``[timestamp_s, timestamp_s + exposure]`` (hardware/base.py: the timestamp is the
capture time on the rig's clock), usually *before* the cycle that handles it, and the duty may
have moved meanwhile: the controller must pair the frame's brightness with the duty in force
during that window, not with the status read at cycle time.

:class:`LightStatusHistory` keeps the readings ``(t_s, duty)`` of the last ``keep_s`` seconds and
reads the applied duty as piecewise linear between two readings (a ramping driver moves
continuously; a step that happened somewhere between two readings is spread over the interval,
the readings cannot say when), equal to the oldest reading before it and to the newest after it
(a duty cannot be known before the light reports it). :meth:`LightStatusHistory.mean_over` is the
exact time-average of that over a window — the duty a frame integrated over its exposure.
"""

from __future__ import annotations

import bisect
import math

import numpy as np


class LightStatusHistory:
    """Timestamped duty readings of one light (bounded by age and count)."""

    def __init__(self, keep_s: float = 10.0, max_readings: int = 4096) -> None:
        if not (math.isfinite(keep_s) and keep_s > 0):
            raise ValueError(f"keep_s must be a positive number of seconds, got {keep_s!r}")
        if max_readings < 1:
            raise ValueError(f"max_readings must be >= 1, got {max_readings!r}")
        self.keep_s = float(keep_s)
        self.max_readings = int(max_readings)
        self._t: list[float] = []
        self._duty: list[float] = []

    def __len__(self) -> int:
        return len(self._t)

    def clear(self) -> None:
        self._t.clear()
        self._duty.clear()

    def record(self, t_s: float, duty: float) -> None:
        """A reading: the light applied ``duty`` (0..1) at ``t_s``.

        A reading older than the newest one (a clock stepped back) drops the readings after it,
        so the history stays in time order.
        """
        t, d = float(t_s), float(duty)
        if not (math.isfinite(t) and math.isfinite(d)):
            raise ValueError(f"a duty reading needs a finite time and duty, got {t_s!r}, {duty!r}")
        if self._t and t < self._t[-1]:
            k = bisect.bisect_left(self._t, t)
            del self._t[k:], self._duty[k:]
        if self._t and t == self._t[-1]:  # a second reading at the same instant replaces it
            self._duty[-1] = d
        else:
            self._t.append(t)
            self._duty.append(d)
        old = bisect.bisect_left(self._t, t - self.keep_s)
        old = max(old, len(self._t) - self.max_readings)
        if old > 0:
            del self._t[:old], self._duty[:old]

    def at(self, t_s: float) -> float | None:
        """The applied duty at ``t_s`` (None before any reading)."""
        if not self._t:
            return None
        return float(np.interp(t_s, self._t, self._duty))

    def mean_over(self, start_s: float, end_s: float) -> float | None:
        """The time-average applied duty over ``[start_s, end_s]`` (None before any reading);
        a window of zero length reads :meth:`at` its instant."""
        if not self._t:
            return None
        if not (math.isfinite(start_s) and math.isfinite(end_s)) or end_s < start_s:
            raise ValueError(f"window must be finite with start <= end, got [{start_s}, {end_s}]")
        if end_s == start_s:
            return self.at(start_s)
        lo = bisect.bisect_right(self._t, start_s)
        hi = bisect.bisect_left(self._t, end_s)
        # the interpolant is linear between these breakpoints: the trapezoid rule is exact
        ts = np.array([start_s, *self._t[lo:hi], end_s])
        ds = np.interp(ts, self._t, self._duty)
        area = float(np.sum(0.5 * (ds[1:] + ds[:-1]) * np.diff(ts)))
        return area / (end_s - start_s)

    def lit_frame(self, timestamp_s: float, exposure_us: float) -> float | None:
        """The duty that lit a frame exposed from ``timestamp_s`` for ``exposure_us``."""
        return self.mean_over(timestamp_s, timestamp_s + max(float(exposure_us), 0.0) * 1e-6)
