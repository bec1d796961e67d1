"""How many control cycles a command takes to show in the frames, measured from their metadata.

A camera applies new settings a few frames after they are sent (seed 001: two frames on its FLIR
cameras) and reports in each frame the settings that produced it; a light reaches its new duty
after its driver's delay and ramp, and each observation carries the duty that lit the frame
(``Observation.duty``). The two delays differ, so a duty change and the exposure change meant to
cancel it (the feed-forward of ``pid-consensus``) reach different frames unless one of them is
held back by the difference. :class:`LagEstimator` measures one such delay: it keeps, cycle by
cycle, what was commanded and what the frame handled in that cycle showed, and picks the lag D
(in cycles) for which the frames best repeat the commands, shown(k) ≈ commanded(k − D). It needs
the commands to have moved (a steady command fits every lag); until then, and whenever the match
is not clearly better than at the other lags, the last estimate (first the prior) stands.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

ESTIMATE_EVERY = 3
"""Cycles between two estimates once the delay has been measured."""


class LagEstimator:
    """Delay in cycles between a command sequence and what the frames show of it."""

    def __init__(self, prior: int, max_lag: int = 8, window: int = 60,
                 min_change: float = 0.02) -> None:
        if not 1 <= prior <= max_lag:
            raise ValueError(f"prior must be within 1..{max_lag}, got {prior}")
        self.lag = int(prior)
        self.max_lag = int(max_lag)
        self.window = int(window)
        self.min_change = float(min_change)
        self._commanded: deque[float | None] = deque(maxlen=window + max_lag)
        self._shown: deque[float | None] = deque(maxlen=window + max_lag)
        self.measured = False
        self._cycles = 0

    def reset(self) -> None:
        self._commanded.clear()
        self._shown.clear()

    def cycle(self, shown: float | None, commanded: float | None) -> int:
        """One control cycle: the value the handled frame showed (None: no frame) and the value
        commanded at the end of the cycle. Returns the current estimate."""
        self._shown.append(shown if shown is None or math.isfinite(shown) else None)
        self._commanded.append(commanded if commanded is None or math.isfinite(commanded)
                               else None)
        self._cycles += 1
        # every cycle until measured; then now and then (a delay does not change frame to frame)
        if not self.measured or self._cycles % ESTIMATE_EVERY == 0:
            self._estimate()
        return self.lag

    def _estimate(self) -> None:
        n = len(self._shown)
        if n < 5:
            return
        shown = np.array([np.nan if v is None else v for v in self._shown])
        commanded = np.array([np.nan if v is None else v for v in self._commanded])
        costs = []
        for lag in range(1, self.max_lag + 1):
            k0 = max(lag, n - self.window)
            s, c = shown[k0:], commanded[k0 - lag:n - lag]
            both = np.isfinite(s) & np.isfinite(c)
            if np.count_nonzero(both) < 4 or np.ptp(c[both]) < self.min_change:
                return  # too little, or a steady command: every lag fits it
            costs.append(float(np.mean(np.abs(s[both] - c[both]))))
        best = int(np.argmin(costs))
        others = [c for i, c in enumerate(costs) if i != best]
        if others and costs[best] < 0.5 * min(others):
            self.lag = best + 1
            self.measured = True
