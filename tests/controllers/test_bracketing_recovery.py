"""Bracketing recovers from every light switch (issue 14, item 1), in the tests' camera model.

The light goes 500 lx → 3 lx → 500 lx → 3 lx (the tests' scales, ×1/167 and back) every
SEGMENT frames after a first segment that starts 2.7 stops over-exposed; a 2-frame actuation
delay, 30 Hz. Responses: linear and the measured (narrow) Memorial one with a user's calibration
(:func:`tests.controllers.bracket_model.calibrated`), gamma 2.2 with the controller's default.
Patterns 4 (SUSO), 6 (SSUSSO) and SOSU.

Pass: in every segment, every standard frame from SETTLE_FRAMES after the switch to the end of
the segment is exposed within 1/3 stop of the brute-force optimum of that segment's light
(:func:`~tests.controllers.bracket_model.true_optimum`). SETTLE_FRAMES is 24, 800 ms at 30 Hz:
the issue's worst-case target for the light switch (item 9); 1/3 stop is the evaluation's
settling band. Before the fix the standard exposure stayed at the dark optimum (or at the
first white bracket) after the lights came on.
"""

from __future__ import annotations

import math
from collections import deque

import pytest

from lightwell.controllers import registry
from lightwell.controllers.base import ControlConfig
from lightwell.controllers.exposure import ExposureLimits
from lightwell.controllers.types import CameraSettings, Observation
from tests.controllers.bracket_model import (
    BRIGHT,
    DARK,
    calibrated,
    render,
    scene,
    true_optimum,
)

CONTROLLER = "bracketing"
LIMITS = ExposureLimits(exposure_min_us=10, exposure_max_us=1_000_000, gain_max_db=0)
SEGMENT = 48
SETTLE_FRAMES = 24  # 800 ms at 30 Hz
BAND_STOPS = 1.0 / 3.0
LIGHTS = [BRIGHT, DARK, BRIGHT, DARK, BRIGHT]
CASES = [("linear", True), ("gamma-2.2", False), ("measured", True)]


def controller(params: dict) -> object:
    return registry.create(CONTROLLER, ControlConfig(cameras=["c0"], limits=LIMITS), params)


def run_switches(response: str, use_calibration: bool, pattern: str, scene_seed: int = 3,
                 lights: list[float] = LIGHTS, start_us: float = 2000.0, delay: int = 2,
                 extra: dict | None = None) -> list[list[tuple[int, float]]]:
    """(frame within the segment, exposure value) of every standard frame, per segment."""
    irradiance = scene(scene_seed)
    params: dict = {"pattern": pattern, **(extra or {})}
    if use_calibration:
        params["response"] = calibrated(response).to_json()
    ctl = controller(params)
    start = CameraSettings(start_us, 0.0)
    ctl.reset({"c0": start}, 0.0)
    pending = deque([start] * delay)
    out: list[list[tuple[int, float]]] = []
    n = 0
    for scale in lights:
        standard = []
        for k in range(SEGMENT):
            s = pending.popleft()
            image = render(irradiance, s.exposure_value_us, scale, response)
            d = ctl.step([Observation("c0", image, s, n / 30, n)], n / 30)
            if d.publish["c0"]:
                standard.append((k, s.exposure_value_us))
            pending.append(d.settings["c0"])
            n += 1
        out.append(standard)
    return out


def misses(response: str, use_calibration: bool, pattern: str, **kw) -> list[str]:
    """Standard frames outside the band after SETTLE_FRAMES, described per segment."""
    irradiance = scene(kw.get("scene_seed", 3))
    lights = kw.get("lights", LIGHTS)
    report = []
    for i, (scale, frames) in enumerate(zip(lights, run_switches(response, use_calibration,
                                                                  pattern, **kw), strict=True)):
        optimum = true_optimum(irradiance, scale, response)
        bad = [(k, round(e)) for k, e in frames
               if k >= SETTLE_FRAMES and abs(math.log2(e / optimum)) > BAND_STOPS]
        if bad:
            report.append(f"segment {i} (optimum {optimum:.0f} us): {bad[:4]}")
    return report


@pytest.mark.parametrize("pattern", ["4", "6", "SOSU"])
@pytest.mark.parametrize("response,use_calibration", CASES)
def test_every_light_switch_settles_within_800_ms(response, use_calibration, pattern):
    assert misses(response, use_calibration, pattern) == []


def test_starting_white_recovers():
    """Every seed saturated from the first frame (1 s exposure in the 500 lx light): the first
    control has no information, and the controller must still find its way down (7 stops)."""
    assert misses("gamma-2.2", False, "4", lights=[BRIGHT], start_us=1e6) == []


@pytest.mark.parametrize("pattern", ["4", "6", "SOSU"])
def test_starting_black_recovers_with_a_narrow_calibrated_response(pattern):
    """Every seed black from the first frame (10 µs in the 3 lx light: the linear camera reads
    0 everywhere) and a calibration whose toe is extrapolated: the way up, 13 stops, and no
    drift from synthesising black areas or the toe."""
    assert misses("linear", True, pattern, lights=[DARK], start_us=10.0) == []


def test_clipped_frames_activate_control_whatever_the_illumination_criterion_says():
    """With the illumination criterion at its least sensitive (a change of more than 100 %),
    the lights coming on (standard frames from level ~150 to white) still start control: the
    standard frames are more than 5 % saturated."""
    extra = {"illumination_threshold": 1.0}
    assert misses("gamma-2.2", False, "4", lights=[DARK, BRIGHT], extra=extra) == []
