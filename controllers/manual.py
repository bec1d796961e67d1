"""``manual``: the operator sets exposure, gain and duty; the controller only applies them."""

from __future__ import annotations

from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from lightwell.controllers.base import Controller
from lightwell.controllers.exposure import ExposureLimits
from lightwell.controllers.field_error import FieldError
from lightwell.controllers.registry import register
from lightwell.controllers.types import CameraSettings, Decision, Observation


class ManualParams(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    exposure_us: float = Field(3000.0, gt=0, le=1e6)
    gain_db: float = Field(0.0, ge=0, le=48)
    duty: float = Field(0.0, ge=0, le=1)

    def check_limits(self, limits: ExposureLimits) -> None:
        """:class:`FieldError` naming the field when a setting lies outside the rig's operating
        limits (the cameras would clamp it silently, and the operator would read a value not in
        use)."""
        for field, value, lo, hi, unit in (
                ("exposure_us", self.exposure_us, limits.exposure_min_us,
                 limits.exposure_max_us, "µs"),
                ("gain_db", self.gain_db, limits.gain_min_db, limits.gain_max_db, "dB")):
            if not lo <= value <= hi:
                raise FieldError(field, f"{value:g} {unit} is outside this rig's limits "
                                        f"{lo:g}..{hi:g} {unit}")


@register
class ManualController(Controller):
    name = "manual"
    Params = ManualParams
    params: ManualParams

    def step(self, observations: Sequence[Observation], now_s: float) -> Decision:
        prm = self.params
        settings = self.config.limits.clamp(CameraSettings(prm.exposure_us, prm.gain_db))
        return Decision(
            settings={c: settings for c in self.config.cameras},
            duty=prm.duty if self.config.has_light else None,
            publish={o.camera_id: True for o in observations},
        )
