"""A simulated CTRE Talon SRX that lives on a python-can bus (any interface).

It behaves like the real controller as seen from the bus: it obeys the global enable frame
(neutral output 100 ms after the last one, at once on an explicit disable), applies the latest
Control_3 PercentOutput demand for its device id, and sends Status_1/2/4 periodically with an
electrical model of the LED bar of seed 000 Sec. V-A (0..24 V PWM, ≈350 W at full duty, so the
current is ∝ duty, ≈14.6 A at full), a supply that sags with current, and a temperature rising
first-order with power. Frames are built with :mod:`lightwell.hardware.talon.frames` (the DBC).

``applied_duty`` (LED duty 0..1) is what the optical simulator reads. ``inject_fault`` and
``silence`` are hooks for fault tests.

Run alone, e.g. on the far end of a socat pty pair::

    python -m lightwell.hardware.sim.talon --interface slcan --channel /dev/pts/7 --idle-exit-s 0.5
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from lightwell.hardware.talon import frames
from lightwell.hardware.talon.frames import can

log = logging.getLogger(__name__)
Clock = Callable[[], float]
FAULTS = frozenset({"overtemp", *frames.STATUS_FAULTS.values()})


class SimTalonParams(BaseModel):
    """Model constants of the simulated Talon SRX and its LED load."""

    model_config = ConfigDict(extra="forbid")

    device_id: int = Field(0, ge=0, le=frames.MAX_DEVICE_ID)
    enable_timeout_s: float = Field(0.1, gt=0, description="neutral this long after last enable")
    status_period_s: float = Field(0.01, gt=0, le=0.1)
    supply_voltage_v: float = Field(24.0, gt=0, description="open-circuit LED supply (seed 000)")
    full_power_w: float = Field(350.0, ge=0, description="LED power at duty 1 and full supply")
    source_resistance_ohm: float = Field(0.02, ge=0, description="supply sag per ampere")
    ambient_c: float = 25.0
    thermal_c_per_w: float = Field(0.05, ge=0, description="steady-state rise per watt")
    thermal_tau_s: float = Field(60.0, gt=0)
    led_reversed: bool = Field(False, description="LED wired to the output with reversed polarity")


class SimTalonSrx:
    """A Talon SRX on ``bus``. Call :meth:`start` to listen and send status, :meth:`stop` to end."""

    def __init__(
        self,
        bus: can.BusABC,
        params: SimTalonParams | None = None,
        *,
        clock: Clock = time.monotonic,
        owns_bus: bool = False,
    ) -> None:
        self.params = params if params is not None else SimTalonParams()
        self._bus = bus
        self._owns_bus = owns_bus
        self._clock = clock
        self._lock = threading.Lock()
        self._last_enable_s: float | None = None
        self._enable_byte = 0
        self._demand = 0
        self._inverted = False
        self._faults: set[str] = set()
        self._silent = False
        self._temperature_c = self.params.ambient_c
        self._model_s: float | None = None
        self.enable_frames = 0
        self.control_frames = 0
        self.status_sent = 0  # sets of status frames sent (Status_1, 2 and 4 each)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._notifier: can.Notifier | None = None

    @classmethod
    def open(
        cls,
        interface: str = "virtual",
        channel: str = "lightwell",
        params: SimTalonParams | None = None,
        *,
        bitrate: int = 1_000_000,
        clock: Clock = time.monotonic,
        **bus_options: Any,
    ) -> SimTalonSrx:
        """A simulated Talon on a bus it opens (and shuts down on :meth:`stop`)."""
        bus = can.Bus(interface=interface, channel=channel, bitrate=bitrate, **bus_options)
        return cls(bus, params, clock=clock, owns_bus=True)

    # --- bus side -------------------------------------------------------------------------
    def on_message_received(self, msg: can.Message) -> None:
        """Apply one received frame (called by the bus notifier; usable directly in tests)."""
        decoded = frames.decode(msg)
        if decoded is None:
            return
        with self._lock:
            if decoded.name == "Enable":
                self.enable_frames += 1
                self._enable_byte = int(decoded.signals["Enable"])
                self._last_enable_s = self._clock()
            elif decoded.name == "Control_3" and decoded.device_id == self.params.device_id:
                self.control_frames += 1
                mode = int(decoded.signals["ModeSelect"])
                self._demand = (
                    int(decoded.signals["Demand0"]) if mode == frames.MODE_PERCENT_OUTPUT else 0
                )
                self._inverted = bool(decoded.signals["Inverted"])

    def _enabled_locked(self, now: float) -> bool:
        return (
            self._enable_byte == 1
            and self._last_enable_s is not None
            and now - self._last_enable_s <= self.params.enable_timeout_s
        )

    def _output_locked(self, now: float) -> int:
        """Signed H-bridge output in counts of 1/1023 (0 when disabled)."""
        if not self._enabled_locked(now):
            return 0
        return -self._demand if self._inverted else self._demand

    def _led_duty_locked(self, now: float) -> float:
        output = self._output_locked(now)
        if self.params.led_reversed:
            output = -output
        return max(0.0, frames.demand_to_duty(output))

    def _electrical_locked(self, now: float) -> tuple[float, float, float]:
        """(current_a, bus_voltage_v, power_w) for the present LED duty."""
        p = self.params
        duty = self._led_duty_locked(now)
        full_current_a = p.full_power_w / p.supply_voltage_v
        current_a = duty * full_current_a
        bus_voltage_v = p.supply_voltage_v - p.source_resistance_ohm * current_a
        return current_a, bus_voltage_v, bus_voltage_v * current_a

    # --- readable state -------------------------------------------------------------------
    @property
    def applied_duty(self) -> float:
        """LED duty in [0, 1] actually applied now (0 when disabled or timed out)."""
        with self._lock:
            return self._led_duty_locked(self._clock())

    @property
    def enabled(self) -> bool:
        with self._lock:
            return self._enabled_locked(self._clock())

    @property
    def demand(self) -> int:
        """The last PercentOutput demand received for this device (counts of 1/1023)."""
        with self._lock:
            return self._demand

    @property
    def last_enable_s(self) -> float | None:
        """Clock time of the last enable frame received, None before the first."""
        with self._lock:
            return self._last_enable_s

    @property
    def temperature_c(self) -> float:
        with self._lock:
            return self._temperature_c

    def electrical(self) -> tuple[float, float, float]:
        """(current_a, bus_voltage_v, power_w) now."""
        with self._lock:
            return self._electrical_locked(self._clock())

    # --- fault hooks ----------------------------------------------------------------------
    def inject_fault(self, name: str) -> None:
        """Report a fault, one of :data:`FAULTS`; ``overtemp`` pins the temperature reading high."""
        if name not in FAULTS:
            raise ValueError(f"unknown simulated Talon fault {name!r}; known: {sorted(FAULTS)}")
        with self._lock:
            self._faults.add(name)

    def clear_faults(self) -> None:
        with self._lock:
            self._faults.clear()

    def silence(self, silent: bool = True) -> None:
        """Stop (or resume) sending status frames, as a Talon unplugged from the bus would."""
        with self._lock:
            self._silent = silent

    # --- status loop ----------------------------------------------------------------------
    def step(self) -> list[can.Message]:
        """Advance the thermal model to now; the status frames to send (none when silenced)."""
        p = self.params
        with self._lock:
            now = self._clock()
            dt_s = 0.0 if self._model_s is None else max(0.0, now - self._model_s)
            self._model_s = now
            current_a, bus_voltage_v, power_w = self._electrical_locked(now)
            target_c = p.ambient_c + p.thermal_c_per_w * power_w
            blend = min(1.0, dt_s / p.thermal_tau_s)
            self._temperature_c += (target_c - self._temperature_c) * blend
            if self._silent:
                return []
            overtemp = "overtemp" in self._faults
            temperature_c = frames.TEMPERATURE_MAX_C if overtemp else self._temperature_c
            status_faults = frozenset(self._faults - {"overtemp"})
            output = self._output_locked(now)
        return frames.status_messages(
            p.device_id,
            applied_throttle=output,
            current_a=current_a,
            bus_voltage_v=bus_voltage_v,
            temperature_c=temperature_c,
            faults=status_faults,
        )

    def _run(self) -> None:
        while not self._stop.wait(self.params.status_period_s):
            messages = self.step()
            for msg in messages:
                try:
                    self._bus.send(msg)
                except can.CanError as exc:  # bus gone: stop sending, as an unplugged Talon
                    if not self._stop.is_set():
                        log.warning("simulated Talon SRX stops sending status: %s", exc)
                    return
            self.status_sent += bool(messages)

    def start(self) -> SimTalonSrx:
        if self._thread is not None:
            return self
        self._stop.clear()
        self._notifier = can.Notifier(self._bus, [self.on_message_received], timeout=0.02)
        self._thread = threading.Thread(target=self._run, name="sim-talon-status", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop listening and sending; shut the bus down if this object opened it. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        if self._owns_bus:
            self._owns_bus = False
            self._bus.shutdown()

    def __enter__(self) -> SimTalonSrx:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="A simulated Talon SRX on a CAN bus.")
    ap.add_argument("--interface", default="virtual")
    ap.add_argument("--channel", default="lightwell")
    ap.add_argument("--bitrate", type=int, default=1_000_000)
    ap.add_argument("--device-id", type=int, default=0)
    ap.add_argument("--supply-voltage-v", type=float, default=24.0)
    ap.add_argument("--duration-s", type=float, default=30.0, help="exit after this long anyway")
    ap.add_argument(
        "--idle-exit-s",
        type=float,
        default=None,
        help="exit once no enable frame arrived for this long (after the first one)",
    )
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run a simulated Talon until idle or ``--duration-s``; print 'ready', then a JSON summary."""
    args = _parse(argv)
    params = SimTalonParams(device_id=args.device_id, supply_voltage_v=args.supply_voltage_v)
    options: dict[str, Any] = {"sleep_after_open": 0} if args.interface == "slcan" else {}
    sim = SimTalonSrx.open(args.interface, args.channel, params, bitrate=args.bitrate, **options)
    max_duty = 0.0
    end_s = time.monotonic() + args.duration_s
    with sim:
        print("ready", flush=True)
        while time.monotonic() < end_s:
            max_duty = max(max_duty, sim.applied_duty)
            last = sim.last_enable_s
            idle = last is not None and time.monotonic() - last > (args.idle_exit_s or 0.0)
            if args.idle_exit_s is not None and idle:
                break
            time.sleep(0.005)
        summary = {
            "max_applied_duty": max_duty,
            "applied_duty": sim.applied_duty,
            "last_demand": sim.demand,
            "enable_frames": sim.enable_frames,
            "control_frames": sim.control_frames,
        }
    print(json.dumps(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
