"""The windowed-integral PID of seed 000, Eq. 5.

    u(t) = Kp·e(t) + (Ki / Δt) · ∫_{t−δt}^{t} e dt + Kd · de/dt

The integral runs over the last ``window`` samples only (δt = 10 in the paper: "the system will use
the last ten values") and is divided by Δt, the time between the oldest and the newest sample of
that window, so the I term is Ki times the time-average error of the window. Time is an argument;
nothing here reads a clock.

Beyond the equation, following simple-pid: output limits with anti-windup (a sample that would push
a saturated output further into its limit is not added to the window), derivative on measurement
(no kick when the set point changes), ``reset`` for bumpless transfer, and the P, I and D
components of the last update exposed for plots.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import pairwise

from pydantic import BaseModel, ConfigDict, Field

MAX_GAIN = 100.0  # any gain above would only saturate the output (and 1e308 overflows it)


class PIDGains(BaseModel):
    """Gains and window of one PID (seed 000: k_l = [3e-3, 1e-4, 1e-4], δt = 10)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    kp: float = Field(3e-3, ge=0, le=MAX_GAIN)
    ki: float = Field(1e-4, ge=0, le=MAX_GAIN)
    kd: float = Field(1e-4, ge=0, le=MAX_GAIN)
    window: int = Field(10, ge=1, le=10_000,
                        description="δt: number of past samples in the integral")


@dataclass
class PIDComponents:
    p: float = 0.0
    i: float = 0.0
    d: float = 0.0
    output: float = 0.0


class WindowedPID:
    """PID with the integral over the last ``window`` samples divided by their time span Δt."""

    def __init__(
        self,
        gains: PIDGains,
        output_min: float = -math.inf,
        output_max: float = math.inf,
    ) -> None:
        if output_min > output_max:
            raise ValueError("output_min must be <= output_max")
        self.gains = gains
        self.output_min = output_min
        self.output_max = output_max
        self._samples: deque[tuple[float, float]] = deque(maxlen=gains.window)
        self._last_measurement: tuple[float, float] | None = None
        self.components = PIDComponents()

    def reset(self) -> None:
        """Forget the past: empty window, no derivative history (bumpless restart)."""
        self._samples.clear()
        self._last_measurement = None
        self.components = PIDComponents()

    def integral_term(self, samples: list[tuple[float, float]]) -> float:
        """(1/Δt)·∫ e dt over ``samples`` by the trapezoid rule (Eq. 5, second term, without Ki).

        With a single sample (Δt = 0) this is that sample's error, the limit of the mean.
        """
        if not samples:
            return 0.0
        if len(samples) == 1:
            return samples[0][1]
        span_s = samples[-1][0] - samples[0][0]
        if span_s <= 0:
            return sum(e for _, e in samples) / len(samples)
        area = 0.0
        for (t0, e0), (t1, e1) in pairwise(samples):
            area += 0.5 * (e0 + e1) * (t1 - t0)
        return area / span_s

    def update(
        self, error: float, now_s: float, measurement: float | None = None
    ) -> float:
        """Advance with ``error`` = set point − measurement at time ``now_s``; return u(t).

        ``measurement`` enables derivative-on-measurement; without it the derivative is taken on
        the error.
        """
        if not (math.isfinite(error) and math.isfinite(now_s)):
            raise ValueError(f"error and now_s must be finite, got {error!r}, {now_s!r}")
        if self._samples and now_s < self._samples[-1][0]:
            raise ValueError(f"time went backwards: {now_s} < {self._samples[-1][0]}")
        g = self.gains
        # derivative: on measurement when given (no set-point kick), else on error
        signal = -measurement if measurement is not None else error
        d = 0.0
        if self._last_measurement is not None:
            t_prev, s_prev = self._last_measurement
            if now_s > t_prev:
                d = g.kd * (signal - s_prev) / (now_s - t_prev)
        self._last_measurement = (now_s, signal)

        candidate = [*self._samples, (now_s, error)][-g.window :]
        p = g.kp * error
        i = g.ki * self.integral_term(candidate)
        raw = p + i + d
        out = min(max(raw, self.output_min), self.output_max)
        saturated_up = raw > self.output_max and error > 0
        saturated_down = raw < self.output_min and error < 0
        if saturated_up or saturated_down:
            # anti-windup: keep the window as it was, so the integral does not grow into the limit
            # the output stays at its limit; the I component shown is the window's
            i = g.ki * self.integral_term(list(self._samples))
        else:
            self._samples.append((now_s, error))
        self.components = PIDComponents(p=p, i=i, d=d, output=out)
        return out
