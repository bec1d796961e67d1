"""``pid-consensus``: one target brightness for every camera, and the least light (seed 000).

Algorithm 1 of seed 000, with these readings of what the paper leaves open:

* **Exposure and gain** (Algorithm 1, lines 5–10). One exposure value e = t·10^(g/20) per group —
  each camera alone (the default: Algorithm 1 computes E_i and G_i per camera from its own X̃),
  or all cameras together (``shared_settings = True``: Section IV-A's "all cameras maintain the
  same setting", with X̃ the mean of the masters) — is driven by the PID of Eq. 5 on
  the error in stops, log2(T / X̃), where X̃ is Eq. 2 (mean or median) of the group's master
  cameras. The new value is relative to the exposure that *produced the frame* (from its
  metadata), so frames still exposed with old settings during the actuation delay ask for the same
  correction again instead of winding it up. The exposure plan then splits e into
  (exposure_us, gain_db).
* **Light** (lines 11–15). Each master camera j has a PID on e_j = T − X̂_j, and L_j = L_p + u_l
  (Eq. 5 with k_l); the duty sent is L̄ = Σ w_j L_j with the quality weights of Eq. 7 (line 15,
  ``light_combine = "weighted"``), or — our default — the largest L_j, so that *every* master
  reaches T within its caps: with per-camera exposures the weighted mean leaves the masters that
  need more light than average short of T (measured on ``dark-conduit``: 5.5 levels of spread
  against 0.3 with ``max``), while ``max`` settles at the least duty for which no camera falls
  short (the quality metric of Eq. 6 is then not needed and not computed).
  The error is in levels as the paper writes it (``light_error = "levels"``), or, by default, in
  stops with a relative duty step, because the loop gain of a levels error depends on how
  strongly the LED lights the wall: gains tuned in one conduit oscillate in another.
  To keep the light "as low as possible while the images still reach T within the exposure and
  gain limits" (Section IV-E), X̂_j is the brightness camera j would have if its exposure budget
  were spent up to the light's place in the priority: X̂_j = X̃_j · (e_ref / e_j)^(1/γ), with
  e_ref = exposure cap × gain cap for the default priority (exposure → gain → light) or
  exposure cap at minimum gain for exposure → light → gain. The light therefore rises only when
  the cameras are out of budget, and falls (to 0 in a well-lit scene, Table II) while they have
  budget left. At the fixed point the camera sits at e_ref with X̃ = T: the least duty.
* **Robustness.** Cameras may be missing from a step; weights are renormalised over the masters
  present (all present cameras when no master is); a camera silent for ``stale_after_s`` has its
  PIDs reset when it returns; saturated (all-255) and black (all-0) frames give bounded steps
  (``max_step_stops``); changing T, the method or the masters never makes the output jump.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from controllers import metrics
from controllers.base import ControlConfig, Controller
from controllers.exposure import MAX_STAGES, ExposurePlan, Stage, exposure_value_us
from controllers.pid import PIDGains, WindowedPID
from controllers.registry import register
from controllers.types import CameraSettings, Decision, Observation

Priority = Literal["exposure-gain-light", "exposure-light-gain"]


class ConsensusParams(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    shared_settings: bool = Field(
        False, description="True: one exposure for all cameras (Section IV-A); False: each "
        "camera's own E_i, G_i toward the one target (Algorithm 1, lines 4-10)",
    )
    priority: Priority = "exposure-gain-light"
    exposure_pid: PIDGains = Field(
        default_factory=lambda: PIDGains(kp=0.8, ki=0.1, kd=0.0, window=10),
        description="Eq. 5 on the error in stops, log2(T / X)",
    )
    light_error: Literal["stops", "levels"] = Field(
        "stops",
        description="'levels': Eq. 5 on T - X̂ with the paper's k_l, literally (its loop gain "
        "depends on how strongly the LED lights the wall); 'stops': Eq. 5 on log2(T / X̂) with a "
        "relative duty step, so one set of gains works in any conduit (our default)",
    )
    light_pid: PIDGains = Field(
        default_factory=lambda: PIDGains(kp=0.5, ki=0.1, kd=0.0, window=10),
        description="gains for light_error='stops'",
    )
    light_pid_levels: PIDGains = Field(
        default_factory=lambda: PIDGains(kp=3e-3, ki=1e-4, kd=1e-4 / 30.0, window=10),
        description="gains for light_error='levels'. Seed 000's k_l = [3e-3, 1e-4, 1e-4] is per "
        "frame; our time is in seconds, so Kd = 1e-4 × (1/30 s) at 30 Hz",
    )
    light_floor_duty: float = Field(
        0.02, gt=0, le=1, description="'stops': a relative step from duty d moves (d + floor)"
    )
    stages: list[Stage] = Field(
        default_factory=list, max_length=MAX_STAGES,
        description="exposure plan stages (exposure_us, gain_db)"
    )
    max_step_stops: float = Field(2.0, gt=0, le=8)
    response_gamma: float = Field(1.0, ge=1.0, le=3.0, description="for X̂ extrapolation")
    quality_weights: bool = True
    light_combine: Literal["weighted", "max"] = Field(
        "max", description="'weighted': L̄ = Σ w_j L_j (Algorithm 1, line 15); 'max': the "
        "most demanding master's L_j, so that every master reaches T",
    )
    min_duty: float = Field(0.0, ge=0, le=1)
    max_duty: float = Field(1.0, ge=0, le=1)
    stale_after_s: float = Field(0.5, gt=0, le=60)


@register
class ConsensusController(Controller):
    """Seed 000's multi-camera consensus auto-adjustment with adaptive light."""

    name = "pid-consensus"
    seeks_target = True
    Params = ConsensusParams
    params: ConsensusParams

    def __init__(self, config: ControlConfig, params: ConsensusParams | None = None):
        super().__init__(config, params)
        self._exposure_pids: dict[str, WindowedPID] = {}
        self._light_pids: dict[str, WindowedPID] = {}
        self._last_seen_s: dict[str, float] = {}
        self._settings: dict[str, CameraSettings] = {}
        self._duty = self.params.min_duty

    # -- lifecycle ---------------------------------------------------------------------------
    def _plan(self) -> ExposurePlan:
        return ExposurePlan(limits=self.config.limits, stages=self.params.stages)

    def reset(self, settings: Mapping[str, CameraSettings], duty: float) -> None:
        self._settings = dict(settings)
        self._duty = float(duty)
        self._exposure_pids.clear()
        self._light_pids.clear()
        self._last_seen_s.clear()

    def set_config(self, config: ControlConfig) -> None:
        method_changed = config.brightness_method != self.config.brightness_method
        super().set_config(config)
        if method_changed:  # X̃ itself jumps: restart the windows rather than integrate the jump
            self._exposure_pids.clear()
            self._light_pids.clear()

    def set_params(self, params: BaseModel | Mapping[str, object]) -> None:
        super().set_params(params)
        self._exposure_pids.clear()
        self._light_pids.clear()

    def _pid(self, table: dict[str, WindowedPID], key: str, gains: PIDGains) -> WindowedPID:
        pid = table.get(key)
        if pid is None:
            pid = table[key] = WindowedPID(gains)
        return pid

    # -- budget ------------------------------------------------------------------------------
    def _light_reference_us(self) -> float:
        """e_ref: the exposure budget spent before the light in the priority order."""
        lim = self.config.limits
        if self.params.priority == "exposure-light-gain":
            return exposure_value_us(lim.exposure_max_us, lim.gain_min_db)
        return lim.max_value_us

    def _exposure_cap_us(self, duty: float) -> float:
        lim = self.config.limits
        light_done = not self.config.has_light or duty >= self.params.max_duty - 1e-6
        if self.params.priority == "exposure-light-gain" and not light_done:
            return exposure_value_us(lim.exposure_max_us, lim.gain_min_db)
        return lim.max_value_us

    # -- step --------------------------------------------------------------------------------
    def step(self, observations: Sequence[Observation], now_s: float) -> Decision:
        cfg, prm = self.config, self.params
        obs = {o.camera_id: o for o in observations if o.camera_id in cfg.cameras}
        for cam_id in obs:
            last = self._last_seen_s.get(cam_id)
            if last is not None and now_s - last > prm.stale_after_s:
                self._exposure_pids.pop(cam_id, None)
                self._light_pids.pop(cam_id, None)
            self._last_seen_s[cam_id] = now_s
        stats = {
            cam_id: (
                metrics.brightness(o.image, cfg.brightness_method),
                # Eq. 6 only where Eq. 7 weighs the light: it costs a gradient and a histogram
                metrics.quality(o.image)
                if prm.quality_weights and prm.light_combine == "weighted" else 1.0,
                o.settings.exposure_value_us,
            )
            for cam_id, o in obs.items()
        }
        masters = [c for c in cfg.master_ids if c in obs] or list(obs)
        duty_obs = next((o.duty for o in obs.values() if o.duty is not None), self._duty)
        diag: dict[str, object] = {
            "cameras": {c: {"brightness": b, "quality": q} for c, (b, q, _) in stats.items()},
            "masters_present": masters,
        }
        decision = Decision(publish={c: True for c in obs}, diagnostics=diag)
        if not obs:
            decision.duty = self._duty if cfg.has_light else None
            return decision

        cap_us = self._exposure_cap_us(duty_obs)
        groups = [("shared", masters, list(obs))] if prm.shared_settings else [
            (c, [c], [c]) for c in obs
        ]
        exposure_diag = {}
        for key, members, targets in groups:
            x = float(np.mean([stats[c][0] for c in members]))
            e_obs = float(np.median([stats[c][2] for c in members]))
            new_e, comp = self._exposure_step(key, x, e_obs, cap_us, now_s)
            settings = self._plan().split(new_e)
            for c in targets:
                decision.settings[c] = settings
                self._settings[c] = settings
            exposure_diag[key] = {"brightness": x, "exposure_value_us": new_e, **comp}
        diag["exposure"] = exposure_diag

        if cfg.has_light:
            decision.duty = self._light_step(masters, stats, duty_obs, now_s, diag)
        return decision

    def _exposure_step(
        self, key: str, x: float, e_obs_us: float, cap_us: float, now_s: float
    ) -> tuple[float, dict[str, float]]:
        prm, lim = self.params, self.config.limits
        target = self.config.target_brightness
        error_stops = math.log2(target / min(max(x, 0.5), 255.0))
        if x >= 254.5:  # saturated: X̃ is only a lower bound, step down at least one stop
            error_stops = min(error_stops, -1.0)
        pid = self._pid(self._exposure_pids, key, prm.exposure_pid)
        pid.output_max = max(min(prm.max_step_stops, math.log2(cap_us / e_obs_us)), 0.0)
        pid.output_min = min(max(-prm.max_step_stops, math.log2(lim.min_value_us / e_obs_us)), 0.0)
        u = pid.update(error_stops, now_s, measurement=-error_stops)
        new_e = min(max(e_obs_us * 2.0**u, lim.min_value_us), cap_us)
        c = pid.components
        return new_e, {"error_stops": error_stops, "p": c.p, "i": c.i, "d": c.d}

    def _light_step(
        self,
        masters: list[str],
        stats: dict[str, tuple[float, float, float]],
        duty_obs: float,
        now_s: float,
        diag: dict[str, object],
    ) -> float:
        prm = self.params
        e_ref = self._light_reference_us()
        levels, qualities, light_diag = [], [], {}
        for c in masters:
            x, q, e_us = stats[c]
            # brightness at e_ref; a camera cannot see beyond 255, nor can the estimate
            x_hat = min(x * (e_ref / e_us) ** (1.0 / prm.response_gamma), 255.0)
            u = self._light_pid_update(c, x_hat, duty_obs, now_s)
            levels.append(duty_obs + u)  # Algorithm 1, line 14: L_j = L_p + u_l(t)
            qualities.append(q)
            comp = self._light_pids[c].components
            light_diag[c] = {"x_hat": x_hat, "level": duty_obs + u, "p": comp.p, "i": comp.i,
                             "d": comp.d}
        weights = metrics.quality_weights(qualities)  # Eq. 7
        # Algorithm 1, line 15 (weighted), or the most demanding master (max)
        duty = float(max(levels) if prm.light_combine == "max" else np.dot(weights, levels))
        duty = min(max(duty, prm.min_duty), prm.max_duty)
        for c, w in zip(masters, weights, strict=True):
            light_diag[c]["weight"] = float(w)
        diag["light"] = {"duty": duty, "masters": light_diag}
        self._duty = duty
        return duty

    def _light_pid_update(self, cam_id: str, x_hat: float, duty_obs: float, now_s: float) -> float:
        """u_l(t) of Algorithm 1, line 13, as a duty increment bounded to [min_duty, max_duty]."""
        prm, target = self.params, self.config.target_brightness
        if prm.light_error == "levels":
            pid = self._pid(self._light_pids, cam_id, prm.light_pid_levels)
            pid.output_min = prm.min_duty - duty_obs
            pid.output_max = prm.max_duty - duty_obs
            return pid.update(target - x_hat, now_s, measurement=x_hat)
        # stops: the error is log2(T / X̂); a step of u stops scales (duty + floor) by 2^u
        pid = self._pid(self._light_pids, cam_id, prm.light_pid)
        base = duty_obs + prm.light_floor_duty
        pid.output_min = math.log2(max(prm.min_duty + prm.light_floor_duty, 1e-9) / base)
        pid.output_max = math.log2((prm.max_duty + prm.light_floor_duty) / base)
        pid.output_min = max(pid.output_min, -prm.max_step_stops)
        pid.output_max = max(min(pid.output_max, prm.max_step_stops), pid.output_min)
        error = math.log2(target / max(x_hat, 0.5))
        u = pid.update(error, now_s, measurement=-error)
        return base * (2.0**u - 1.0)
