"""The LED: duty → relative luminous output (response curve with a dead zone), and its optics.

Relative output 1.0 is the full-duty output of one light. The optics are a bar of heads on the
robot, each a point source of ``intensity_cd`` (candela at full output on its axis) with a beam
``cos(θ)^m`` around its axis (``m`` from the half-intensity half-angle), so the illuminance a wall
point receives is ``E = I · beam(θ) · cos(incidence) / d²`` — the inverse-square and beam-angle
falloff that makes cameras facing different walls see different light.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator


class LedResponse(BaseModel):
    """Duty (0..1) → relative luminous output (0..1).

    Below ``dead_zone_duty`` the LED gives no light (driver threshold); above it the output is
    ``((duty − dead_zone) / (1 − dead_zone)) ** exponent``. ``curve`` (pairs of duty, output,
    increasing in duty) replaces the formula when given, interpolated linearly.
    """

    model_config = ConfigDict(extra="forbid")

    dead_zone_duty: float = Field(0.05, ge=0.0, lt=1.0)
    exponent: float = Field(1.0, gt=0.0)
    curve: list[tuple[float, float]] | None = None

    @model_validator(mode="after")
    def _check_curve(self) -> LedResponse:
        if self.curve is not None:
            if len(self.curve) < 2:
                raise ValueError("curve needs at least two (duty, output) points")
            duties = [d for d, _ in self.curve]
            if any(b <= a for a, b in itertools.pairwise(duties)):
                raise ValueError("curve duties must be strictly increasing")
            if any(not 0.0 <= d <= 1.0 for d in duties) or any(o < 0 for _, o in self.curve):
                raise ValueError("curve duties must lie in [0, 1] and outputs be >= 0")
        return self

    def output(self, duty: float) -> float:
        """Relative luminous output for ``duty``."""
        d = min(max(float(duty), 0.0), 1.0)
        if self.curve is not None:
            xs, ys = zip(*self.curve, strict=True)
            return float(np.interp(d, xs, ys))
        if d <= self.dead_zone_duty:
            return 0.0
        return float(((d - self.dead_zone_duty) / (1.0 - self.dead_zone_duty)) ** self.exponent)


class LedHead(BaseModel):
    """One emitter of the bar: direction (yaw left of forward, pitch up) and beam width."""

    model_config = ConfigDict(extra="forbid")

    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    half_angle_deg: float = Field(60.0, gt=0.0, lt=90.0)

    def direction(self) -> np.ndarray:
        yaw, pitch = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        return np.array(
            [math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), math.sin(pitch)]
        )

    @property
    def beam_exponent(self) -> float:
        """m such that cos(half_angle)^m = 1/2."""
        return math.log(0.5) / math.log(math.cos(math.radians(self.half_angle_deg)))


class LedBar(BaseModel):
    """The LED heads on the robot (at the robot's centre) and their on-axis intensity."""

    model_config = ConfigDict(extra="forbid")

    heads: list[LedHead] = Field(default_factory=list)
    intensity_cd: float = Field(1000.0, ge=0.0)
    """On-axis luminous intensity of each head at relative output 1 (full duty), in cd."""

    def illuminance_lx(
        self, points_m: np.ndarray, normals: np.ndarray, origin_m: np.ndarray
    ) -> NDArray[np.float32]:
        """Illuminance (lx at full output) at surface points (…, 3) with inward normals (…, 3)."""
        vec = points_m - origin_m.astype(np.float32)
        dist2 = np.maximum(np.einsum("...i,...i->...", vec, vec), 1e-6)
        dist = np.sqrt(dist2)
        unit = vec / dist[..., None]
        cos_inc = np.clip(-np.einsum("...i,...i->...", unit, normals), 0.0, 1.0)
        total = np.zeros(points_m.shape[:-1], dtype=np.float32)
        for head in self.heads:
            cos_beam = np.clip(unit @ head.direction().astype(np.float32), 0.0, 1.0)
            total += (cos_beam ** head.beam_exponent).astype(np.float32)
        lux: NDArray[np.float32] = (self.intensity_cd * total * cos_inc / dist2).astype(np.float32)
        return lux


def default_heads(yaws_deg: list[float], half_angle_deg: float = 60.0) -> list[LedHead]:
    """One head per camera direction."""
    return [LedHead(yaw_deg=y, half_angle_deg=half_angle_deg) for y in yaws_deg]
