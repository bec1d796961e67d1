"""The ``talon-srx`` light backend: an LED bar on a CTRE Talon SRX (non-FRC firmware) over CAN.

Seed 000, Sec. V-A: the LED bar is driven 0..24 V by the Talon's 15 kHz PWM, set as a duty in
[0, 1]. This backend keeps two python-can periodic tasks running — the global enable frame and the
Control_3 PercentOutput demand (layouts in :mod:`lightwell.hardware.talon.frames`) — and a reader
thread
that decodes the Talon's status frames, so ``set_duty`` and ``status`` do not wait on the bus
(``status`` waits for the reader once, at most ``status_timeout_s``, when a silence has yet to
be confirmed).

Fail-safe by construction: the Talon neutralises its output 100 ms after the last enable frame, and
the enable frames come from this process's threads, so if the process stops or crashes the LED goes
dark by itself. A status watchdog reports a fault when no status frame arrived for
``status_timeout_s`` — a silence the reader has seen, not one it slept through: on a busy machine
the reader (or the whole process) may not run for a few hundred milliseconds while the Talon's
frames queue up, and that is not a silent Talon. A reader that does not run for
``reader_timeout_s`` is a fault of its own.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from lightwell.hardware.base import Light, LightError, LightStatus, check_duty
from lightwell.hardware.talon import frames
from lightwell.hardware.talon.frames import can

log = logging.getLogger(__name__)

Clock = Callable[[], float]
Latest = dict[str, tuple[float, dict[str, Any]]]


class TalonSrxParams(BaseModel):
    """Rig-file parameters of the ``talon-srx`` light backend."""

    model_config = ConfigDict(extra="forbid")

    interface: str = Field("virtual", description="python-can interface: virtual, slcan, socketcan")
    channel: str = Field("lightwell", description="e.g. can0 (socketcan) or /dev/ttyACM0 (slcan)")
    bitrate: int = Field(1_000_000, gt=0, description="CAN bitrate; Talon SRX uses 1 Mbit/s")
    device_id: int = Field(0, ge=0, le=frames.MAX_DEVICE_ID)
    enable_period_s: float = Field(
        0.05, gt=0, lt=0.1, description="enable frame period; under the Talon's 100 ms timeout"
    )
    demand_period_s: float = Field(0.02, gt=0, le=0.1)
    status_timeout_s: float = Field(0.25, gt=0, description="no status for longer is a fault")
    status_poll_s: float = Field(
        0.01, gt=0, le=0.05, description="the status reader looks at an idle bus this often"
    )
    reader_timeout_s: float = Field(
        1.0, gt=0, description="a status reader that has not run for longer is a fault"
    )
    max_duty: float = Field(1.0, ge=0, le=1, description="duty commands are clipped to this")
    invert: bool = Field(False, description="set the Talon's Inverted bit (LED wired reversed)")
    supply_voltage_v: float = Field(
        24.0, gt=0, description="nominal LED supply, used when the bus voltage reading saturates"
    )
    full_power_w: float = Field(
        350.0, gt=0, description="electrical power at duty 1; power estimate without a current"
    )
    max_temperature_c: float = Field(
        60.0, description="a reported temperature at or above this is a fault"
    )
    bus_options: dict[str, str | int | float | bool] = Field(
        default_factory=dict, description="extra keyword arguments for can.Bus"
    )


@dataclass
class _Seen:
    """What the status reader has seen, on the light's clock: the latest status of each kind
    with the time it was read; ``quiet_s``, the last time the reader found nothing queued (every
    frame that arrived before it has been taken); ``watch_s``, since when it has been reading
    without a pause; ``polled_s``, its last look at the bus."""

    latest: Latest
    quiet_s: float
    watch_s: float
    polled_s: float
    quiet_polls: int = 0  # how many times the reader found the bus empty

    def last_status_s(self) -> float:
        return max((t for t, _ in self.latest.values()), default=self.watch_s)

    def silence_s(self) -> float:
        """How long the reader has watched the bus without a status frame."""
        return self.quiet_s - max(self.last_status_s(), self.watch_s)


class _StatusReader:
    """Reads one Talon's status frames off the bus on a thread of its own.

    A silence counts only as far as the reader has watched it: from the later of the last
    status frame and the end of the reader's last pause, to the last time it found the bus
    empty. A reader that did not run for a while (its process starved of CPU or descheduled,
    its thread kept from the GIL) saw nothing meanwhile: a real Talon's frames are then still
    queued, and a Talon simulated in the same process was kept from sending just as the reader
    was kept from reading — neither is a silent Talon, and both used to be reported as light
    faults on a busy machine. A pause is a gap of more than ``max_gap_s`` between two of the
    reader's looks at the bus, measured in real time whatever the light's clock.
    """

    def __init__(self, bus: can.BusABC, device_id: int, clock: Clock, poll_s: float,
                 max_gap_s: float) -> None:
        self._bus = bus
        self._device_id = device_id
        self._clock = clock
        self._poll_s = poll_s
        self._max_gap_s = max_gap_s
        self._cond = threading.Condition()
        now = clock()
        self._seen = _Seen({}, now, now, now)
        self.pauses = 0  # gaps of more than max_gap_s in the reading
        self.last_error: str | None = None  # the last error reading the bus raised
        self._stop = threading.Event()
        self._errors: set[str] = set()
        self._thread = threading.Thread(target=self._run, name="talon-status", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        wait_s = self._poll_s
        looked = time.monotonic()
        while not self._stop.is_set():
            try:
                msg = self._bus.recv(wait_s)
                decoded = frames.decode(msg) if msg is not None else None
            except Exception as exc:  # python-can raises several types; log each kind once
                self.last_error = f"{type(exc).__name__}: {exc}"
                if str(exc) not in self._errors:
                    self._errors.add(str(exc))
                    log.warning("CAN receive error on the Talon SRX bus: %s", exc)
                self._stop.wait(self._poll_s)
                continue
            real_s, now = time.monotonic(), self._clock()
            paused = real_s - looked > wait_s + self._max_gap_s
            looked = real_s
            with self._cond:
                seen = self._seen
                seen.polled_s = now
                if paused:  # the reader did not run: the silence is watched afresh from now
                    seen.watch_s = now
                    self.pauses += 1
                if msg is None:
                    seen.quiet_s = now  # nothing queued: everything before now is read
                    seen.quiet_polls += 1
                    wait_s = self._poll_s
                else:
                    wait_s = 0.0  # take what is queued before waiting again
                    if (decoded is not None and decoded.device_id == self._device_id
                            and decoded.name.startswith("Status_")):
                        seen.latest[decoded.name] = (now, decoded.signals)
                self._cond.notify_all()

    def snapshot(self) -> _Seen:
        with self._cond:
            seen = self._seen
            return _Seen(dict(seen.latest), seen.quiet_s, seen.watch_s, seen.polled_s,
                         seen.quiet_polls)

    def wait_until_read(self, since: _Seen, timeout_s: float) -> _Seen:
        """A snapshot taken once the reader has emptied the bus's queue after ``since`` (or
        after ``timeout_s`` of real time if it does not get to run meanwhile)."""
        with self._cond:
            self._cond.wait_for(lambda: self._seen.quiet_polls > since.quiet_polls, timeout_s)
        return self.snapshot()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)


class TalonSrxLight(Light):
    """An LED bar dimmed by PWM duty through a Talon SRX on a CAN bus.

    ``bus``: an already open python-can bus to use (not shut down by :meth:`close`); by default one
    is opened from ``params``. ``clock``: the time source of the status watchdog (seconds).
    """

    def __init__(
        self,
        params: TalonSrxParams | None = None,
        *,
        bus: can.BusABC | None = None,
        clock: Clock = time.monotonic,
    ) -> None:
        self.params = params if params is not None else TalonSrxParams()
        self._clock = clock
        self._owns_bus = bus is None
        self._bus = bus if bus is not None else self._open_bus()
        self._lock = threading.Lock()
        self._duty = 0.0
        self._closed = False
        self._tasks: tuple[Any, Any] | None = None
        p = self.params
        self._reader = _StatusReader(
            self._bus, p.device_id, clock, p.status_poll_s, max_gap_s=4 * p.status_poll_s
        )
        self._start_driving()

    def _open_bus(self) -> can.BusABC:
        p = self.params
        try:
            return can.Bus(
                interface=p.interface, channel=p.channel, bitrate=p.bitrate,
                **p.bus_options,  # type: ignore[arg-type]  # python-can's Bus(**kwargs)
            )
        except Exception as exc:  # python-can raises several types (CanError, OSError, ValueError)
            raise LightError(
                f"cannot open CAN bus interface={p.interface!r} channel={p.channel!r}: {exc}"
            ) from exc

    def _control(self, duty: float) -> can.Message:
        return frames.control_message(
            self.params.device_id, frames.duty_to_demand(duty), inverted=self.params.invert
        )

    def _start_driving(self) -> None:
        enable = self._bus.send_periodic(frames.enable_message(True), self.params.enable_period_s)
        demand = self._bus.send_periodic(self._control(self._duty), self.params.demand_period_s)
        self._tasks = (enable, demand)

    def set_duty(self, duty: float) -> None:
        value = min(check_duty(duty), self.params.max_duty)
        with self._lock:
            if self._closed:
                raise LightError("the talon-srx light is closed; open a new one")
            self._duty = value
            if self._tasks is None:
                self._start_driving()
            else:
                self._tasks[1].modify_data(self._control(value))

    @property
    def commanded_duty(self) -> float:
        """The duty last commanded (after ``max_duty`` clipping); 0 after ``safe_off``."""
        return self._duty

    @property
    def status_reader_pauses(self) -> int:
        """How many times the status reader was kept from running for longer than it polls."""
        return self._reader.pauses

    def status(self) -> LightStatus:
        """The Talon's latest status; a fault when it has been silent for longer than
        ``status_timeout_s`` as far as the reader has verified (see :class:`_StatusReader`),
        or when the reader itself has not run for ``reader_timeout_s``."""
        p = self.params
        seen = self._reader.snapshot()
        now = self._clock()
        if (now - seen.last_status_s() > p.status_timeout_s
                and seen.silence_s() <= p.status_timeout_s
                and now - seen.polled_s <= p.reader_timeout_s):
            # late on this thread's clock but not (yet) a silence the reader watched: let it
            # take what is queued and look again (at once, unless it was kept from running:
            # then this wait, which frees the GIL, is what lets it run)
            seen = self._reader.wait_until_read(seen, p.status_timeout_s)
            now = self._clock()
        silence_s = seen.silence_s()
        if silence_s > p.status_timeout_s:
            return LightStatus(
                duty=self._duty,
                fault=(
                    f"no status from Talon SRX {p.device_id} on {p.interface}:{p.channel} for "
                    f"{silence_s:.2f} s (timeout {p.status_timeout_s} s)"
                ),
            )
        if now - seen.polled_s > p.reader_timeout_s:
            return LightStatus(
                duty=self._duty,
                fault=(
                    f"the status reader of Talon SRX {p.device_id} has not read the bus for "
                    f"{now - seen.polled_s:.2f} s (timeout {p.reader_timeout_s} s)"
                    + (f"; last error {self._reader.last_error}" if self._reader.last_error
                       else "")
                ),
            )
        return self._status_from(seen)

    def _fresh(self, seen: _Seen, name: str) -> Any:
        """The latest status of this kind, unless the reader has since watched the bus for
        longer than the timeout without another."""
        entry = seen.latest.get(name)
        timeout_s = self.params.status_timeout_s
        if entry is None or seen.quiet_s - max(entry[0], seen.watch_s) > timeout_s:
            return None
        return entry[1]

    def _status_from(self, seen: _Seen) -> LightStatus:
        p = self.params
        s1 = self._fresh(seen, "Status_1")
        s2 = self._fresh(seen, "Status_2")
        s4 = self._fresh(seen, "Status_4")
        faults: list[str] = []
        duty = self._duty
        if s1 is not None:
            sign = -1 if p.invert else 1
            duty = max(0.0, frames.demand_to_duty(sign * int(s1["AppliedThrottle"])))
            faults += frames.faults_of(s1)
        current_a = float(s2["OutputCurrent"]) if s2 is not None else None
        bus_voltage_v = temperature_c = None
        if s4 is not None:
            temperature_c = float(s4["Temperature"])
            if float(s4["BusVoltage"]) < frames.BUS_VOLTAGE_MAX_V:
                bus_voltage_v = float(s4["BusVoltage"])
            if temperature_c >= p.max_temperature_c:
                faults.append(f"overtemp {temperature_c:.0f} °C >= {p.max_temperature_c:.0f} °C")
        if current_a is not None:
            volts = bus_voltage_v if bus_voltage_v is not None else p.supply_voltage_v
            power_w = volts * current_a
        else:
            power_w = duty * p.full_power_w
        fault = f"Talon SRX {p.device_id} reports: {', '.join(faults)}" if faults else None
        return LightStatus(
            duty=duty,
            current_a=current_a,
            bus_voltage_v=bus_voltage_v,
            temperature_c=temperature_c,
            power_w=power_w,
            fault=fault,
        )

    def safe_off(self) -> None:
        """Demand 0, send one explicit disable, and stop the periodic frames. Safe to call twice."""
        with self._lock:
            self._duty = 0.0
            tasks, self._tasks = self._tasks, None
            if tasks is None:
                return
            for task in tasks:
                task.stop()
            for task in tasks:  # thread-based tasks: let a send in flight finish first
                thread = getattr(task, "thread", None)
                if thread is not None and thread is not threading.current_thread():
                    thread.join(timeout=1.0)
            try:
                self._bus.send(self._control(0.0))
                self._bus.send(frames.enable_message(False))
            except can.CanError as exc:  # the Talon still times out on its own
                log.warning("could not send the Talon SRX off frames: %s", exc)

    def close(self) -> None:
        self.safe_off()
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._reader.stop()
        if self._owns_bus:
            self._bus.shutdown()
