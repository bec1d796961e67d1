"""``builtin-mean``: every camera runs its own mean-intensity AE, as cameras do out of the box.

The baseline seed 000's Fig. 2 shows going wrong: each camera drives its own exposure toward the
target from its own mean brightness, with no knowledge of the others, so cameras facing different
walls settle at different settings; the light is static (Table II, "Static": duty 1.0).
Like a camera's built-in loop it is a damped proportional controller in stops.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from lightwell.controllers import metrics
from lightwell.controllers.base import Controller
from lightwell.controllers.exposure import ExposurePlan
from lightwell.controllers.registry import register
from lightwell.controllers.types import Decision, Observation


class BuiltinParams(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    gain: float = Field(0.5, gt=0, le=1, description="fraction of the error in stops per frame")
    duty: float = Field(1.0, ge=0, le=1, description="static light duty")
    max_step_stops: float = Field(2.0, gt=0, le=8)


@register
class BuiltinMeanController(Controller):
    name = "builtin-mean"
    seeks_target = True
    Params = BuiltinParams
    params: BuiltinParams

    def step(self, observations: Sequence[Observation], now_s: float) -> Decision:
        cfg, prm = self.config, self.params
        plan = ExposurePlan(limits=cfg.limits)
        decision = Decision(duty=prm.duty if cfg.has_light else None)
        for o in observations:
            if o.camera_id not in cfg.cameras:
                continue
            x = metrics.brightness(o.image, "mean")
            error_stops = math.log2(cfg.target_brightness / min(max(x, 0.5), 255.0))
            step = max(-prm.max_step_stops, min(prm.max_step_stops, prm.gain * error_stops))
            decision.settings[o.camera_id] = plan.split(o.settings.exposure_value_us * 2.0**step)
            decision.publish[o.camera_id] = True
        return decision
