import math

import pytest

from lightwell.controllers.pid import PIDGains, WindowedPID


def test_eq5_window_of_ten_hand_computed():
    # δt = 10: only the last ten errors count; Δt = t_last - t_first of that window.
    pid = WindowedPID(PIDGains(kp=0.0, ki=1.0, kd=0.0, window=10))
    errors = [100.0] * 5 + [1.0] * 10  # the five large ones must fall out of the window
    for k, e in enumerate(errors):
        out = pid.update(e, now_s=0.1 * k)
    assert out == pytest.approx(1.0)  # mean of the last ten (all 1.0)
    # one more sample of 12: window is 9×1 and 1×12 at 0.1 s spacing -> trapezoid / 0.9 s
    out = pid.update(12.0, now_s=1.5)
    area = 8 * 0.1 * 1.0 + 0.5 * (1.0 + 12.0) * 0.1
    assert out == pytest.approx(area / 0.9)


def test_eq5_all_three_terms():
    pid = WindowedPID(PIDGains(kp=2.0, ki=0.5, kd=0.1, window=10))
    pid.update(4.0, 0.0)
    out = pid.update(2.0, 0.5)
    p = 2.0 * 2.0
    i = 0.5 * (0.5 * (4.0 + 2.0) * 0.5) / 0.5
    d = 0.1 * (2.0 - 4.0) / 0.5
    assert out == pytest.approx(p + i + d)
    c = pid.components
    assert (c.p, c.i, c.d) == pytest.approx((p, i, d))


def test_derivative_on_measurement_has_no_setpoint_kick():
    pid = WindowedPID(PIDGains(kp=0.0, ki=0.0, kd=1.0, window=3))
    pid.update(1.0, 0.0, measurement=5.0)
    # set point jumps (error jumps) but the measurement does not move -> no derivative
    pid.update(50.0, 0.1, measurement=5.0)
    assert pid.components.d == 0.0


def test_anti_windup_keeps_integral_from_growing_into_limit():
    pid = WindowedPID(PIDGains(kp=0.0, ki=1.0, kd=0.0, window=10), output_min=-1, output_max=1)
    pid.update(0.5, 0.0)
    for k in range(1, 20):
        assert pid.update(10.0, 0.1 * k) == 1.0
    # the saturating samples were not added, so the window still holds the 0.5 only
    assert pid.components.i == pytest.approx(0.5)
    out = pid.update(-0.5, 3.0)
    assert out < 0.5


def test_reset_forgets_history():
    pid = WindowedPID(PIDGains(kp=0.0, ki=1.0, kd=1.0, window=5))
    for k in range(5):
        pid.update(3.0, k)
    pid.reset()
    assert pid.update(0.0, 10.0) == 0.0


def test_rejects_bad_input():
    pid = WindowedPID(PIDGains())
    with pytest.raises(ValueError, match="finite"):
        pid.update(math.nan, 0.0)
    pid.update(1.0, 1.0)
    with pytest.raises(ValueError, match="backwards"):
        pid.update(1.0, 0.5)
    with pytest.raises(ValueError):
        WindowedPID(PIDGains(), output_min=1, output_max=0)
    with pytest.raises(ValueError):
        PIDGains(window=0)
