"""The simulated Talon SRX on python-can's virtual bus, with a fake clock where timing matters."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterator

import can
import pytest

from lightwell.hardware.sim.talon import SimTalonParams, SimTalonSrx
from lightwell.hardware.talon import frames
from tests import waiting


class FakeClock:
    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def wait_for(predicate: Callable[[], bool], timeout_s: float = 2.0) -> None:
    """Poll a condition on real events (every 2 ms) until it holds; fail after the deadline."""
    waiting.wait_for(predicate, timeout_s, poll_s=0.002)


@pytest.fixture
def channel() -> str:
    return f"talon-sim-{uuid.uuid4().hex}"


@pytest.fixture
def host(channel: str) -> Iterator[can.BusABC]:
    bus = can.Bus(interface="virtual", channel=channel)
    yield bus
    bus.shutdown()


def test_disables_100_ms_after_the_last_enable_frame(host: can.BusABC, channel: str) -> None:
    clock = FakeClock(10.0)
    with SimTalonSrx.open("virtual", channel, clock=clock) as sim:
        host.send(frames.control_message(0, 512))
        host.send(frames.enable_message(True))
        wait_for(lambda: sim.enable_frames == 1 and sim.demand == 512)
        assert sim.last_enable_s == 10.0
        clock.t = 10.1  # exactly the timeout: still driving
        assert sim.applied_duty == pytest.approx(512 / 1023)
        clock.t = 10.1001
        assert sim.applied_duty == 0.0 and not sim.enabled
        status_1 = frames.decode(sim.step()[0])
        assert status_1 is not None and status_1.signals["AppliedThrottle"] == 0


def test_explicit_disable_is_immediate(host: can.BusABC, channel: str) -> None:
    clock = FakeClock()
    with SimTalonSrx.open("virtual", channel, clock=clock) as sim:
        host.send(frames.control_message(0, 1023))
        host.send(frames.enable_message(True))
        wait_for(lambda: sim.applied_duty == 1.0)
        host.send(frames.enable_message(False))
        wait_for(lambda: sim.enable_frames == 2)
        assert sim.applied_duty == 0.0


def test_other_device_ids_are_ignored(host: can.BusABC, channel: str) -> None:
    with SimTalonSrx.open("virtual", channel, SimTalonParams(device_id=4)) as sim:
        host.send(frames.control_message(3, 700))
        host.send(frames.control_message(4, 100))
        wait_for(lambda: sim.control_frames == 1)
        assert sim.demand == 100


def test_status_model_current_voltage_and_heating(host: can.BusABC, channel: str) -> None:
    clock = FakeClock()
    sim = SimTalonSrx(host, clock=clock)  # not started: feed frames and step by hand
    sim.on_message_received(frames.enable_message(True))
    sim.on_message_received(frames.control_message(0, 1023))
    current_a, bus_voltage_v, power_w = sim.electrical()
    assert current_a == pytest.approx(350 / 24)
    assert bus_voltage_v == pytest.approx(24 - 0.02 * 350 / 24)
    assert power_w == pytest.approx(bus_voltage_v * current_a)
    temperatures = []
    for _ in range(5):
        sim.step()
        temperatures.append(sim.temperature_c)
        clock.t += 5.0
        sim.on_message_received(frames.enable_message(True))  # a host keeps enabling
    assert temperatures == sorted(temperatures) and temperatures[-1] > temperatures[0]
    assert temperatures[-1] < 25 + 0.05 * power_w
    s1, s2, s4 = (frames.decode(m) for m in sim.step())
    assert s1 is not None and s1.signals["AppliedThrottle"] == 1023
    assert s2 is not None and s2.signals["OutputCurrent"] == pytest.approx(current_a, abs=0.125)
    assert s4 is not None and s4.signals["BusVoltage"] == frames.BUS_VOLTAGE_MAX_V  # saturated


def test_fault_hooks(host: can.BusABC) -> None:
    sim = SimTalonSrx(host, clock=FakeClock())
    sim.inject_fault("under_voltage")
    sim.inject_fault("overtemp")
    s1, _, s4 = (frames.decode(m) for m in sim.step())
    assert s1 is not None and frames.faults_of(s1.signals) == ["under_voltage"]
    assert s4 is not None and s4.signals["Temperature"] == frames.TEMPERATURE_MAX_C
    sim.silence(True)
    assert sim.step() == []
    with pytest.raises(ValueError, match="on_fire"):
        sim.inject_fault("on_fire")


def test_reversed_led_lights_only_with_inverted_output(host: can.BusABC) -> None:
    sim = SimTalonSrx(host, SimTalonParams(led_reversed=True), clock=FakeClock())
    sim.on_message_received(frames.enable_message(True))
    sim.on_message_received(frames.control_message(0, 512))
    assert sim.applied_duty == 0.0
    sim.on_message_received(frames.control_message(0, 512, inverted=True))
    assert sim.applied_duty == pytest.approx(512 / 1023)
