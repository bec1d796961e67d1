"""``lightwell capture-scene`` on Aravis' fake GigE Vision camera, in a private network
namespace (tests/hardware/aravis_scene_scenario.py under ``unshare -n``, as root). In CI (``CI``
set) missing prerequisites fail the tests instead of skipping them, as in test_aravis_camera.py.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from tests.hardware.aravis_namespace import run_scenario

SCENARIO = Path(__file__).with_name("aravis_scene_scenario.py")


@pytest.fixture(scope="module")
def scenario() -> dict[str, Any]:
    return run_scenario(SCENARIO, timeout_s=280, what="Aravis fake-camera tests")


def test_the_capture_writes_a_full_sensor_map_with_the_rigs_geometry(scenario) -> None:
    cap = scenario["capture"]
    assert cap["rc"] == 0, cap
    assert scenario["map_shape"] == [2200, 3208, 3]
    meta = scenario["sidecar"]
    assert (meta["width"], meta["height"], meta["pixel_format"]) == (3208, 2200, "BayerRG8")
    assert (meta["hfov_deg"], meta["yaw_deg"], meta["pitch_deg"]) == (60.0, 90, -10)
    assert meta["focal_px"] == pytest.approx(1604 / math.tan(math.radians(30)), rel=1e-6)
    assert meta["response"]["source"] == "recovered" and meta["rig"] == "fake-gige"


def test_the_bracket_is_what_the_camera_applied_across_the_limits(scenario) -> None:
    bracket = scenario["sidecar"]["bracket"]
    assert len(bracket) == 4  # 2000 µs at 0 dB .. 10000 µs at 3 dB: 2.8 stops
    assert bracket[0]["exposure_us"] == 2000 and bracket[-1]["exposure_us"] == 10000
    for frame in bracket:  # read back from the camera: whole µs and whole dB
        assert frame["exposure_us"] == int(frame["exposure_us"])
        assert frame["gain_db"] == int(frame["gain_db"])
    values = [f["exposure_value_us"] for f in bracket]
    assert values == sorted(values) and values[-1] / values[0] > 2 ** 2.5


def test_a_camera_that_does_not_answer_is_one_line_and_no_file(scenario) -> None:
    absent = scenario["absent"]
    assert absent["rc"] == 1, absent
    assert len(absent["stderr_lines"]) == 1, absent
    line = absent["stderr_lines"][0]
    assert line.startswith("error: camera 'gige0'") and "127.0.0.9" in line
    assert "no GigE Vision device answers" in line
    assert absent["wrote"] == []
