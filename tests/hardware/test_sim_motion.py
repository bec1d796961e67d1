"""The simulated robot's motion: speed changes (hand-computed travel), turning panoramas, and the
image speed each view reports checked against the image itself."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from lightwell.controllers.types import CameraSettings
from lightwell.hardware.sim.camera import SimCamera, SimCameraConfig
from lightwell.hardware.sim.events import LightSwitch, SpeedChange, Timeline
from lightwell.hardware.sim.motion import Ramp
from lightwell.hardware.sim.optics import CameraGeometry
from lightwell.hardware.sim.scene_conduit import ConduitScene
from lightwell.hardware.sim.scene_hdr import HdrScene
from lightwell.hardware.sim.sensor import SensorConfig


def test_ramp_values_and_exact_travel():
    # 0.5 m/s; from 2 s towards 2 m/s over 1 s, cut short at 2.5 s (1.25 m/s) by a ramp to
    # 1 m/s over 1 s; travel = 1.0 + 0.4375 + 0.5625 + 1.5 at 5 s
    r = Ramp(0.5, [(2.0, 2.0, 1.0), (2.5, 1.0, 1.0)])
    assert [r.value(t) for t in (1.0, 2.25, 2.5, 3.0, 3.5, 9.0)] == pytest.approx(
        [0.5, 0.875, 1.25, 1.125, 1.0, 1.0])
    assert r.integral(2.0) == pytest.approx(1.0)
    assert r.integral(2.5) == pytest.approx(1.0 + 0.5 * (0.5 + 1.25) * 0.5)
    assert r.integral(3.5) == pytest.approx(1.4375 + 0.5 * (1.25 + 1.0))
    assert r.integral(5.0) == pytest.approx(2.5625 + 1.5)
    assert r.integral(-2.0) == pytest.approx(-1.0)
    step = Ramp(1.0, [(1.0, 3.0, 0.0)])  # a step: no ramp
    assert step.value(0.999) == 1.0 and step.value(1.0) == 3.0
    assert step.integral(2.0) == pytest.approx(4.0)


def test_speed_changes_drive_the_conduit_and_leave_the_light_alone():
    events = [SpeedChange(at_s=1.0, speed_mps=2.0, ramp_s=0.0), LightSwitch(at_s=3.0, factor=2)]
    scene = ConduitScene(speed_mps=0.5, events=events)
    assert scene.travel_m(1.0) == pytest.approx(0.5)
    assert scene.travel_m(2.0) == pytest.approx(2.5)
    assert scene.state(2.0).ambient_factor == 1.0  # the speed change is no light event
    assert Timeline(events).state(3.5).ambient_factor == 2.0
    with pytest.raises(ValueError, match="cannot turn"):
        ConduitScene(events=[SpeedChange(at_s=1.0, yaw_rate_deg_s=10.0)])
    with pytest.raises(ValidationError, match="speed_mps"):
        SpeedChange(at_s=1.0, speed_mps=-1.0)
    with pytest.raises(ValidationError, match="yaw_rate_deg_s"):
        SpeedChange(at_s=1.0, yaw_rate_deg_s=math.inf)


def _side_camera(scene, yaw_deg: float = 90.0) -> SimCamera:
    cfg = SimCameraConfig(geometry=CameraGeometry(width=320, height=220, yaw_deg=yaw_deg),
                          fps=30.0, sensor=SensorConfig(noise=False))
    return SimCamera(cfg, scene)


def test_image_speed_follows_the_speed_and_matches_the_images_shift():
    # 1 m left of the axis of a 10 m conduit, looking left: the wall is 2 m away, side-on,
    # and the image moves horizontally as a whole; its shift between two frames is measured
    # by phase correlation (the image, not the view's geometry)
    events = [SpeedChange(at_s=1.0, speed_mps=2.0, ramp_s=0.5)]
    scene = ConduitScene(speed_mps=0.5, lateral_offset_m=1.0, ambient_lx=200.0, seed=2,
                         events=events)
    cam = _side_camera(scene)
    slow, fast = cam.view.image_speed_px_s(0.5), cam.view.image_speed_px_s(2.0)
    assert fast == pytest.approx(4.0 * slow)
    assert cam.view.image_speed_px_s(1.25) == pytest.approx(1.25 / 0.5 * slow)  # mid-ramp

    def luma(index: int) -> np.ndarray:
        img = cam.expected_dn(index, CameraSettings(100.0, 0.0)).astype(np.float32)
        return img[0::2, 1::2].copy()  # one green site per 2×2 block: half resolution

    # the texture moves by whole texels (1 cm) per frame: over 0.1 m (frames 0 to 6 at 0.5 m/s)
    # and 0.2 m (64 to 67 at 2 m/s, from 3.39 m) the rounding does not count
    window = cv2.createHanningWindow((160, 110), cv2.CV_32F)
    for first, gap, speed in ((0, 6, 0.5), (64, 3, 2.0)):
        (dx, dy), _ = cv2.phaseCorrelate(luma(first), luma(first + gap), window)
        shift_px_s = 2.0 * math.hypot(dx, dy) * 30.0 / gap  # half-resolution px -> px/s
        truth = cam.view.image_speed_px_s(first / 30.0)
        assert truth == pytest.approx(slow * speed / 0.5)
        assert shift_px_s == pytest.approx(truth, rel=0.1)


def test_a_panorama_turns_at_its_yaw_rate_changes():
    rng = np.random.default_rng(0)
    pano = rng.uniform(0.1, 1.0, (64, 256, 3)).astype(np.float32)
    events = [SpeedChange(at_s=1.0, yaw_rate_deg_s=60.0, ramp_s=0.0)]
    scene = HdrScene(pano, projection="equirect", yaw_rate_deg_s=20.0, events=events)
    assert scene.motion.yaw_deg(2.0) == pytest.approx(20.0 + 60.0)
    cam = _side_camera(scene, yaw_deg=0.0)
    f = cam.config.geometry.focal_px
    slow, fast = cam.view.image_speed_px_s(0.5), cam.view.image_speed_px_s(1.5)
    assert fast == pytest.approx(3.0 * slow)
    # the image centre moves at f·ω, the periphery faster: the median lies above f·ω
    assert f * math.radians(20.0) < slow < 1.3 * f * math.radians(20.0)
    static = _side_camera(HdrScene(pano, projection="equirect"), yaw_deg=0.0)
    assert static.view.image_speed_px_s(1.0) == 0.0
