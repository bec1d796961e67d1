"""``bracketing``: exposure bracketing with a GP search for the next exposure (seed 001).

Every camera cycles through a bracketing pattern of standard (S), under- (U) and overexposed (O)
frames. Only standard frames are published; control runs when a non-standard frame arrives
(Section IV-D): the latest frame of each level is a seed, and :func:`bracket_fit.fit_step`
picks the next standard exposure in one step. The exposure plan assigns (t, g) with
exposure-time priority (Section IV-F-1). Each frame's level is found from the settings in its
own metadata, so actuation delays of any length are handled (:class:`LevelTracker`).

Seeds are the latest frame of each level; a frame whose brightness contradicts the previous frame
of its level synthesised to its exposure (Eq. 4) marks the older seeds stale — our addition, so
that a light switching off does not mix seeds of two scenes in one GP.

Control activation (Section IV-F-2): a global illumination difference criterion — control only
when the standard frames' mean brightness changed by more than ``illumination_threshold``
(relative) since the last control — and a ratio criterion that keeps the exposure when the new
one differs by less than ``ratio_threshold``.

Several cameras: each camera brackets on its own (``shared = False``), or — our extension — one
GP is trained on the master cameras' samples and every camera gets the one standard exposure.
Optionally (``light = True``) the LED joins when the exposure is at its cap: the duty steps up
while the GP's optimum sits at the top of the range, and down while there is a factor μ left.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import cv2
from pydantic import BaseModel, ConfigDict, Field, field_validator

from controllers import metrics
from controllers.base import ControlConfig, Controller
from controllers.bracket_fit import Fit, Seed, downsample, fit_step
from controllers.bracket_pattern import LevelTracker, level_exposure, parse_pattern
from controllers.crf import ResponseCurve
from controllers.exposure import MAX_STAGES, ExposurePlan, Stage
from controllers.gpr import GPParams
from controllers.registry import register
from controllers.synthesis import synthesis_luts
from controllers.types import CameraSettings, Decision, Observation


class BracketingParams(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    pattern: str = Field("4", max_length=64,
                         description="'4' = SUSO, '6' = SSUSSO, or any string of S/U/O")
    ratio_mu: float = Field(4.0, gt=1.0, le=64.0, description="e_std = μ·e_ue, e_oe = μ·e_std")
    n_synthetic: int = Field(20, ge=1, le=200)
    alpha: float = Field(0.3, gt=0.0, le=1.0, description="Eq. 7 uncertainty ratio")
    gp: GPParams = Field(
        default_factory=lambda: GPParams(signal_std=1.0, length_scale=0.45),
        description="s, l (l in ln-exposure units; 0.45 ≈ 0.65 stop, chosen on synthetic scenes)",
    )
    peak: Literal["argmax", "weighted"] = "argmax"
    grid_points: int = Field(200, ge=2, le=5000)
    downsample_to: int = Field(128, ge=16, le=4096)
    illumination_threshold: float = Field(0.02, ge=0.0, le=1.0)
    ratio_threshold: float = Field(0.03, ge=0.0, le=1.0)
    shared: bool = False
    stages: list[Stage] = Field(default_factory=list, max_length=MAX_STAGES)
    response: str | None = Field(None, max_length=200_000,
                                 description="ResponseCurve JSON; None: gamma 2.2")
    scene_change_threshold: float = Field(
        0.25, gt=0, le=100, description="relative miss of a frame's predicted brightness that "
        "marks the older seeds stale",
    )
    light: bool = False
    light_step: float = Field(0.05, gt=0, le=1)

    @field_validator("pattern")
    @classmethod
    def _pattern(cls, value: str) -> str:
        parse_pattern(value)
        return value

    @field_validator("response")
    @classmethod
    def _response(cls, value: str | None) -> str | None:
        if value is not None:
            ResponseCurve.from_json(value)
        return value


class _CameraState:
    def __init__(self, e_std: float) -> None:
        self.e_std = e_std
        self.phase = 0
        self.tracker = LevelTracker()
        self.seeds: dict[str, Seed] = {}
        self.brightness_at_control: float | None = None
        self.last_standard_brightness: float | None = None


@register
class BracketingController(Controller):
    name = "bracketing"
    Params = BracketingParams
    params: BracketingParams

    def __init__(self, config: ControlConfig, params: BracketingParams | None = None):
        super().__init__(config, params)
        self._states: dict[str, _CameraState] = {}
        self._duty = 0.0
        self._curve = self._make_curve()
        self.last_fit: dict[str, Fit] = {}

    def _make_curve(self) -> ResponseCurve:
        p = self.params
        curve = ResponseCurve.from_json(p.response) if p.response else ResponseCurve.gamma(2.2)
        return curve.luma()

    def set_params(self, params: BaseModel | Mapping[str, object]) -> None:
        super().set_params(params)
        self._curve = self._make_curve()
        for state in self._states.values():
            state.phase = 0

    def reset(self, settings: Mapping[str, CameraSettings], duty: float) -> None:
        self._duty = float(duty)
        self._states = {c: _CameraState(s.exposure_value_us) for c, s in settings.items()}

    def _plan(self) -> ExposurePlan:
        return ExposurePlan(limits=self.config.limits, stages=self.params.stages)

    def _state(self, cam_id: str, obs: Observation) -> _CameraState:
        state = self._states.get(cam_id)
        if state is None:
            state = self._states[cam_id] = _CameraState(obs.settings.exposure_value_us)
        return state

    def step(self, observations: Sequence[Observation], now_s: float) -> Decision:
        cfg, prm = self.config, self.params
        pattern = parse_pattern(prm.pattern)
        mu = prm.ratio_mu
        decision = Decision(duty=self._duty if cfg.has_light else None)
        obs = {o.camera_id: o for o in observations if o.camera_id in cfg.cameras}
        control_wanted: list[str] = []
        for cam_id, o in obs.items():
            state = self._state(cam_id, o)
            level, matched = state.tracker.identify(o.settings.exposure_value_us, state.e_std, mu)
            decision.bracket_level[cam_id] = level
            decision.publish[cam_id] = level == "S"
            seed = Seed(level, downsample(o.image, prm.downsample_to),
                        o.settings.exposure_value_us)
            if self._scene_changed(state.seeds.get(level), seed):
                state.seeds.clear()  # older seeds saw another scene: they would mislead the GP
            state.seeds[level] = seed
            if level == "S":
                state.last_standard_brightness = metrics.brightness(o.image)
            elif matched:
                control_wanted.append(cam_id)  # control runs on non-standard frames

        if prm.shared:
            masters = [c for c in cfg.master_ids if c in control_wanted]
            if masters:
                self._control_shared(masters)
        else:
            for cam_id in control_wanted:
                self._control_camera(cam_id)

        # command the next frame of each camera's pattern
        plan = self._plan()
        for cam_id in cfg.cameras:
            state = self._states.get(cam_id)  # every observed camera has one by now
            if state is None:
                continue
            level = pattern[state.phase % len(pattern)]
            state.phase += 1
            settings = plan.split(level_exposure(level, state.e_std, mu))
            state.tracker.commanded(level, settings.exposure_value_us)
            decision.settings[cam_id] = settings
        decision.diagnostics = {
            "e_std_us": {c: s.e_std for c, s in self._states.items()},
            "fits": {c: f.as_dict() for c, f in self.last_fit.items()},
        }
        if cfg.has_light:
            decision.duty = self._duty
        self.diagnostics = decision.diagnostics
        return decision

    def _scene_changed(self, previous: Seed | None, seed: Seed) -> bool:
        """Does ``seed`` contradict the previous frame of its level, synthesised to its exposure?"""
        if previous is None or previous.image.shape != seed.image.shape:
            return False
        lut = synthesis_luts(self._curve, previous.exposure_value_us, [seed.exposure_value_us])
        predicted = float(cv2.LUT(previous.image, lut[0]).mean())
        observed = float(seed.image.mean())
        return abs(observed - predicted) / max(predicted, 8.0) > self.params.scene_change_threshold

    def _activated(self, state: _CameraState) -> bool:
        """Global illumination difference criterion (Section IV-F-2)."""
        if state.brightness_at_control is None or state.last_standard_brightness is None:
            return True
        ref = max(state.brightness_at_control, 1.0)
        change = abs(state.last_standard_brightness - ref) / ref
        return change > self.params.illumination_threshold

    def _fit(self, seeds: list[Seed]) -> Fit:
        prm, plan = self.params, self._plan()
        return fit_step(seeds, self._curve, prm.ratio_mu, prm.n_synthetic, prm.alpha, prm.gp,
                        plan.min_value_us, plan.max_value_us, prm.grid_points, prm.peak,
                        prm.downsample_to)

    def _apply_choice(self, states: list[_CameraState], chosen_us: float) -> None:
        prm, plan = self.params, self._plan()
        for state in states:
            state.brightness_at_control = state.last_standard_brightness
            if abs(chosen_us / state.e_std - 1.0) > prm.ratio_threshold:  # ratio criterion
                state.e_std = min(max(chosen_us, plan.min_value_us), plan.max_value_us)
        if prm.light and self.config.has_light:
            top = plan.max_value_us
            if chosen_us >= top * 0.999:
                self._duty = min(1.0, self._duty + prm.light_step)
            elif chosen_us < top / prm.ratio_mu:
                self._duty = max(0.0, self._duty - prm.light_step)

    def _control_camera(self, cam_id: str) -> None:
        state = self._states[cam_id]
        if not self._activated(state):
            return
        fit = self._fit(list(state.seeds.values()))
        self.last_fit[cam_id] = fit
        self._apply_choice([state], fit.chosen_us)

    def _control_shared(self, masters: list[str]) -> None:
        master_states = [self._states[c] for c in masters]
        if not any(self._activated(s) for s in master_states):
            return
        seeds = [seed for s in master_states for seed in s.seeds.values()]
        fit = self._fit(seeds)
        self.last_fit["shared"] = fit
        self._apply_choice(list(self._states.values()), fit.chosen_us)
