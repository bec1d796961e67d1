"""Typed telemetry messages from the control loop to the API process.

Every message has a ``topic`` (what subscribers ask for) and a ``key``: a newer message with the
same non-``None`` key replaces an older one not yet sent (thumbnails, diagnostics, status — as
viser coalesces its messages); samples and events have no key and are never coalesced, because
the database stores every one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar


@dataclass
class Telemetry:
    topic: ClassVar[str] = "telemetry"
    t_s: float

    @property
    def key(self) -> tuple[str, str] | None:
        return None

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["topic"] = self.topic
        return out


@dataclass
class CameraSample(Telemetry):
    topic: ClassVar[str] = "camera"
    camera_id: str = ""
    sequence: int = 0
    brightness: float = 0.0
    exposure_us: float = 0.0
    gain_db: float = 0.0
    metric: float = 0.0
    weight: float | None = None
    standard: bool = True
    bracket_level: str | None = None
    online: bool = True


@dataclass
class LightSample(Telemetry):
    topic: ClassVar[str] = "light"
    duty: float = 0.0
    power_w: float | None = None
    current_a: float | None = None
    bus_voltage_v: float | None = None
    temperature_c: float | None = None
    fault: str | None = None


@dataclass
class Diagnostics(Telemetry):
    topic: ClassVar[str] = "diagnostics"
    mode: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, str]:
        return (self.topic, self.mode)


@dataclass
class Thumbnail(Telemetry):
    topic: ClassVar[str] = "thumbnail"
    camera_id: str = ""
    jpeg: bytes = b""
    exposure_us: float = 0.0
    gain_db: float = 0.0
    brightness: float = 0.0
    bracket_level: str | None = None

    @property
    def key(self) -> tuple[str, str]:
        return (self.topic, self.camera_id)

    def as_dict(self) -> dict[str, Any]:
        out = super().as_dict()
        out.pop("jpeg")
        out["jpeg_bytes"] = len(self.jpeg)
        return out


@dataclass
class Event(Telemetry):
    topic: ClassVar[str] = "event"
    level: str = "info"  # info | warning | error
    kind: str = ""
    message: str = ""
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class LoopStatus(Telemetry):
    """The worker's heartbeat: one per cycle, coalesced."""

    topic: ClassVar[str] = "status"
    cycle: int = 0
    cycle_ms: float = 0.0
    overhead_ms: float = 0.0
    missed_cycles: int = 0
    mode: str = ""
    cameras_online: dict[str, bool] = field(default_factory=dict)
    converged: dict[str, bool] = field(default_factory=dict)
    light_fault: str | None = None
    control: dict[str, Any] = field(default_factory=dict)
    shed_level: int = 0  # load shedding: optional work at 2**-level of its rate (loop/shed.py)
    shed: int = 0  # thumbnails and diagnostics not made because of it, since the worker started
    overruns: int = 0  # cycles that ended after their frames' successors were due
    motion: dict[str, Any] | None = None  # loop/motion_watch.MotionReport, as JSON

    @property
    def key(self) -> tuple[str, str]:
        return (self.topic, "")


TOPICS = ("camera", "light", "diagnostics", "thumbnail", "event", "status", "calibration")


@dataclass
class CalibrationResult(Telemetry):
    """A finished calibration capture (response curve or vignette model, serialised JSON)."""

    topic: ClassVar[str] = "calibration"
    camera_id: str = ""
    kind: str = ""  # response | vignette
    data: str = ""
    notes: str = ""
    error: str | None = None
