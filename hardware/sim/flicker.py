"""Mains flicker of lamps, as a frame integrates it over its exposure window.

A lamp on AC mains of frequency f flickers at 2f (its power follows the square of the current):
its illuminance is ``E(t) = E₀ · (1 + d · cos(2π · 2f · t))`` with modulation depth d in [0, 1]
(phase 0 at the scene's t = 0). A frame exposed over [t₀, t₀ + T] collects the mean

    g(t₀, T) = 1 + d · (sin(ω(t₀ + T)) − sin(ω t₀)) / (ω T),   ω = 2π · 2f,

so an exposure of a whole number of ripple periods (10 ms at 50 Hz mains) sees no ripple at all,
and a short one sees nearly the instantaneous value.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field


class Flicker(BaseModel):
    """Mains frequency (0: no flicker) and modulation depth of a scene's lamps."""

    model_config = ConfigDict(extra="forbid")

    mains_hz: float = Field(0.0, ge=0.0, le=1000.0)
    depth: float = Field(0.0, ge=0.0, le=1.0)

    @property
    def active(self) -> bool:
        return self.mains_hz > 0.0 and self.depth > 0.0

    def gain(self, t_s: float, exposure_s: float) -> float:
        """Mean relative illuminance over the exposure [t_s, t_s + exposure_s]."""
        return flicker_gain(t_s, exposure_s, self.mains_hz, self.depth)


def flicker_gain(t_s: float, exposure_s: float, mains_hz: float, depth: float) -> float:
    """g(t₀, T) of the module doc; the instantaneous value for a zero exposure."""
    if mains_hz <= 0.0 or depth <= 0.0:
        return 1.0
    omega = 2.0 * math.pi * 2.0 * mains_hz
    if exposure_s <= 0.0:
        return 1.0 + depth * math.cos(omega * t_s)
    ripple = (math.sin(omega * (t_s + exposure_s)) - math.sin(omega * t_s)) / (omega * exposure_s)
    return 1.0 + depth * ripple
