"""Mains flicker: exposure snapping (hand-computed) and ripple detection on synthetic series."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lightwell.controllers.exposure import ExposureLimits, ExposurePlan
from lightwell.controllers.flicker import FlickerDetector, avoid_flicker, fit_ripple, half_period_us
from lightwell.controllers.types import CameraSettings


def test_half_periods():
    assert half_period_us(50) == pytest.approx(10_000.0)
    assert half_period_us(60) == pytest.approx(8_333.333, rel=1e-6)


def test_times_of_a_half_period_or_more_snap_down_and_gain_makes_up():
    s = avoid_flicker(CameraSettings(12_000.0, 2.0), 50, gain_max_db=17)
    assert s.exposure_us == pytest.approx(10_000.0)
    assert s.gain_db == pytest.approx(2.0 + 20 * math.log10(1.2))  # 1.5836 dB more
    assert s.exposure_value_us == pytest.approx(CameraSettings(12_000.0, 2.0).exposure_value_us)
    s = avoid_flicker(CameraSettings(25_000.0, 0.0), 60, gain_max_db=17)
    assert s.exposure_us == pytest.approx(3 * 8_333.333, rel=1e-6)  # 24 999.99: three halves


def test_short_times_and_no_mains_are_left_alone_and_the_gain_cap_holds():
    assert avoid_flicker(CameraSettings(9_000.0, 0.0), 50, 17) == CameraSettings(9_000.0, 0.0)
    assert avoid_flicker(CameraSettings(12_000.0, 0.0), 0, 17) == CameraSettings(12_000.0, 0.0)
    capped = avoid_flicker(CameraSettings(19_000.0, 16.0), 50, gain_max_db=17.0)
    assert capped == CameraSettings(10_000.0, 17.0)  # 16 + 5.58 dB would pass the cap


def test_the_plan_snaps_when_the_limits_name_the_mains():
    plan = ExposurePlan(limits=ExposureLimits(exposure_max_us=30_000, gain_max_db=30,
                                              flicker_hz=50))
    assert plan.split(25_000.0).exposure_us == pytest.approx(20_000.0)
    assert plan.split(25_000.0).exposure_value_us == pytest.approx(25_000.0)
    auto = ExposurePlan(limits=ExposureLimits(exposure_max_us=30_000, flicker_hz="auto"))
    assert auto.split(25_000.0).exposure_us == pytest.approx(25_000.0)  # nothing detected yet


def _series(mains_hz, depth, fps=30.0, n=60, steps=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    log_e = steps * np.sin(2 * np.pi * 0.7 * t)  # a controller's small moves, in stops
    b = 80.0 * (1 + 0.3 * log_e) * (1 + depth * np.cos(2 * np.pi * 2 * mains_hz * t + 0.4))
    return t, b + rng.normal(0, 0.3, n), log_e


def test_the_ripple_fit_reads_the_amplitude():
    t, b, _ = _series(50, 0.08)
    amplitude, noise = fit_ripple(t, b, 100.0)
    assert amplitude == pytest.approx(0.08, abs=0.005) and noise < 0.005


def test_120_hz_ripple_at_30_fps_folds_onto_a_constant_and_is_not_claimed():
    t, b, _ = _series(60, 0.08)
    assert fit_ripple(t, b, 120.0) == (0.0, math.inf)


@pytest.mark.parametrize("steps", [0.0, 0.05])
def test_the_detector_finds_50_hz_mains_also_while_the_exposure_moves(steps):
    detector = FlickerDetector()
    t, b, log_e = _series(50, 0.06, steps=steps)
    for ti, bi, le in zip(t, b, log_e, strict=True):
        detector.add(float(ti), float(bi), CameraSettings(2000.0 * 2**le, 0.0))
    assert detector.detect() == 50


def test_the_detector_claims_nothing_without_flicker_or_with_long_exposures():
    quiet = FlickerDetector()
    t, b, _ = _series(50, 0.0)
    for ti, bi in zip(t, b, strict=True):
        quiet.add(float(ti), float(bi), CameraSettings(2000.0, 0.0))
    assert quiet.detect() is None
    long = FlickerDetector()
    t, b, _ = _series(50, 0.06)
    for ti, bi in zip(t, b, strict=True):
        long.add(float(ti), float(bi), CameraSettings(20_000.0, 0.0))
    assert long.detect() is None
