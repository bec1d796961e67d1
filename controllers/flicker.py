"""Mains flicker: exposure times that integrate whole periods of the lamps' ripple, and a
detector of the ripple from the frames themselves.

Lamps on an AC supply of f Hz flicker at 2f (the light follows |sin|): an exposure time that is a
whole multiple of the half-period h = 1 / (2f) integrates the same light whatever its phase, so
consecutive frames stop pulsing (libcamera's ``AeFlickerPeriod`` does the same). Times shorter
than h cannot avoid the ripple and are left alone; longer ones are rounded down to a multiple of
h and the gain makes up the difference, within its cap.

The detector fits a sinusoid at 2f to the brightness of consecutive frames of nearly the same
exposure (plus a term in the exposure for the controller's small steps), by least squares on the
frames' own timestamps, for f = 50 and 60 Hz. Sampling aliases the ripple: at 30 frames/s,
100 Hz shows as 10 Hz, but 120 Hz folds onto 0 Hz and is invisible — such a case reports
nothing, rather than guess.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from lightwell.controllers.types import CameraSettings

MAINS_HZ = (50, 60)


def half_period_us(mains_hz: float) -> float:
    """Half a mains period in µs: the period of the lamps' light ripple (10 000 µs at 50 Hz)."""
    return 1e6 / (2.0 * mains_hz)


def avoid_flicker(settings: CameraSettings, mains_hz: float, gain_max_db: float
                  ) -> CameraSettings:
    """``settings`` with an exposure time of at least one half-period rounded down to a whole
    number of half-periods, the gain raised by the ratio (at most to ``gain_max_db``)."""
    if not mains_hz:
        return settings
    h = half_period_us(mains_hz)
    t = settings.exposure_us
    if t < h:
        return settings
    snapped = math.floor(t / h + 1e-9) * h
    gain_db = min(settings.gain_db + 20.0 * math.log10(t / snapped), gain_max_db)
    return CameraSettings(snapped, max(settings.gain_db, gain_db))


@dataclass(frozen=True)
class RippleFit:
    """Amplitude of the sinusoid at ``ripple_hz`` relative to the mean, and its noise floor."""

    mains_hz: int
    relative_amplitude: float
    noise_floor: float


def fit_ripple(t_s: np.ndarray, brightness: np.ndarray, ripple_hz: float,
               log_exposure: np.ndarray | None = None) -> tuple[float, float]:
    """(amplitude / mean, amplitude's 1-sigma noise / mean) of the least-squares fit
    b(t) = c + a·cos(2π f t) + s·sin(2π f t) [+ k·log2 e(t)]; (0, inf) when the samples cannot
    tell (the ripple aliased onto a constant). The exposure term absorbs the small steps a
    controller makes meanwhile (a local, linearised response)."""
    phase = 2.0 * math.pi * ripple_hz * (t_s - t_s[0])
    columns = [np.ones_like(phase), np.cos(phase), np.sin(phase)]
    if log_exposure is not None and np.ptp(log_exposure) > 1e-9:
        columns.append(log_exposure - log_exposure.mean())
    design = np.column_stack(columns)
    if np.linalg.matrix_rank(design, tol=1e-6 * len(t_s)) < len(columns):
        return 0.0, math.inf
    coef, *_ = np.linalg.lstsq(design, brightness, rcond=None)
    mean = float(coef[0])
    if mean <= 0:
        return 0.0, math.inf
    residual = brightness - design @ coef
    sigma = float(np.std(residual)) * math.sqrt(2.0 / max(1, len(t_s) - len(columns)))
    return float(math.hypot(coef[1], coef[2])) / mean, sigma / mean


class FlickerDetector:
    """Mains frequency of the lamps lighting one camera's frames, from their brightness ripple.

    Feed every frame (:meth:`add`); :meth:`detect` looks at the newest run of at least
    ``min_frames`` frames whose exposure values stay within ``span_stops`` of each other and
    whose exposure is short enough to show the ripple (under half a half-period of 60 Hz).
    """

    def __init__(self, min_frames: int = 30, threshold: float = 0.02,
                 span_stops: float = 1.0 / 3.0) -> None:
        self.min_frames = min_frames
        self.threshold = threshold
        self.span_stops = span_stops
        self._frames: deque[tuple[float, float, CameraSettings]] = deque(maxlen=4 * min_frames)

    def add(self, time_s: float, brightness: float, settings: CameraSettings) -> None:
        value = settings.exposure_value_us
        while self._frames and abs(math.log2(self._frames[0][2].exposure_value_us / value)) \
                > self.span_stops:
            self._frames.popleft()  # an exposure far from this one: measured afresh
        self._frames.append((time_s, brightness, settings))

    def fits(self) -> list[RippleFit]:
        if len(self._frames) < self.min_frames:
            return []
        if self._frames[-1][2].exposure_us > half_period_us(max(MAINS_HZ)) / 2:
            return []  # a long exposure averages the ripple away: nothing to see
        t = np.array([f[0] for f in self._frames])
        b = np.array([f[1] for f in self._frames])
        log_e = np.log2([f[2].exposure_value_us for f in self._frames])
        return [RippleFit(hz, *fit_ripple(t, b, 2.0 * hz, log_e)) for hz in MAINS_HZ]

    def detect(self) -> int | None:
        """50 or 60 when one candidate's ripple is clearly there (above ``threshold`` and five
        times its noise) and the other's is not; None otherwise."""
        found = [f for f in self.fits()
                 if f.relative_amplitude > max(self.threshold, 5.0 * f.noise_floor)]
        return found[0].mains_hz if len(found) == 1 else None
