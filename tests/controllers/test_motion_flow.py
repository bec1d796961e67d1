"""Optical-flow image speed on synthetic frames whose motion is known exactly."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lightwell.controllers.motion_flow import FlowEstimator


def _texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.uniform(0, 255, (300, 400)).astype(np.float32), (0, 0), 2.0)
    big = (big - big.mean()) / big.std() * 40 + 120
    return np.clip(big, 0, 255).astype(np.float32)


def _shifted(tex: np.ndarray, dx: float, dy: float = 0.0) -> np.ndarray:
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    out = cv2.warpAffine(tex, m, (tex.shape[1], tex.shape[0]), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REFLECT)
    return np.clip(out[50:250, 50:350], 0, 255).astype(np.uint8)  # 300 × 200 px


@pytest.mark.parametrize(("dx", "dy"), [(1.5, 0.0), (-4.0, 3.0), (0.3, 0.0)])
def test_constant_shift_is_measured_in_sensor_px_per_s(dx, dy):
    tex, flow = _texture(), FlowEstimator(pause_s=0.0)
    estimates = [flow.add(_shifted(tex, i * dx, i * dy), i / 30.0, px_scale=2.0)
                 for i in range(7)]  # one span of 6 frames
    assert estimates[:6] == [None] * 6
    # (dx, dy) image px per frame, 2 sensor px per image px, 30 frames/s
    assert estimates[6] == pytest.approx(np.hypot(dx, dy) * 2.0 * 30.0, rel=0.03)
    assert flow.last_time_s == pytest.approx(6 / 30.0)


def test_brightness_changes_between_frames_do_not_count_as_motion():
    tex, flow = _texture(1), FlowEstimator(pause_s=0.0)
    for i in range(7):  # 10 % brighter every frame (a controller stepping its exposure)
        img = _shifted(tex, 2.0 * i).astype(np.float32) * min(1.0 + 0.1 * i, 1.6)
        est = flow.add(np.clip(img, 0, 255).astype(np.uint8), i / 30.0)
    assert est == pytest.approx(60.0, rel=0.05)


def test_rests_between_spans_and_averages_the_last_window():
    tex, flow = _texture(2), FlowEstimator(pause_s=0.3, window=2)
    times = np.arange(40) / 30.0
    speeds = [flow.add(_shifted(tex, 1.0 * i), t) for i, t in enumerate(times)]
    ends = [i for i, s in enumerate(speeds) if s is not None]
    # corners at frame 0, tracked through 6 frames; rest 0.3 s (frames 7-14); corners at 15 (0.5 s)
    assert ends[:2] == [6, 21]
    assert flow.speed_px_s == pytest.approx(30.0, rel=0.03)


def test_nothing_to_track_gives_no_estimate_and_bad_input_is_refused():
    flow = FlowEstimator(pause_s=0.0)
    for i in range(8):
        assert flow.add(np.zeros((200, 300), np.uint8), i / 30.0) is None  # black
        assert flow.add(np.full((200, 300), 128, np.uint8), i / 30.0 + 0.01) is None  # flat
    assert flow.speed_px_s is None
    tex = _texture(3)
    for i, t in enumerate([0.0, 1 / 30, 1.0, 1.0 + 1 / 30]):  # a 0.97 s gap restarts the span
        flow.add(_shifted(tex, i), t)
    assert flow.speed_px_s is None
    with pytest.raises(ValueError, match="8-bit"):
        flow.add(np.zeros((10, 10), np.float32), 0.0)
    with pytest.raises(ValueError, match="px_scale"):
        flow.add(np.zeros((10, 10), np.uint8), 0.0, px_scale=0.0)
