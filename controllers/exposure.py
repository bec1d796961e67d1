"""Exposure values, limits and staged exposure plans.

The exposure value e = t · 10^(g/20) (seed 001, Section IV-A) combines exposure time t and analog
gain g (dB). An :class:`ExposurePlan` maps an exposure value back to (exposure_us, gain_db) the way
libcamera's exposure modes do (``exposure_mode_helper.cpp``) and as seed 001, Section IV-F-1
describes: for each stage i in turn, first the time ramps up to stage i's time at the gain reached
so far, then the gain ramps up to stage i's gain at that time.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, overload

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lightwell.controllers.flicker import avoid_flicker
from lightwell.controllers.types import CameraSettings


@overload
def exposure_value_us(exposure_us: float, gain_db: float) -> float: ...
@overload
def exposure_value_us(exposure_us: NDArray[np.float64],
                      gain_db: NDArray[np.float64]) -> NDArray[np.float64]: ...
def exposure_value_us(exposure_us: float | NDArray[np.float64],
                      gain_db: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """e = t · 10^(g/20) (seed 001, Section IV-A); of each element, for arrays."""
    return exposure_us * 10.0 ** (gain_db / 20.0)


@overload
def gain_factor(gain_db: float) -> float: ...
@overload
def gain_factor(gain_db: NDArray[np.float64]) -> NDArray[np.float64]: ...
def gain_factor(gain_db: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """Linear amplitude factor of a gain in dB (of each element, for an array)."""
    return 10.0 ** (gain_db / 20.0)


#: Bounds of any exposure time or gain a model accepts (10 s; 60 dB): finite, as every float
#: of every model here (``allow_inf_nan=False``).
MAX_EXPOSURE_US = 1e7
MAX_GAIN_DB = 60.0
StageExposureUs = Annotated[float, Field(gt=0, le=MAX_EXPOSURE_US)]
StageGainDb = Annotated[float, Field(ge=0, le=MAX_GAIN_DB)]
#: One (exposure_us, gain_db) stage of an exposure plan.
Stage = tuple[StageExposureUs, StageGainDb]
MAX_STAGES = 32


class ExposureLimits(BaseModel):
    """Operating caps. Defaults are seed 000's: 6000 µs (motion blur) and 17 dB (noise)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    exposure_min_us: float = Field(20.0, gt=0, le=MAX_EXPOSURE_US)
    exposure_max_us: float = Field(6000.0, gt=0, le=MAX_EXPOSURE_US)
    gain_min_db: float = Field(0.0, ge=0, le=MAX_GAIN_DB)
    gain_max_db: float = Field(17.0, ge=0, le=MAX_GAIN_DB)
    flicker_hz: Literal[0, 50, 60, "auto"] = Field(
        0, description="mains frequency of the lamps (exposure times >= its half-period snap "
                       "to whole half-periods); 'auto': detected from the frames; 0: off")
    max_blur_px: float = Field(
        1.5, gt=0, le=100, description="motion blur allowed (px): with the robot's motion known "
        "the loop caps exposure times at max_blur_px / image speed (controllers/motion_blur.py)")
    motion_cap_us: float | None = Field(
        None, gt=0, le=MAX_EXPOSURE_US, description="exposure-time cap for motion blur, set by "
        "the loop from the robot's motion (None: none); plans cut longer times to it and the "
        "gain makes up, and exposure_cap_us is the lower of it and exposure_max_us")

    @property
    def mains_hz(self) -> int:
        """The mains frequency plans avoid now (0 while 'auto' has detected nothing)."""
        return self.flicker_hz if isinstance(self.flicker_hz, int) else 0

    @model_validator(mode="after")
    def _ordered(self) -> ExposureLimits:
        if self.exposure_max_us < self.exposure_min_us:
            raise ValueError("exposure_max_us must be >= exposure_min_us")
        if self.gain_max_db < self.gain_min_db:
            raise ValueError("gain_max_db must be >= gain_min_db")
        return self

    @property
    def exposure_cap_us(self) -> float:
        """The longest exposure time in force: exposure_max_us, or the motion cap when lower
        (never below exposure_min_us)."""
        if self.motion_cap_us is None:
            return self.exposure_max_us
        return min(self.exposure_max_us, max(self.motion_cap_us, self.exposure_min_us))

    @property
    def motion_limited(self) -> bool:
        """True while motion blur, not exposure_max_us, caps the exposure time."""
        return self.exposure_cap_us < self.exposure_max_us

    @property
    def min_value_us(self) -> float:
        return exposure_value_us(self.exposure_min_us, self.gain_min_db)

    @property
    def max_value_us(self) -> float:
        return exposure_value_us(self.exposure_cap_us, self.gain_max_db)

    def clamp(self, settings: CameraSettings) -> CameraSettings:
        return CameraSettings(
            min(max(settings.exposure_us, self.exposure_min_us), self.exposure_max_us),
            min(max(settings.gain_db, self.gain_min_db), self.gain_max_db),
        )


class ExposurePlan(BaseModel):
    """Stages of (exposure_us, gain_db), non-decreasing in both, within ``limits``.

    Without stages the plan is the single stage (exposure cap, gain cap): exposure time first up
    to its cap, then gain — the priority seed 000, Section IV-E reads.
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    limits: ExposureLimits = Field(default_factory=ExposureLimits)
    stages: list[Stage] = Field(default_factory=list, max_length=MAX_STAGES)

    @model_validator(mode="after")
    def _check_stages(self) -> ExposurePlan:
        lim = self.limits
        prev_t, prev_g = lim.exposure_min_us, lim.gain_min_db
        for i, (t, g) in enumerate(self.stages):
            if t < prev_t or g < prev_g:
                raise ValueError(f"stages[{i}]: stages must be non-decreasing in time and gain")
            if t > lim.exposure_max_us or g > lim.gain_max_db:
                raise ValueError(f"stages[{i}]: ({t} us, {g} dB) exceeds the limits")
            prev_t, prev_g = t, g
        return self

    def _stages(self) -> list[tuple[float, float]]:
        stages = list(self.stages)
        last = (self.limits.exposure_max_us, self.limits.gain_max_db)
        if not stages or stages[-1] != last:
            stages.append(last)
        return stages

    @property
    def min_value_us(self) -> float:
        return self.limits.min_value_us

    @property
    def max_value_us(self) -> float:
        return self.limits.max_value_us

    def split(self, value_us: float) -> CameraSettings:
        """(exposure_us, gain_db) for exposure value ``value_us``, clamped to the limits; a time
        above the motion cap (``limits.motion_cap_us``) cut to it, the gain making up; with a
        mains frequency in the limits, times of at least its half-period are whole multiples
        of it (:func:`lightwell.controllers.flicker.avoid_flicker`)."""
        if not math.isfinite(value_us):
            raise ValueError(f"exposure value must be finite, got {value_us!r}")
        return avoid_flicker(self._motion_cap(self._split(value_us)), self.limits.mains_hz,
                             self.limits.gain_max_db)

    def _motion_cap(self, s: CameraSettings) -> CameraSettings:
        """A time above the motion cap cut to it, the gain raised by the ratio (within its cap:
        the value is at most exposure_cap_us × gain cap already)."""
        cap = self.limits.exposure_cap_us
        if s.exposure_us <= cap:
            return s
        gain_db = s.gain_db + 20.0 * math.log10(s.exposure_us / cap)
        return CameraSettings(cap, min(gain_db, self.limits.gain_max_db))

    def _split(self, value_us: float) -> CameraSettings:
        lim = self.limits
        value = min(max(value_us, lim.min_value_us), lim.max_value_us)
        gain_db = lim.gain_min_db
        for t_us, g_db in self._stages():
            # time ramps to this stage's time at the gain reached so far ...
            if value <= t_us * gain_factor(gain_db):
                time_us = max(value / gain_factor(gain_db), lim.exposure_min_us)
                return CameraSettings(time_us, gain_db)
            # ... then gain ramps to this stage's gain at that time
            if value <= exposure_value_us(t_us, g_db):
                return CameraSettings(t_us, 20.0 * math.log10(value / t_us))
            gain_db = g_db
        return CameraSettings(lim.exposure_max_us, lim.gain_max_db)
