"""Talon SRX frame layouts: the DBC encodings against bytes packed by hand from the references."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lightwell.hardware.talon import frames


def test_duty_to_demand_matches_talon_scaling() -> None:
    assert frames.duty_to_demand(0.36) == 368
    assert frames.duty_to_demand(1.0) == 1023
    assert frames.duty_to_demand(0.0) == 0
    assert frames.duty_to_demand(-1.0) == -1023
    assert frames.demand_to_duty(1023) == 1.0
    with pytest.raises(ValueError, match="duty"):
        frames.duty_to_demand(1.5)


def test_control_frame_bytes() -> None:
    msg = frames.control_message(0, 368)
    assert msg.is_extended_id
    assert msg.arbitration_id == 0x02040080
    assert bytes(msg.data) == bytes([0x00, 0x01, 0x70, 0, 0, 0x00, 0, 0])  # mode 0 in byte 5
    msg = frames.control_message(5, -1023, inverted=True)
    assert msg.arbitration_id == 0x02040085
    assert bytes(msg.data) == bytes([0xFF, 0xFC, 0x01, 0, 0, 0, 0, 0x40])


def test_enable_frame_bytes() -> None:
    on, off = frames.enable_message(True), frames.enable_message(False)
    assert on.arbitration_id == off.arbitration_id == 0x000401BF
    assert on.is_extended_id and on.dlc == 8
    assert bytes(on.data) == bytes([1, 0, 0, 0, 0, 0, 0, 0])
    assert bytes(off.data) == bytes(8)


def test_bad_device_id_and_demand_are_rejected() -> None:
    with pytest.raises(ValueError, match="device_id"):
        frames.control_message(63, 0)
    with pytest.raises(ValueError, match="demand"):
        frames.control_message(0, 1024)


def _frame(arbitration_id: int, data: list[int]) -> can.Message:
    return can.Message(arbitration_id=arbitration_id, is_extended_id=True, data=bytes(data))


def test_status_decoding_of_hand_packed_frames() -> None:
    # Status_1, device 3: hardware failure + under-voltage (byte 0 bits 0, 3), applied -5 as an
    # 11-bit two's complement 0x7FB split as byte 3 bits 2-0 = 0b111 and byte 4 = 0xFB.
    s1 = frames.decode(_frame(0x02041403, [0x09, 0, 0, 0x07, 0xFB, 0, 0, 0]))
    assert s1 is not None and s1.name == "Status_1" and s1.device_id == 3
    assert s1.signals["AppliedThrottle"] == -5
    assert frames.faults_of(s1.signals) == ["hardware_failure", "under_voltage"]
    # Status_2: 117 counts × 0.125 A = 14.625 A -> byte 5 = 117 >> 2, byte 6 bits 7-6 = 117 & 3;
    # the other bits of byte 6 (sticky faults) are set and must not leak into the current.
    s2 = frames.decode(_frame(0x02041443, [0xAA, 0, 0, 0, 0, 0x1D, 0x40 | 0x3F, 0xFF]))
    assert s2 is not None and s2.signals["OutputCurrent"] == pytest.approx(14.625)
    # Status_4: 160 × 0.05 + 4 = 12.0 V in byte 0; 40 °C in byte 7 bits 5-0 (bits 7-6 set).
    s4 = frames.decode(_frame(0x020414C3, [160, 0x11, 0, 0, 0, 0, 0, 0xC0 | 40]))
    assert s4 is not None
    assert s4.signals["BusVoltage"] == pytest.approx(12.0)
    assert s4.signals["Temperature"] == 40


def test_status_encoding_saturates_like_the_talon() -> None:
    s1, s2, s4 = (
        frames.decode(m)
        for m in frames.status_messages(
            7, applied_throttle=368, current_a=5.3, bus_voltage_v=24.0, temperature_c=90.0
        )
    )
    assert s1 is not None and s1.signals["AppliedThrottle"] == 368 and s1.device_id == 7
    assert s2 is not None and s2.signals["OutputCurrent"] == pytest.approx(5.25)  # 0.125 A steps
    assert s4 is not None
    assert s4.signals["BusVoltage"] == pytest.approx(frames.BUS_VOLTAGE_MAX_V)
    assert s4.signals["Temperature"] == frames.TEMPERATURE_MAX_C
    with pytest.raises(ValueError, match="fault"):
        frames.status_messages(
            0,
            applied_throttle=0,
            current_a=0,
            bus_voltage_v=12,
            temperature_c=20,
            faults=frozenset({"on_fire"}),
        )


def test_foreign_frames_are_not_decoded() -> None:
    victor_status_1 = _frame(0x01041400, [0] * 8)
    standard_id = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
    unknown_talon_frame = _frame(0x02041480, [0] * 8)  # Status_3, not described
    for msg in (victor_status_1, standard_id, unknown_talon_frame):
        assert frames.decode(msg) is None


@given(st.integers(-1023, 1023), st.integers(0, 62), st.booleans())
def test_control_frame_round_trip(demand: int, device_id: int, inverted: bool) -> None:
    decoded = frames.decode(frames.control_message(device_id, demand, inverted=inverted))
    assert decoded is not None and decoded.name == "Control_3"
    assert decoded.device_id == device_id
    assert decoded.signals["Demand0"] == demand
    assert decoded.signals["ModeSelect"] == frames.MODE_PERCENT_OUTPUT
    assert decoded.signals["Inverted"] == int(inverted)


@pytest.mark.parametrize("package", ["can", "cantools"])
def test_missing_package_names_what_to_install(package: str) -> None:
    code = (
        f"import sys; sys.modules[{package!r}] = None\n"
        "from lightwell.hardware.base import MissingDependency\n"
        "try:\n    import lightwell.hardware.talon.light\n"
        "except MissingDependency as exc:\n    print(exc)\n"
    )
    repo = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=repo, capture_output=True, text=True, timeout=30
    )
    pip_name = {"can": "python-can", "cantools": "cantools"}[package]
    assert f"pip install {pip_name}" in out.stdout, out.stderr
