"""pid-consensus spends light before gain where motion blur caps the exposure time."""

from __future__ import annotations

import numpy as np

from lightwell.controllers.base import ControlConfig
from lightwell.controllers.consensus import ConsensusController
from lightwell.controllers.exposure import ExposureLimits
from lightwell.controllers.types import CameraSettings, Observation


def _first_step(limits: ExposureLimits) -> tuple[float, CameraSettings]:
    """One camera at 2000 µs, 0 dB, duty 0.5, half the target bright: the next duty, settings."""
    ctl = ConsensusController(ControlConfig(cameras=["c"], limits=limits))
    start = CameraSettings(2000.0, 0.0)
    ctl.reset({"c": start}, 0.5)
    obs = Observation("c", np.full((60, 80), 32, np.uint8), start, 0.0, 0, duty=0.5)
    d = ctl.step([obs], 0.0)
    assert d.duty is not None
    return d.duty, d.settings["c"]


def test_blur_capped_exposure_raises_the_light_not_the_gain():
    duty, s = _first_step(ExposureLimits(motion_cap_us=2000.0))  # 6000 µs cut to 2000 µs
    assert duty > 0.5  # brightness 32 of 64 at the cap: the light rises ...
    assert s.exposure_us <= 2000.0 and s.gain_db == 0.0  # ... and the gain waits for it


def test_without_motion_the_priority_is_exposure_then_gain_then_light():
    duty, s = _first_step(ExposureLimits())
    assert duty < 0.5  # budget left (6000 µs, 17 dB): the light falls ...
    assert s.exposure_us > 2000.0  # ... while the exposure rises


def test_a_motion_cap_above_the_configured_one_keeps_the_priority():
    duty, _ = _first_step(ExposureLimits(motion_cap_us=9000.0))
    assert duty < 0.5
