"""The Aravis backend against Aravis' fake GigE Vision cameras, in a private network namespace.

tests/hardware/aravis_scenario.py runs under ``unshare -n`` (root), hosts two fake cameras on
127.0.0.2 and 127.0.0.3 and reports JSON; these tests assert on it. In CI (``CI`` set) missing
prerequisites fail the tests instead of skipping them.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import pytest

from tests.hardware.aravis_namespace import run_scenario

SCENARIO = Path(__file__).with_name("aravis_scenario.py")


@pytest.fixture(scope="module")
def scenario() -> dict[str, Any]:
    return run_scenario(SCENARIO, timeout_s=150, what="Aravis fake-camera tests")


def test_fake_cameras_have_the_3208x2200_sensor(scenario: dict[str, Any]) -> None:
    for key in ("fake_a", "fake_b"):
        assert (scenario[key]["width"], scenario[key]["height"]) == (3208, 2200)


def test_auto_exposure_and_auto_gain_are_switched_off(scenario: dict[str, Any]) -> None:
    # the fake cameras power up with both set to Continuous
    assert scenario["auto_after_open"] == {"a": ["Off", "Off"], "b": ["Off", "Off"]}


def test_frames_have_the_right_size_and_format(scenario: dict[str, Any]) -> None:
    bayer = scenario["bayer"]
    assert bayer["shape"] == [2200, 3208]
    assert bayer["dtype"] == "uint8"
    assert bayer["pixel_format"] == "BayerRG8"
    assert bayer["colormap_consistent"], "reference frame is not the fake camera's ramp"


def test_settings_written_for_a_frame_are_in_that_frame(scenario: dict[str, Any]) -> None:
    frames = scenario["bayer"]["frames"]
    assert len(frames) == 5
    for frame in frames:
        assert frame["source"] == "readback"
        assert frame["mismatch_own"] == 0.0, frame
        assert frame["mismatch_previous"] > 0.3, "frames would not reveal a one-frame lag"
    for frame in frames[:4]:
        assert frame["metadata"] == frame["requested"]


def test_metadata_carries_the_applied_not_the_requested_values(scenario: dict[str, Any]) -> None:
    last = scenario["bayer"]["frames"][-1]
    assert last["requested"] == [12345.6, 1.6]
    assert last["metadata"] == [12345.0, 1.0]  # whole µs and whole dB on this camera


def test_mono8_brightness_grows_with_exposure_as_predicted(scenario: dict[str, Any]) -> None:
    rows = scenario["mono"]["rows"]
    means = [row["mean"] for row in rows]
    assert all(b > a + 5.0 for a, b in itertools.pairwise(means)), means
    for row in rows:
        assert row["mismatch"] == 0.0
        assert math.isclose(row["mean"], row["predicted_mean"], abs_tol=1e-9)


def test_two_cameras_at_once(scenario: dict[str, Any]) -> None:
    rows = scenario["two"]["rows"]
    for k, row in enumerate(rows):
        assert row["a"] == ["cam-a", 8000.0 + 1000 * k, 1.0, [2200, 3208]]
        assert row["b"] == ["cam-b", 30000.0 - 5000 * k, 0.0, [2200, 3208]]
        assert row["b_mismatch"] == 0.0


def test_packet_size_is_applied_and_no_packets_are_lost(scenario: dict[str, Any]) -> None:
    stats = scenario["stats_a"]
    assert stats["packet_size"] == 8192
    assert stats["n_completed_buffers"] == 6
    assert stats["n_missing_packets"] == 0
    assert stats["incomplete_frames"] == 0


def test_lost_packets_are_resent_and_frames_stay_whole(scenario: dict[str, Any]) -> None:
    lossy = scenario["lossy"]
    delta = lossy["delta"]
    assert delta["n_missing_packets"] > 0 and delta["n_resend_requests"] > 0  # really lost
    assert delta["incomplete_frames"] > 0  # ... detected, counted and not delivered
    assert len(lossy["rows"]) >= 8, (delta, lossy["failures"][:2])
    assert all(r["mismatch"] == 0.0 for r in lossy["rows"])  # every delivered frame whole


def test_vanished_camera_gives_a_clear_error_then_reconnects(scenario: dict[str, Any]) -> None:
    rec = scenario["reconnect"]
    first, absent = rec["first"], rec["while_absent"]
    assert first["error"] == "CameraDisconnected"
    assert "127.0.0.2" in first["message"] and "reopen" in first["message"]
    assert first["seconds"] < 5.0 and not first["connected_after"]
    assert absent["error"] == "CameraDisconnected" and absent["seconds"] < 2.0
    assert rec["other_while_absent"] == [2200, 3208]  # the other camera is unaffected
    after = rec["after_return"]
    assert after["shape"] == [2200, 3208]
    assert after["metadata"] == [15000.0, 2.0]  # last settings re-applied on the new session
    assert after["mono_mismatch"] == 0.0
    assert after["stats"] == {"disconnects": 1, "reconnects": 1}
    assert after["exposure_auto"] == "Off"


def test_hardware_trigger_without_pulses_times_out_cleanly(scenario: dict[str, Any]) -> None:
    hw = scenario["other_modes"]["hardware"]
    assert hw["error"] == "FrameTimeout" and "hardware trigger on Line0" in hw["message"]
    assert hw["seconds"] < 1.5 and hw["connected_after"]


def test_free_run_streams_frames_with_their_settings(scenario: dict[str, Any]) -> None:
    free = scenario["other_modes"]["free-run"]
    assert free["shapes"] == [[2200, 3208]] * 4
    assert free["sequences"] == [1, 2, 3, 4]
    assert free["last_metadata"] == [20000.0, 1.0]
    assert free["last_mismatch"] == 0.0


def test_absent_camera_is_reported_by_address(scenario: dict[str, Any]) -> None:
    absent = scenario["absent"]
    assert absent["error"] == "CameraError" and "127.0.0.9" in absent["message"]


def test_scenario_is_quick(scenario: dict[str, Any]) -> None:
    assert scenario["total_s"] < 60.0
