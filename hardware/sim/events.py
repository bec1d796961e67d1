"""Timed scene events: light switches, passing lamps, an opening coming into view, pans, speed
changes.

A :class:`Timeline` answers "what is the scene's state at t?" as a :class:`SceneState`:
``ambient_factor`` multiplies the scene's own (ambient) irradiance (product of every light switch
so far), ``extra_illuminance_lx`` is added ambient illuminance (passing lamps: a Gaussian bump in
time), ``opening_distance_m``/``opening_irradiance_lx`` describe the latest opening announced.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field


class LightSwitch(BaseModel):
    """From ``at_s`` on, the ambient irradiance is multiplied by ``factor`` (e.g. 3/500: off)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["light_switch"] = "light_switch"
    at_s: float = Field(ge=0.0)
    factor: float = Field(gt=0.0)


class PassingLamp(BaseModel):
    """A lamp passing the robot: extra illuminance peaking at ``at_s`` (Gaussian, σ = width_s)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["passing_lamp"] = "passing_lamp"
    at_s: float = Field(ge=0.0)
    peak_lx: float = Field(gt=0.0)
    width_s: float = Field(0.5, gt=0.0)


class OpeningAhead(BaseModel):
    """From ``at_s``, a bright opening is ``distance_m`` ahead of the robot (then approached)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["opening_ahead"] = "opening_ahead"
    at_s: float = Field(ge=0.0)
    distance_m: float = Field(gt=0.0)
    irradiance_lx: float = Field(2000.0, gt=0.0)


class Pan(BaseModel):
    """From ``at_s`` for ``duration_s`` the view moves at a constant rate by ``dx``, ``dy``
    (fractions of the image's width and height; +x right, +y down), then stays there. Used by
    the emulated camera (hardware/emulated), which moves its crop windows; other scenes ignore it.
    """

    model_config = ConfigDict(extra="forbid")
    kind: Literal["pan"] = "pan"
    at_s: float = Field(ge=0.0)
    duration_s: float = Field(1.0, gt=0.0)
    dx: float = Field(0.0, ge=-1.0, le=1.0)
    dy: float = Field(0.0, ge=-1.0, le=1.0)

    def offset_at(self, t_s: float) -> tuple[float, float]:
        """(dx, dy) moved so far at ``t_s``."""
        done = min(max((t_s - self.at_s) / self.duration_s, 0.0), 1.0)
        return self.dx * done, self.dy * done


class SpeedChange(BaseModel):
    """From ``at_s`` the robot's speed ramps linearly over ``ramp_s`` to ``speed_mps`` and its
    yaw rate to ``yaw_rate_deg_s`` (None: unchanged). The conduit drives at the speed (it cannot
    turn), a panorama turns at the yaw rate (it has no travel); see
    :mod:`lightwell.hardware.sim.motion`.
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    kind: Literal["speed_change"] = "speed_change"
    at_s: float = Field(ge=0.0)
    speed_mps: float | None = Field(None, ge=0.0, le=20.0)
    yaw_rate_deg_s: float | None = Field(None, ge=-720.0, le=720.0)
    ramp_s: float = Field(0.5, ge=0.0, le=60.0)


Event = Annotated[LightSwitch | PassingLamp | OpeningAhead | Pan | SpeedChange,
                  Field(discriminator="kind")]


@dataclass(frozen=True)
class SceneState:
    ambient_factor: float = 1.0
    extra_illuminance_lx: float = 0.0
    opening_axial_m: float | None = None
    """Axial position (along the robot's travel) of the opening, when one is known."""
    opening_irradiance_lx: float = 0.0


class Timeline:
    """Evaluates a list of events at a time; ``travel_m(t)`` places openings along the path."""

    def __init__(self, events: list[Event] | None = None) -> None:
        self.events = sorted(events or [], key=lambda e: e.at_s)

    def state(
        self, t_s: float, travel_at: Callable[[float], float] | None = None
    ) -> SceneState:
        """The state at ``t_s``; ``travel_at(t)`` gives the robot's axial position at time t."""
        factor, extra = 1.0, 0.0
        opening: float | None = None
        opening_lx = 0.0
        for ev in self.events:
            if isinstance(ev, PassingLamp):
                extra += ev.peak_lx * math.exp(-0.5 * ((t_s - ev.at_s) / ev.width_s) ** 2)
                continue
            if ev.at_s > t_s or isinstance(ev, Pan | SpeedChange):  # motion, not light
                continue
            if isinstance(ev, LightSwitch):
                factor *= ev.factor
            else:
                start = travel_at(ev.at_s) if travel_at is not None else 0.0
                opening, opening_lx = start + ev.distance_m, ev.irradiance_lx
        return SceneState(factor, extra, opening, opening_lx)
