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
(relative) from the reference — and a ratio criterion that keeps the exposure when the new one
differs by less than ``ratio_threshold``. Our additions, so that the loop always recovers
(:mod:`lightwell.controllers.bracket_clip`): the reference is the brightness of the first standard
frame
exposed at the current standard exposure, recorded only when that exposure changes (a kept
exposure keeps its reference, so a saturated frame never becomes the reference that stops
control); control also runs whenever the latest standard frame has more than ``clip_fraction``
of its pixels saturated or black, or the seeds were just found stale; clipped seeds carry no
information (``clip_levels``, ``informative_fraction``), with a way past the seeds when none is
informative; optionally (``max_saturated_fraction``) the choice keeps the predicted saturated
fraction at or below a bound — a different objective from Eq. 1's, so off by default. Each
seed's synthetic metrics are corrected by the real seed above it (``cross_correct``,
:func:`lightwell.controllers.bracket_fit.cross_corrected`), so that a response curve that is off (a
default gamma on another camera, a calibrated curve's extrapolated toe) does not walk the
exposure away bracket after bracket; earlier brackets' frames join the fit as real samples
(``history_brackets``), and a step that reverses the last one goes only part of the way back
(``reversal_damping``): two brackets that disagree bracket the optimum.
After a change, control waits until every seed was exposed for the new bracket (or for
``2·len(pattern)`` frames, for cameras that never report the commanded settings exactly): the
paper's "a full bracketing to understand the scene", and no fit on a half-old bracket that
would undo a step past the seeds.

Several cameras: each camera brackets on its own (``shared = False``), or — our extension — one
GP is trained on the master cameras' samples and every camera gets the one standard exposure.
Optionally (``light = True``) the LED joins when the exposure is at its cap: the duty steps up
while the GP's optimum sits at the top of the range, and down while there is a factor μ left.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated, Literal

import cv2
from pydantic import BaseModel, ConfigDict, Field, field_validator

from lightwell.controllers import metrics
from lightwell.controllers.base import ControlConfig, Controller
from lightwell.controllers.bracket_clip import ClipRule, clip_fractions
from lightwell.controllers.bracket_fit import Fit, Seed, downsample, fit_step
from lightwell.controllers.bracket_pattern import LevelTracker, level_exposure, parse_pattern
from lightwell.controllers.crf import ResponseCurve
from lightwell.controllers.exposure import MAX_STAGES, ExposurePlan, Stage
from lightwell.controllers.gpr import GPParams
from lightwell.controllers.registry import register
from lightwell.controllers.synthesis import synthesis_luts
from lightwell.controllers.types import CameraSettings, Decision, Diagnostics, Observation

Level8 = Annotated[int, Field(ge=0, le=255)]  # an 8-bit pixel level


HISTORY_SPACING = 0.1
"""Earlier frames closer than this in ln exposure to a newer one are left out: the GP
interpolates exactly through real samples, and near-duplicates with slightly different metrics
(noise, a moving scene) make it ring."""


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
    clip_fraction: float | None = Field(
        0.05, ge=0.0, lt=1.0, description="standard frames with more than this fraction of "
        "pixels saturated or black activate control; None: the illumination criterion alone")
    clip_levels: tuple[Level8, Level8] = Field(
        (2, 253), description="8-bit levels at or below / at or above which a pixel is clipped")
    informative_fraction: float | None = Field(
        0.5, gt=0.0, le=1.0, description="a seed with fewer unclipped pixels than this carries "
        "no information; None: every seed is used as the paper does")
    reversal_damping: float = Field(
        0.5, gt=0.0, le=1.0, description="a step that reverses the last one is scaled by this "
        "in ln exposure: the optimum lies between the two brackets (ours); 1: the paper")
    history_brackets: int = Field(
        3, ge=0, le=16, description="frames of this many earlier brackets join the fit as real "
        "samples until the scene changes (ours); 0: the latest frame of each level only")
    cross_correct: bool = Field(
        True, description="correct each seed's synthetic metrics by the real seed its range "
        "reaches (bracket_fit.cross_corrected; ours); False: Eq. 4 as it is")
    max_saturated_fraction: float | None = Field(
        None, ge=0.0, lt=1.0, description="keep the predicted saturated fraction of the chosen "
        "exposure at or below this (our option); None: Eq. 1's argmax alone")

    @field_validator("clip_levels")
    @classmethod
    def _clip_levels(cls, value: tuple[int, int]) -> tuple[int, int]:
        ClipRule(low=value[0], high=value[1])
        return value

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


class BracketingDiagnostics(Diagnostics):
    e_std_us: dict[str, float] = Field(
        default_factory=dict, description="each camera's standard exposure value e_std")
    fits: dict[str, Fit] = Field(
        default_factory=dict, description="the last GP fit of each camera, or of 'shared'")


class _CameraState:
    def __init__(self, e_std: float) -> None:
        self.e_std = e_std
        self.phase = 0
        self.tracker = LevelTracker()
        self.seeds: dict[str, Seed] = {}
        self.history: list[Seed] = []  # earlier brackets' frames, newest first (real only)
        self.generation = 0  # counts changes of e_std; commands are tagged with it
        self.fitted = -1  # the generation whose whole bracket was last fitted
        self.last_step = 0.0  # ln of the last change of e_std (0: none since the scene changed)
        self.fresh: dict[str, bool] = {}  # per level: the seed was exposed for this e_std
        self.frames_since_change = 0
        self.reference: float | None = None  # first standard brightness at this e_std
        self.last_standard_brightness: float | None = None
        self.standard_clipped = False
        self.seeds_stale = False  # seeds were cleared since the last control

    def bracket_seen(self, timeout_frames: int) -> bool:
        """Every seed was exposed for the current bracket (or waiting has timed out)."""
        return all(self.fresh.values()) or self.frames_since_change >= timeout_frames

    def changed(self, e_std: float, history_brackets: int) -> None:
        frames = [Seed(s.level, s.image, s.exposure_value_us, real_only=True)
                  for s in self.seeds.values()]
        self.history = (frames + self.history)[: history_brackets * 3]
        self.e_std = e_std
        self.generation += 1
        self.frames_since_change = 0
        self.reference = None


@register
class BracketingController(Controller):
    name = "bracketing"
    Params = BracketingParams
    params: BracketingParams
    Diagnostics = BracketingDiagnostics

    def __init__(self, config: ControlConfig, params: BracketingParams | None = None):
        super().__init__(config, params)
        self._states: dict[str, _CameraState] = {}
        self._duty = 0.0
        self._curve = self._make_curve()
        self.last_fit: dict[str, Fit] = {}
        self.diagnostics = BracketingDiagnostics()  # the last step's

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

    def _clip_rule(self) -> ClipRule | None:
        p = self.params
        if p.informative_fraction is None and p.max_saturated_fraction is None:
            return None
        return ClipRule(low=p.clip_levels[0], high=p.clip_levels[1],
                        informative_fraction=p.informative_fraction or 0.0,
                        max_saturated=p.max_saturated_fraction)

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
            state.frames_since_change += 1
            level, matched = state.tracker.identify(o.settings.exposure_value_us, state.e_std, mu)
            fresh = matched and state.tracker.last_tag == state.generation
            decision.bracket_level[cam_id] = level
            decision.publish[cam_id] = level == "S"
            seed = Seed(level, downsample(o.image, prm.downsample_to),
                        o.settings.exposure_value_us)
            if self._scene_changed(state.seeds.get(level), seed):
                state.seeds.clear()  # older seeds saw another scene: they would mislead the GP
                state.history.clear()
                state.fresh.clear()
                state.last_step = 0.0
                state.seeds_stale = True
            state.seeds[level] = seed
            state.fresh[level] = fresh
            if level == "S":
                state.last_standard_brightness = metrics.brightness(o.image)
                if fresh and state.reference is None:
                    state.reference = state.last_standard_brightness
                if prm.clip_fraction is not None:
                    black, saturated = clip_fractions(o.image, ClipRule(*prm.clip_levels))
                    state.standard_clipped = max(black, saturated) > prm.clip_fraction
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
            known = self._states.get(cam_id)  # every observed camera has one by now
            if known is None:
                continue
            level = pattern[known.phase % len(pattern)]
            known.phase += 1
            settings = plan.split(level_exposure(level, known.e_std, mu))
            known.tracker.commanded(level, settings.exposure_value_us, known.generation)
            decision.settings[cam_id] = settings
        self.diagnostics = BracketingDiagnostics(
            e_std_us={c: s.e_std for c, s in self._states.items()}, fits=dict(self.last_fit))
        decision.diagnostics = self.diagnostics
        if cfg.has_light:
            decision.duty = self._duty
        return decision

    def _scene_changed(self, previous: Seed | None, seed: Seed) -> bool:
        """Does ``seed`` contradict the previous frame of its level? The darker of the two is
        synthesised to the other's exposure (Eq. 4 upward, where saturated pixels stay exact),
        when they are at most μ apart (further apart, the next bracket replaces every seed
        before it is fitted anyway)."""
        if previous is None or previous.image.shape != seed.image.shape:
            return False
        low, high = sorted((previous, seed), key=lambda s: s.exposure_value_us)
        if high.exposure_value_us > self.params.ratio_mu * low.exposure_value_us * (1 + 1e-9):
            return False  # beyond Eq. 6's valid range a miss says more about the curve
        lut = synthesis_luts(self._curve, low.exposure_value_us, [high.exposure_value_us])
        predicted = float(cv2.LUT(low.image, lut[0]).mean())
        observed = float(high.image.mean())
        return abs(observed - predicted) / max(predicted, 8.0) > self.params.scene_change_threshold

    @staticmethod
    def _fit_seeds(state: _CameraState) -> list[Seed]:
        """The bracket's seeds and, as real samples, earlier brackets' frames at other
        exposures (ours: real frames have no synthesis error, Eq. 7, and with a curve that is
        off, brackets that each see only themselves swing the exposure between them)."""
        seeds = list(state.seeds.values())
        taken = [s.exposure_value_us for s in seeds]
        for old in state.history:
            if all(abs(math.log(old.exposure_value_us / e)) > HISTORY_SPACING for e in taken):
                seeds.append(old)
                taken.append(old.exposure_value_us)
        return seeds

    def _ready(self, state: _CameraState) -> bool:
        return state.bracket_seen(2 * len(parse_pattern(self.params.pattern)))

    def _activated(self, state: _CameraState) -> bool:
        """Global illumination difference criterion (Section IV-F-2), or our additions: the
        bracket of this exposure not fitted yet (a step is followed by a fit of what it shows),
        no reference at this exposure yet, a clipped standard frame, seeds just found stale."""
        if state.fitted != state.generation:
            return True
        if state.reference is None or state.last_standard_brightness is None:
            return True
        if state.standard_clipped or state.seeds_stale:
            return True
        ref = max(state.reference, 1.0)
        change = abs(state.last_standard_brightness - ref) / ref
        return change > self.params.illumination_threshold

    def _fit(self, seeds: list[Seed]) -> Fit:
        prm, plan = self.params, self._plan()
        return fit_step(seeds, self._curve, prm.ratio_mu, prm.n_synthetic, prm.alpha, prm.gp,
                        plan.min_value_us, plan.max_value_us, prm.grid_points, prm.peak,
                        prm.downsample_to, clip=self._clip_rule(),
                        cross_correct=prm.cross_correct)

    def _apply_choice(self, states: list[_CameraState], chosen_us: float,
                      rule: str = "gp") -> None:
        prm, plan = self.params, self._plan()
        value = min(max(chosen_us, plan.min_value_us), plan.max_value_us)
        for state in states:
            state.seeds_stale = False
            state.fitted = state.generation
            step = math.log(value / state.e_std)
            if rule.startswith("gp") and step * state.last_step < 0:
                # this bracket undoes the last one's step: the optimum lies between the two
                # standard exposures, so only part of the way back (ours; 1 = the paper)
                step *= prm.reversal_damping
            target = state.e_std * math.exp(step)
            if abs(target / state.e_std - 1.0) > prm.ratio_threshold:  # ratio criterion
                state.changed(target, prm.history_brackets)  # and a new reference with it
                state.last_step = step
        if prm.light and self.config.has_light:
            top, duty = plan.max_value_us, self._duty
            if chosen_us >= top * 0.999:
                self._duty = min(1.0, self._duty + prm.light_step)
            elif chosen_us < top / prm.ratio_mu:
                self._duty = max(0.0, self._duty - prm.light_step)
            if self._duty != duty:  # the scene's light changed: fit its next bracket too
                for state in states:
                    if state.fitted == state.generation:
                        state.changed(state.e_std, 0)  # the frames saw another light

    def _control_camera(self, cam_id: str) -> None:
        state = self._states[cam_id]
        if not self._ready(state) or not self._activated(state):
            return
        fit = self._fit(self._fit_seeds(state))
        self.last_fit[cam_id] = fit
        self._apply_choice([state], fit.chosen_us, fit.rule)

    def _control_shared(self, masters: list[str]) -> None:
        master_states = [self._states[c] for c in masters]
        if not all(self._ready(s) for s in master_states) or not any(
                self._activated(s) for s in master_states):
            return
        seeds = [seed for s in master_states for seed in self._fit_seeds(s)]
        fit = self._fit(seeds)
        self.last_fit["shared"] = fit
        self._apply_choice(list(self._states.values()), fit.chosen_us, fit.rule)
