"""Request and response bodies of the REST API."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class ControlUpdate(BaseModel):
    """A partial control change; any subset of the fields."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    mode: str | None = Field(None, max_length=64)
    target_brightness: float | None = Field(None, ge=1, le=254)
    brightness_method: Literal["mean", "median"] | None = None
    masters: list[str] | None = Field(None, max_length=64)
    params: dict[str, Any] | None = None
    vignette_enabled: bool | None = None
    vignette_mode: Literal["exact", "paper"] | None = None


class ControlOut(BaseModel):
    mode: str
    target_brightness: float
    brightness_method: str
    masters: list[str]
    params: dict[str, Any]
    vignette_enabled: bool
    vignette_mode: str
    modes: list[str]


class ManualSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    exposure_us: float = Field(gt=0, le=1e6)
    gain_db: float = Field(ge=0, le=48)
    duty: float = Field(0.0, ge=0, le=1)


class DutyIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    duty: float = Field(ge=0, le=1)


class RunIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    name: str = Field(min_length=1, max_length=200)


class RunOut(BaseModel):
    id: int
    name: str
    started_at: str
    ended_at: str | None
    mode: str
    target_brightness: float | None
    status: str


class CameraOut(BaseModel):
    id: str
    backend: str
    online: bool
    converged: bool
    master: bool
    exposure_us: float | None
    gain_db: float | None
    brightness: float | None
    bracket_level: str | None


class LightOut(BaseModel):
    backend: str | None
    duty: float | None
    power_w: float | None
    current_a: float | None
    bus_voltage_v: float | None
    temperature_c: float | None
    fault: str | None


class CaptureIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    camera_id: str = Field(min_length=1, max_length=64)
    kind: Literal["response", "vignette"]


class CalibrationOut(BaseModel):
    id: int
    camera_id: str
    kind: str
    created_at: str
    active: bool
    notes: str


class Accepted(BaseModel):
    accepted: bool
    detail: str


class Health(BaseModel):
    status: str


