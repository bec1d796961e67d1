"""CTRE Talon SRX CAN frames (non-FRC firmware), described once in ``talon_srx.dbc``.

Every frame layout lives in the DBC file next to this module, loaded once with cantools; this module
only adds the device id to the arbitration id, clips values into what a signal can carry, and turns
python-can messages into decoded records. Nothing else in the project packs Talon bytes by hand.

All identifiers are 29-bit (extended). Device frames are ``base | device_id`` with the device id
(0..62) in the low 6 bits; 63 (0x3F) is taken by the global enable frame. Byte 0 is sent first.

- Enable, 0x000401BF: byte 0 = 1 enable, 0 disable; DLC 8, other bytes 0. Must arrive at >= 10 Hz;
  the Talon neutralises its output 100 ms after the last one.
- Control_3, 0x02040080 | id: bytes 0-2 demand0, signed 24-bit big-endian (PercentOutput: ±1023 =
  ±100 %); byte 5 bits 0-3 control mode (0 = PercentOutput); byte 7 bit 6 inverted.
- Status_1, 0x02041400 | id: byte 0 bits 0-4 faults (hardware failure, reverse limit, forward limit,
  under-voltage, reset during enable); applied throttle, 11-bit signed, byte 3 bits 2-0 (high) and
  byte 4 (low), counts of 1/1023.
- Status_2, 0x02041440 | id: output current, 10 bits, byte 5 (high 8) and byte 6 bits 7-6 (low 2),
  0.125 A per count.
- Status_4, 0x020414C0 | id: bus voltage = byte 0 × 0.05 V + 4 V; temperature = byte 7 bits 5-0, °C.

References checked (public code, via the project's search tool):

- CrossTheRoadElec/Phoenix-netmf ``CTRE/LowLevel/MotController_LowLevel.cs`` (commits 663992e9,
  08f70e34). Constructor comment: "Enable frame (ArbID $401BF, first data byte is 0 for disable,
  1 for enable, other bytes are zero, DLC=8). Control frame (ArbID uses CONTROL_3)". It defines
  ``CONTROL_3 = 0x040080`` and ``STATUS_01.. = 0x041400..`` on base ``0x02040000`` (Talon SRX).
  ``Set()`` clamps and scales PercentOutput to ±1023, puts demand0's high/mid/low bytes in bytes
  0/1/2 and ``mode_4b`` in byte 5 bits 0-3. ``SetInverted`` sets byte 7 bit 6. Decoders:
  ``GetMotorOutputPercent`` (byte 3 & 7, byte 4, 11-bit sign extension), ``GetOutputCurrent``
  (byte 5, byte 6 & 0xC0, ×0.125), ``GetBusVoltage`` (byte 0 ×0.05 + 4), ``GetTemperature``
  (byte 7 & 0x3F), ``GetFaults`` (byte 0 bits 0-6).
- jtdevs/ros_talon ``src/TalonSRX.cpp`` (a ROS node for a real non-FRC Talon on socketcan): enable
  frame 0x000401BF, data[0] = 1, sent at 20 Hz ("must be sent at least @10Hz"); the same Status_2
  current and Status_4 voltage/temperature decoding; hardware failure in Status_1 byte 0 bit 0;
  device id 0x3F reserved.
- A VictorSPX Arduino/MCP2515 library (found by ``0x000401BF``): enable id and byte 0 = 1; percent
  output frame ``0x040080 | base | id`` with demand ×1023 in bytes 0-2, high byte first.
- wpilibsuite/allwpilib ``hal/lib/Athena/ctre/CanTalonSRX.cpp`` (2015-17 FRC firmware) and an older
  Phoenix-netmf revision: same current encoding but a **different** Status_4 (temperature byte 5
  ×0.645 − 50 °C, voltage byte 6) and Status_1 faults in byte 6. We follow the Phoenix 5 / non-FRC
  layout above.

Confirmed by two or more sources: enable id and byte 0; Control_3 id, demand bytes 0-2 big-endian,
±1023 scale, mode nibble; the status ids; applied-throttle, current, bus-voltage and temperature
positions and scales. Our reading (one source, or sources disagreeing): the Inverted bit; fault
names beyond hardware failure; temperature as whole °C in 6 bits (saturating at 63 °C); and the
8-bit bus voltage, which tops out at 16.75 V, so a 24 V LED supply reads saturated and
:mod:`lightwell.hardware.talon.light` reports a saturated reading as unknown, not as a measurement.
Phoenix-netmf's soft-limit fault bits in byte 3 overlap the applied throttle, so they are left out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lightwell.hardware.base import MissingDependency

try:
    import can as can  # re-exported: the backend and the simulated Talon use frames.can
except ImportError as exc:  # pragma: no cover - exercised only without python-can
    raise MissingDependency(
        "the talon-srx light backend needs python-can: pip install python-can"
    ) from exc
try:
    import cantools
    from cantools.database.can import Database as DbcDatabase
    from cantools.database.can import Message as DbcMessage
except ImportError as exc:  # pragma: no cover - exercised only without cantools
    raise MissingDependency(
        "the talon-srx light backend needs cantools: pip install cantools"
    ) from exc

DBC_PATH = Path(__file__).with_name("talon_srx.dbc")
_database = cantools.database.load_file(str(DBC_PATH))
if not isinstance(_database, DbcDatabase):  # a .dbc always loads as a CAN database
    raise TypeError(f"{DBC_PATH.name} did not load as a CAN database")
DATABASE: DbcDatabase = _database

DEMAND_FULL_SCALE = 1023
DEVICE_ID_MASK = 0x3F
MAX_DEVICE_ID = 62
MODE_PERCENT_OUTPUT = 0

ENABLE = DATABASE.get_message_by_name("Enable")
CONTROL_3 = DATABASE.get_message_by_name("Control_3")
STATUS_1 = DATABASE.get_message_by_name("Status_1")
STATUS_2 = DATABASE.get_message_by_name("Status_2")
STATUS_4 = DATABASE.get_message_by_name("Status_4")


def _maximum(message: DbcMessage, signal: str) -> float:
    value = message.get_signal_by_name(signal).maximum
    if value is None:
        raise ValueError(f"{DBC_PATH.name}: {message.name}.{signal} has no maximum")
    return value


ENABLE_FRAME_ID: int = ENABLE.frame_id
BUS_VOLTAGE_MAX_V: float = _maximum(STATUS_4, "BusVoltage")
TEMPERATURE_MAX_C: float = _maximum(STATUS_4, "Temperature")

_DEVICE_FRAMES = {m.frame_id: m for m in (CONTROL_3, STATUS_1, STATUS_2, STATUS_4)}
STATUS_FAULTS = {
    "Fault_HardwareFailure": "hardware_failure",
    "Fault_RevLimitSwitch": "reverse_limit_switch",
    "Fault_FwdLimitSwitch": "forward_limit_switch",
    "Fault_UnderVoltage": "under_voltage",
    "Fault_ResetDuringEn": "reset_during_enable",
}


@dataclass(frozen=True)
class Decoded:
    """One recognised Talon frame: its DBC name, device id (None for Enable) and signal values."""

    name: str
    device_id: int | None
    signals: dict[str, Any] = field(default_factory=dict)


def check_device_id(device_id: int) -> int:
    """Validate a Talon SRX device id (0..62; 63 is the enable frame's)."""
    if not isinstance(device_id, int) or not 0 <= device_id <= MAX_DEVICE_ID:
        raise ValueError(
            f"Talon SRX device_id must be an int in 0..{MAX_DEVICE_ID}, got {device_id!r}"
        )
    return device_id


def duty_to_demand(duty: float) -> int:
    """PercentOutput demand for a duty in [-1, 1]: 1.0 → 1023, 0.36 → 368."""
    value = float(duty)
    if not -1.0 <= value <= 1.0:
        raise ValueError(f"duty must be within [-1, 1] for a Talon demand, got {duty!r}")
    return round(value * DEMAND_FULL_SCALE)


def demand_to_duty(demand: int) -> float:
    """Duty in [-1, 1] for a PercentOutput demand or applied throttle in counts of 1/1023."""
    return max(-1.0, min(1.0, demand / DEMAND_FULL_SCALE))


def _encode(message: DbcMessage, values: Mapping[str, float]) -> bytes:
    """Encode with every signal present, clipped into its DBC range (a real ADC saturates too)."""
    data = {}
    for signal in message.signals:
        value = float(values.get(signal.name, 0))
        low = signal.minimum if signal.minimum is not None else value
        high = signal.maximum if signal.maximum is not None else value
        value = min(max(value, low), high)
        if signal.scale == 1 and signal.offset == 0:
            value = round(value)
        data[signal.name] = value
    return message.encode(data)


def _message(frame: DbcMessage, device_id: int | None, values: Mapping[str, float]
             ) -> can.Message:
    arbitration_id = frame.frame_id if device_id is None else frame.frame_id | device_id
    return can.Message(
        arbitration_id=arbitration_id, is_extended_id=True, data=_encode(frame, values)
    )


def enable_message(enabled: bool = True) -> can.Message:
    """The global enable frame (0x000401BF); ``enabled=False`` asks every Talon to disable."""
    return _message(ENABLE, None, {"Enable": 1 if enabled else 0})


def control_message(device_id: int, demand: int, *, inverted: bool = False) -> can.Message:
    """The Control_3 PercentOutput demand frame for one Talon."""
    check_device_id(device_id)
    if not -DEMAND_FULL_SCALE <= int(demand) <= DEMAND_FULL_SCALE:
        raise ValueError(f"demand must be within ±{DEMAND_FULL_SCALE}, got {demand!r}")
    values = {"Demand0": int(demand), "ModeSelect": MODE_PERCENT_OUTPUT, "Inverted": int(inverted)}
    return _message(CONTROL_3, device_id, values)


def status_messages(
    device_id: int,
    *,
    applied_throttle: int,
    current_a: float,
    bus_voltage_v: float,
    temperature_c: float,
    faults: frozenset[str] = frozenset(),
) -> list[can.Message]:
    """Status_1, Status_2 and Status_4 as a Talon would send them (values clipped to range)."""
    check_device_id(device_id)
    unknown = set(faults) - set(STATUS_FAULTS.values())
    if unknown:
        known = sorted(STATUS_FAULTS.values())
        raise ValueError(f"unknown Talon fault(s) {sorted(unknown)}; known: {known}")
    status_1: dict[str, float] = {"AppliedThrottle": applied_throttle}
    status_1.update({sig: float(name in faults) for sig, name in STATUS_FAULTS.items()})
    return [
        _message(STATUS_1, device_id, status_1),
        _message(STATUS_2, device_id, {"OutputCurrent": current_a}),
        _message(STATUS_4, device_id, {"BusVoltage": bus_voltage_v, "Temperature": temperature_c}),
    ]


def _signals(frame: DbcMessage, data: bytes) -> dict[str, Any]:
    """The decoded signal values of a (non-container) frame, choices as raw numbers."""
    signals = frame.decode(data, decode_choices=False)
    if not isinstance(signals, dict):  # only container frames decode to a list of frames
        raise TypeError(f"{frame.name} decoded to {type(signals).__name__}, not signals")
    return dict(signals)


def decode(msg: can.Message) -> Decoded | None:
    """Decode a Talon frame described in the DBC; None for any other frame on the bus."""
    if not msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
        return None
    if msg.arbitration_id == ENABLE_FRAME_ID:
        return Decoded("Enable", None, _signals(ENABLE, bytes(msg.data)))
    frame = _DEVICE_FRAMES.get(msg.arbitration_id & ~DEVICE_ID_MASK)
    if frame is None or len(msg.data) < frame.length:
        return None
    signals = _signals(frame, bytes(msg.data[: frame.length]))
    return Decoded(frame.name, msg.arbitration_id & DEVICE_ID_MASK, signals)


def faults_of(status_1: dict[str, Any]) -> list[str]:
    """The fault names set in a decoded Status_1."""
    return [name for sig, name in STATUS_FAULTS.items() if status_1.get(sig)]
