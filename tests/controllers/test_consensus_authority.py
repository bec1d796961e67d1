"""pid-consensus on real cameras' troubles (issue 14, items 2 and 3), on a controller-level rig.

The rig: each camera sees a texture lit by ambient light plus an LED (dead zone at duty 0.05,
linear above), through a power-law response (gamma 2.2 unless said); its frames report the
settings and the duty that produced them. Settings reach the frame ``exposure_delay`` frames
after they are sent, the duty ``light_delay`` frames after, then ramps over ``ramp_frames``.
The controller is not told any of it. Least duties are found by bisection on the rig itself.

* A master the LED cannot bring to T (it looks where the LED hardly reaches) must not drive
  the duty: the duty stays within 0.02 of the least duty for the other cameras, and the master
  is taken back when the LED can reach it again.
* A duty change is fed into every camera's exposure: no camera overshoots T by more than 10 %
  while the light rises for the darkest one.
* The paper-literal ``light_error = "levels"`` does not limit-cycle where the LED is strong,
  under LED latency.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from lightwell.controllers import registry
from lightwell.controllers.actuation import LagEstimator
from lightwell.controllers.base import ControlConfig
from lightwell.controllers.consensus import ConsensusDiagnostics
from lightwell.controllers.light_model import LightModel
from lightwell.controllers.types import CameraSettings, Observation

T = 64.0
FPS = 30.0
DEAD_ZONE = 0.05
CAP = CameraSettings(6000.0, 17.0)  # the default limits' caps
SHAPE = (36, 48)


def led_output(duty: float) -> float:
    return max(duty - DEAD_ZONE, 0.0) / (1.0 - DEAD_ZONE)


@dataclass
class Cam:
    """Light at the sensor = texture · (ambient + led · LED output); ``ambient`` and ``led``
    are given for the gamma-2.2 camera and rescaled for another gamma so that every camera
    reaches T at the same duty whatever its response."""

    camera_id: str
    ambient: float
    led: float
    gamma: float = 2.2
    seed: int = 0
    texture: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.texture = np.random.default_rng(self.seed).uniform(0.6, 1.4, SHAPE)

    def frame(self, settings: CameraSettings, light: float) -> np.ndarray:
        rescale = (T / 255.0) ** self.gamma / (T / 255.0) ** 2.2
        linear = (self.texture * (self.ambient + self.led * light) * rescale
                  * settings.exposure_value_us * 1e-5)
        levels = 255.0 * np.clip(linear, 0.0, 1.0) ** (1.0 / self.gamma)
        return np.clip(np.rint(levels), 0, 255).astype(np.uint8)

    def mean_at(self, settings: CameraSettings, duty: float) -> float:
        return float(self.frame(settings, led_output(duty)).mean())


def least_duty(cams: list[Cam]) -> float:
    """The least duty at which every camera of ``cams`` reaches T at its caps (bisection)."""
    if min(c.mean_at(CAP, 1.0) for c in cams) < T:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if min(c.mean_at(CAP, mid) for c in cams) >= T else (mid, hi)
    return hi


@dataclass
class Trace:
    brightness: dict[str, np.ndarray]
    duty: np.ndarray
    diagnostics: list[ConsensusDiagnostics]


def run(cams: list[Cam], cycles: int, params: dict | None = None, *, exposure_delay: int = 2,
        light_delay: int = 1, ramp_frames: int = 0,
        event: Callable[[int, list[Cam]], None] | None = None) -> Trace:
    ids = [c.camera_id for c in cams]
    ctl = registry.create("pid-consensus", ControlConfig(cameras=ids), params or {})
    settings = dict.fromkeys(ids, CAP)
    ctl.reset(settings, 0.0)
    pending: dict[str, deque] = {c: deque() for c in ids}
    ramps: list[tuple[int, float, float]] = []  # (first frame, from, to)

    def duty_at(k: float) -> float:
        d = 0.0
        for start, frm, to in ramps:
            if k >= start:
                done = 1.0 if ramp_frames == 0 else min((k - start) / ramp_frames, 1.0)
                d = frm + (to - frm) * done
        return d

    brightness: dict[str, list[float]] = {c: [] for c in ids}
    duties, diags = [], []
    for k in range(cycles):
        if event is not None:
            event(k, cams)
        for c in ids:
            while pending[c] and pending[c][0][0] <= k:
                settings[c] = pending[c].popleft()[1]
        duty = duty_at(k)
        observations = []
        for cam in cams:
            image = cam.frame(settings[cam.camera_id], led_output(duty))
            observations.append(Observation(cam.camera_id, image, settings[cam.camera_id],
                                            k / FPS, k, duty))
            brightness[cam.camera_id].append(float(image.mean()))
        duties.append(duty)
        decision = ctl.step(observations, k / FPS)
        diags.append(decision.diagnostics)
        for c, s in decision.settings.items():
            pending[c].append((k + exposure_delay, s))
        if decision.duty is not None and decision.duty != (ramps[-1][2] if ramps else 0.0):
            start = k + light_delay
            ramps.append((start, duty_at(start), decision.duty))
    return Trace({c: np.asarray(v) for c, v in brightness.items()}, np.asarray(duties), diags)


def overshoot_pct(b: np.ndarray) -> float:
    """Largest excursion beyond T on the far side of where the camera began (as evaluation's
    band overshoot)."""
    excess = (b - T) if b[0] < T else (T - b)
    return max(0.0, float(excess.max())) / T * 100.0


# -- a master the LED cannot light (item 2) -------------------------------------------------
def tunnel_cams(gamma: float = 2.2) -> list[Cam]:
    """Three wall cameras and cam0 looking where the LED hardly reaches (≈ 35 at full duty)."""
    return [Cam("cam0", 0.0005, 0.03, gamma, 0), Cam("cam1", 0.0005, 0.35, gamma, 1),
            Cam("cam2", 0.0005, 0.45, gamma, 2), Cam("cam3", 0.0005, 0.6, gamma, 3)]


@pytest.mark.parametrize("params", [{}, {"light_error": "levels"},
                                    {"light_combine": "weighted"}],
                         ids=["stops-max", "levels", "weighted"])
def test_a_master_the_led_cannot_light_does_not_drive_the_duty(params: dict) -> None:
    cams = tunnel_cams()
    assert cams[0].mean_at(CAP, 1.0) < 0.7 * T  # the case: full light leaves cam0 short
    least = least_duty(cams[1:])  # the walls need ≈ 0.36
    assert 0.2 < least < 0.5
    trace = run(cams, 240, params)
    settled = trace.duty[90:]  # from 3 s on
    assert settled.max() <= least + 0.02
    assert trace.diagnostics[-1].light.out_of_reach == ["cam0"]
    if params.get("light_combine") != "weighted":  # max: every camera the LED can light at T
        assert settled.min() >= least - 0.02
        for c in ("cam1", "cam2", "cam3"):
            assert abs(trace.brightness[c][-30:].mean() - T) <= 0.03 * T


def test_a_master_back_within_reach_is_served_again() -> None:
    """cam0 turns to a wall at 4 s (the LED lights it as cam1): the light rises for it."""
    cams = tunnel_cams()

    def turn(k: int, cams: list[Cam]) -> None:
        if k == 120:
            cams[0].led = 0.3

    trace = run(cams, 300, event=turn)
    least_before = least_duty(cams[1:])
    assert trace.duty[60:120].max() <= least_before + 0.02  # left out while out of reach
    least_after = least_duty(cams)  # now cam0 needs the most
    assert least_after > least_before + 0.03
    assert abs(trace.duty[-30:].mean() - least_after) <= 0.02
    assert abs(trace.brightness["cam0"][-30:].mean() - T) <= 0.03 * T
    assert trace.diagnostics[-1].light.out_of_reach == []


# -- feed-forward (item 3) ------------------------------------------------------------------
def mixed_cams(gamma: float) -> list[Cam]:
    """cam0 lit by a bright opening (starts above T, little LED), cam1 a near wall lit strongly
    by the LED (0.45 T without it), cam2 a dark far wall that needs the most light (≈ 0.3),
    cam3 in between: the light rises for cam2 far beyond what cam1 needs."""
    return [Cam("cam0", 0.12, 0.05, gamma, 0), Cam("cam1", 0.02, 1.5, gamma, 1),
            Cam("cam2", 0.0005, 0.4, gamma, 2), Cam("cam3", 0.01, 0.5, gamma, 3)]


@pytest.mark.parametrize(("gamma", "exposure_delay", "light_delay", "ramp_frames"), [
    (2.2, 2, 1, 0), (2.2, 3, 1, 0), (2.2, 2, 2, 2), (1.0, 2, 1, 0), (1.6, 1, 2, 1),
])
def test_duty_changes_are_fed_into_every_exposure(gamma: float, exposure_delay: int,
                                                  light_delay: int, ramp_frames: int) -> None:
    cams = mixed_cams(gamma)
    assert cams[1].mean_at(CAP, 0.0) < 0.5 * T < T < cams[0].mean_at(CAP, 0.0)
    least = least_duty(cams)
    trace = run(cams, 240, exposure_delay=exposure_delay, light_delay=light_delay,
                ramp_frames=ramp_frames)
    for c, b in trace.brightness.items():
        assert overshoot_pct(b) <= 10.0, c
    assert abs(trace.duty[-30:].mean() - least) <= 0.02
    timing = trace.diagnostics[-1].timing
    assert timing.exposure_lag == exposure_delay  # measured from the frames' metadata
    assert light_delay <= timing.light_lag <= light_delay + ramp_frames  # within the ramp


def test_without_feedforward_the_same_rise_overshoots() -> None:
    """The case is real: with the feed-forward (and its timing) off, cam1 overshoots."""
    trace = run(mixed_cams(2.2), 240, {"light_feedforward": False, "align_light": False})
    assert overshoot_pct(trace.brightness["cam1"]) > 20.0


# -- the paper's error in levels (item 3) ----------------------------------------------------
@pytest.mark.parametrize(("light_delay", "ramp_frames"), [(1, 0), (2, 2), (3, 3)])
def test_levels_error_does_not_limit_cycle_where_the_led_is_strong(light_delay: int,
                                                                   ramp_frames: int) -> None:
    """Two cameras the LED lights strongly (T at duty ≈ 0.09): k_l's step per level of error
    is then worth several times the error, which with the light's delay limit-cycled."""
    cams = [Cam("cam0", 0.0005, 3.0, 2.2, 0), Cam("cam1", 0.002, 3.9, 2.2, 1)]
    least = least_duty(cams)
    trace = run(cams, 240, {"light_error": "levels"}, light_delay=light_delay,
                ramp_frames=ramp_frames)
    tail = trace.duty[120:]  # the last 4 s
    assert tail.max() - tail.min() <= 0.01
    assert abs(tail.mean() - least) <= 0.02
    for c, b in trace.brightness.items():
        assert b[120:].max() - b[120:].min() <= 3.0, c
        assert overshoot_pct(b) <= 10.0, c


# -- the estimators on their own -------------------------------------------------------------
def test_light_model_recovers_response_dead_zone_and_ratio() -> None:
    """Frames of X = 300·(e·(0.1 + (d − 0.05)+))^0.45 (noise 0.5 %): the fit finds κ and the
    dead zone, predicts the light ratio between duties and the brightness at other settings,
    and its bounds hold the truth."""
    rng = np.random.default_rng(3)

    def x(e: float, d: float) -> float:
        return 300.0 * (e * (0.1 + max(d - 0.05, 0.0))) ** 0.45

    model = LightModel()
    assert model.light_ratio(0.1, 0.3) == 1.0  # no fit yet: no feed-forward
    assert model.brightness_bounds(30.0, 1.0, 0.1, 1.0, 1.0) == (0.0, math.inf)
    steps = [(0.0, 1.0), (0.02, 1.0), (0.08, 1.0), (0.14, 0.9), (0.2, 0.8), (0.26, 0.7),
             (0.3, 0.75), (0.33, 0.8), (0.35, 0.8), (0.36, 0.78)]
    for i, (d, e) in enumerate(steps):
        model.add(i / 30.0, x(e, d) * (1.0 + 0.005 * rng.standard_normal()), e, d)
    fit = model.fit
    assert fit is not None
    assert fit.kappa == pytest.approx(0.45, rel=0.1)
    assert fit.dead_zone == pytest.approx(0.05, abs=0.015)
    # L(0.5)/L(0.35) = (0.1 + 0.45) / (0.1 + 0.30) = 1.375
    assert model.light_ratio(0.35, 0.5) == pytest.approx(1.375, rel=0.03)
    assert model.share(0.35) == pytest.approx(0.30 / 0.40, abs=0.05)
    now = x(0.8, 0.35)
    truth = x(1.0, 1.0)  # 300·1.05^0.45 ≈ 306.6
    assert model.brightness_at(now, 0.8, 0.35, 1.0, 1.0) == pytest.approx(truth, rel=0.05)
    least, most = model.brightness_bounds(now, 0.8, 0.35, 1.0, 1.0)
    assert least <= truth * 1.01 and most >= truth * 0.99
    # d* with X(e=1, d*) = 200: 0.1 + d* − 0.05 = (200/300)^(1/0.45) → d* ≈ 0.3386
    need = model.duty_for(now, 0.8, 0.35, 1.0, 200.0)
    assert need == pytest.approx(0.05 - 0.1 + (200.0 / 300.0) ** (1 / 0.45), abs=0.02)


def test_light_model_says_nothing_from_a_dead_zone() -> None:
    model = LightModel()
    for i, d in enumerate([0.0, 0.01, 0.02, 0.03, 0.04, 0.045]):
        model.add(i / 30.0, 20.0, 1000.0, d)  # the LED has not come on yet
    assert model.undetermined
    assert model.brightness_bounds(20.0, 1000.0, 0.045, 2000.0, 1.0)[1] == math.inf


def test_lag_estimator_matches_commands_to_frames() -> None:
    lag = LagEstimator(prior=2)
    commands = [0.0, 0.0, 0.1, 0.2, 0.3, 0.3, 0.25, 0.26, 0.27] + [0.27] * 6
    for k, c in enumerate(commands):
        lag.cycle(commands[k - 3] if k >= 3 else 0.0, c)
    assert lag.lag == 3 and lag.measured
    steady = LagEstimator(prior=2)
    for _ in range(20):
        steady.cycle(0.5, 0.5)  # a steady command fits every lag: the prior stands
    assert steady.lag == 2 and not steady.measured
    with pytest.raises(ValueError, match="prior"):
        LagEstimator(prior=0)
