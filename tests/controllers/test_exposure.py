import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from lightwell.controllers.exposure import ExposureLimits, ExposurePlan, exposure_value_us

SEED001_LIMITS = ExposureLimits(exposure_min_us=10, exposure_max_us=20000, gain_max_db=20)
SEED001_PLAN = ExposurePlan(
    limits=SEED001_LIMITS, stages=[(5000, 5), (10000, 10), (20000, 20)]
)


def test_exposure_value():
    assert exposure_value_us(5000, 5) == pytest.approx(8891.4, rel=1e-4)  # seed 001: 8.89 ms
    assert exposure_value_us(10000, 10) == pytest.approx(31622.8, rel=1e-4)  # 31.62 ms
    assert exposure_value_us(20000, 20) == pytest.approx(200000.0)  # 200 ms


def test_seed001_example_exactly():
    s = SEED001_PLAN.split(10000.0)  # 10 ms -> [5.62 ms, 5 dB]
    assert round(s.exposure_us / 1000, 2) == 5.62
    assert s.gain_db == 5.0


# Expected splits worked out by hand from the stage rule (time first at the gain reached so far,
# then gain at that stage's time), with 10^(5/20) = 1.778279 and 10^(10/20) = 3.162278.
SEED001_SPLITS = [
    (5.0, 10.0, 0.0),  # below e_min = 10 us at 0 dB: clamped
    (3000.0, 3000.0, 0.0),  # stage 1, time ramp at 0 dB
    (5000.0, 5000.0, 0.0),  # stage 1's time reached
    (7000.0, 5000.0, 2.922561),  # stage 1, gain ramp: 20·log10(7000 / 5000)
    (12000.0, 6748.096, 5.0),  # stage 2, time ramp at 5 dB: 12000 / 1.778279
    (20000.0, 10000.0, 6.020600),  # stage 2, gain ramp: 20·log10(20000 / 10000)
    (40000.0, 12649.11, 10.0),  # stage 3, time ramp at 10 dB: 40000 / 3.162278
    (100000.0, 20000.0, 13.979400),  # stage 3, gain ramp: 20·log10(100000 / 20000)
    (200000.0, 20000.0, 20.0),  # e_max = 20000 us · 10^(20/20)
    (1e6, 20000.0, 20.0),  # above e_max: clamped
]


@pytest.mark.parametrize(("value_us", "exposure_us", "gain_db"), SEED001_SPLITS)
def test_seed001_plan_splits_hand_computed(value_us, exposure_us, gain_db):
    s = SEED001_PLAN.split(value_us)
    assert s.exposure_us == pytest.approx(exposure_us, rel=1e-6)
    assert s.gain_db == pytest.approx(gain_db, abs=1e-6)


# The default plan: one stage (6000 us, 17 dB), exposure time first, then gain; e_min = 20 us.
DEFAULT_SPLITS = [
    (5.0, 20.0, 0.0),  # below e_min: clamped
    (3000.0, 3000.0, 0.0),
    (6000.0, 6000.0, 0.0),
    (12000.0, 6000.0, 6.020600),  # 20·log10(12000 / 6000)
    (30000.0, 6000.0, 13.979400),  # 20·log10(30000 / 6000)
    (1e9, 6000.0, 17.0),  # above e_max = 6000 us · 10^(17/20): clamped
]


def test_default_plan_is_exposure_then_gain_with_seed000_caps():
    plan = ExposurePlan()
    assert plan.limits.exposure_max_us == 6000 and plan.limits.gain_max_db == 17
    for value_us, exposure_us, gain_db in DEFAULT_SPLITS:
        s = plan.split(value_us)
        assert s.exposure_us == pytest.approx(exposure_us, rel=1e-6), value_us
        assert s.gain_db == pytest.approx(gain_db, abs=1e-6), value_us


def test_bad_plans_rejected():
    with pytest.raises(ValueError, match="non-decreasing"):
        ExposurePlan(limits=SEED001_LIMITS, stages=[(10000, 5), (5000, 10)])
    with pytest.raises(ValueError, match="exceeds"):
        ExposurePlan(stages=[(7000, 5)])
    with pytest.raises(ValueError):
        ExposureLimits(exposure_min_us=100, exposure_max_us=50)
    with pytest.raises(ValueError, match="finite"):
        ExposurePlan().split(math.nan)


values = st.floats(min_value=1.0, max_value=1e6, allow_nan=False)


@given(values, values)
def test_plan_monotone(a, b):
    lo, hi = sorted((a, b))
    s_lo, s_hi = SEED001_PLAN.split(lo), SEED001_PLAN.split(hi)
    assert s_lo.exposure_value_us <= s_hi.exposure_value_us * (1 + 1e-9)
    assert s_lo.gain_db <= s_hi.gain_db + 1e-9


@given(values)
def test_plan_within_limits_and_round_trips(value):
    s = SEED001_PLAN.split(value)
    lim = SEED001_LIMITS
    assert lim.exposure_min_us - 1e-9 <= s.exposure_us <= lim.exposure_max_us + 1e-9
    assert lim.gain_min_db - 1e-9 <= s.gain_db <= lim.gain_max_db + 1e-9
    clamped = min(max(value, lim.min_value_us), lim.max_value_us)
    assert s.exposure_value_us == pytest.approx(clamped, rel=1e-9)
    again = SEED001_PLAN.split(s.exposure_value_us)
    assert again.exposure_us == pytest.approx(s.exposure_us, rel=1e-9)
    assert again.gain_db == pytest.approx(s.gain_db, abs=1e-9)
