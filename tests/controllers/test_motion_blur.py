"""Motion blur: image speed from the camera geometry and the exposure cap (hand-computed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from lightwell.controllers.exposure import ExposureLimits, ExposurePlan
from lightwell.controllers.motion_blur import (
    CameraPose,
    Conduit,
    FlowField,
    Motion,
    Wall,
    blur_cap_us,
    conduit_range_m,
    focal_px,
)

# hfov 90° on 320 px: f = 160 px exactly
POSE = {"hfov_deg": 90.0, "width_px": 320, "height_px": 240}
CENTRE = (np.array([0.0]), np.array([0.0]))


def test_focal_length_of_a_90_degree_lens_is_half_the_width():
    assert focal_px(320, 90.0) == pytest.approx(160.0)
    assert CameraPose(yaw_deg=0, **POSE).focal_px == pytest.approx(160.0)


def test_side_on_wall_moves_every_pixel_at_f_v_over_d():
    # looking left (yaw 90°) at a wall 2 m away parallel to the travel, at 1 m/s: 160·1/2
    field = FlowField(CameraPose(yaw_deg=90, **POSE), Wall(distance_m=2.0))
    assert field.samples == 20 * 15  # one per 16×16 px of 320×240
    speeds = field.speeds_px_s(Motion(speed_mps=1.0))
    assert speeds == pytest.approx(np.full(300, 80.0))
    assert field.image_speed_px_s(Motion(speed_mps=2.5)) == pytest.approx(200.0)


def test_oblique_view_scales_by_sin_of_the_angle_to_the_travel():
    # image centre, wall facing the camera at 2 m, view 30° from the travel: f·v·sin 30° / d
    field = FlowField(CameraPose(yaw_deg=30, **POSE), Wall(distance_m=2.0), offsets=CENTRE)
    assert field.speeds_px_s(Motion(speed_mps=1.0))[0] == pytest.approx(160 * 0.5 / 2.0)
    forward = FlowField(CameraPose(yaw_deg=0, **POSE), Wall(distance_m=2.0), offsets=CENTRE)
    assert forward.speeds_px_s(Motion(speed_mps=1.0))[0] == pytest.approx(0.0, abs=1e-12)


def test_turning_moves_the_centre_at_f_omega_and_the_edge_at_f_omega_over_cos2():
    xs, ys = np.array([0.0, 160.0]), np.array([0.0, 0.0])  # centre and right edge (x = f)
    field = FlowField(CameraPose(yaw_deg=0, **POSE), Wall(distance_m=3.0), offsets=(xs, ys))
    w = math.radians(30.0)
    speeds = field.speeds_px_s(Motion(yaw_rate_deg_s=30.0))
    assert speeds[0] == pytest.approx(160 * w)  # 83.78 px/s, whatever the distance
    assert speeds[1] == pytest.approx(160 * w * 2.0)  # (1 + x²/f²) = 2 at x = f
    # turning right is as fast
    assert field.speeds_px_s(Motion(yaw_rate_deg_s=-30.0)) == pytest.approx(speeds)


def test_conduit_range_along_the_view_axis():
    # 10 m conduit, cameras 1 m above the invert (4 m below the axis): sideways the wall is at
    # y² + 4² = 5², 3 m; at 45° the horizontal 3 m is 3/sin 45° = 4.243 m along the ray
    conduit = Conduit(diameter_m=10.0, camera_height_m=1.0)
    dirs = np.array([[0.0, 1.0, 0.0], [math.sqrt(0.5), math.sqrt(0.5), 0.0], [0, 0, -1.0],
                     [1.0, 0.0, 0.0]])
    assert conduit_range_m(conduit, dirs) == pytest.approx([3.0, 3 * math.sqrt(2), 1.0, math.inf])
    # the image centre at 45°: f·v·sin 45° / 4.243 = f·v / 6
    field = FlowField(CameraPose(yaw_deg=45, **POSE), conduit, offsets=CENTRE)
    assert field.speeds_px_s(Motion(speed_mps=1.5))[0] == pytest.approx(160 * 1.5 / 6.0)


def test_conduit_median_counts_only_surfaces_within_reach():
    conduit = Conduit(diameter_m=10.0, camera_height_m=1.0)
    ahead = FlowField(CameraPose(yaw_deg=0, **POSE), conduit)
    side = FlowField(CameraPose(yaw_deg=90, **POSE), conduit)
    assert 0 < ahead.samples < 300  # the far end of the tunnel is left out
    assert side.samples == 300
    slow, fast = (side.image_speed_px_s(Motion(speed_mps=v)) for v in (0.5, 2.0))
    assert fast == pytest.approx(4 * slow)  # linear in the speed


def test_blur_cap_is_max_blur_over_speed_within_the_limits():
    lim = ExposureLimits()  # 20 .. 6000 µs
    assert blur_cap_us(500.0, 1.5, lim) == pytest.approx(3000.0)
    assert blur_cap_us(100.0, 1.5, lim) == 6000.0  # 15 ms: the configured cap
    assert blur_cap_us(1e6, 1.5, lim) == 20.0  # 1.5 µs: the shortest exposure
    assert blur_cap_us(0.0, 1.5, lim) == 6000.0
    for bad in (math.nan, -1.0, math.inf):
        with pytest.raises(ValueError, match="image_speed_px_s"):
            blur_cap_us(bad, 1.5, lim)
    with pytest.raises(ValueError, match="max_blur_px"):
        blur_cap_us(10.0, 0.0, lim)


def test_motion_is_bounded_and_finite():
    with pytest.raises(ValidationError, match="speed_mps"):
        Motion(speed_mps=-0.1)
    with pytest.raises(ValidationError, match="speed_mps"):
        Motion(speed_mps=21.0)
    with pytest.raises(ValidationError, match="yaw_rate_deg_s"):
        Motion(yaw_rate_deg_s=math.nan)
    with pytest.raises(ValidationError, match="yaw_rate_deg_s"):
        Motion.model_validate_json('{"yaw_rate_deg_s": 1e400}')
    with pytest.raises(ValidationError, match="extra"):
        Motion.model_validate({"speed": 1.0})


def test_plan_cuts_times_to_the_motion_cap_and_the_gain_makes_up():
    lim = ExposureLimits(motion_cap_us=2000.0)  # 6000 µs, 17 dB configured
    assert lim.exposure_cap_us == 2000.0 and lim.motion_limited
    assert lim.max_value_us == pytest.approx(2000.0 * 10 ** (17 / 20))  # 14 159 µs
    plan = ExposurePlan(limits=lim)
    s = plan.split(3000.0)
    assert s.exposure_us == pytest.approx(2000.0)
    assert s.gain_db == pytest.approx(20 * math.log10(1.5))  # 3.52 dB
    assert plan.split(1500.0).exposure_us == pytest.approx(1500.0)  # below the cap: as before
    assert plan.split(1e6).exposure_us == 2000.0 and plan.split(1e6).gain_db == 17.0
    # stages beyond the cap stay valid: their times are cut, their gain raised
    staged = ExposurePlan(limits=ExposureLimits(exposure_max_us=30_000, gain_max_db=30,
                                                motion_cap_us=8000.0),
                          stages=[(5000, 5), (10000, 10), (20000, 20)])
    s = staged.split(30_000.0)  # (10 000 µs, 9.54 dB) without the cap
    assert s.exposure_us == 8000.0
    assert s.exposure_value_us == pytest.approx(30_000.0)


def test_a_cap_above_the_configured_one_changes_nothing():
    lim = ExposureLimits(motion_cap_us=9000.0)
    assert lim.exposure_cap_us == 6000.0 and not lim.motion_limited
    assert ExposureLimits(motion_cap_us=5.0).exposure_cap_us == 20.0  # never below the minimum
