"""The talon-srx status watchdog: a silence is one the reader watched, not one it slept through.

A process kept from running (CPU starved, or one thread holding the GIL) stalls the light's
status reader and a simulated Talon's sender alike; that must not read as a silent Talon. A
Talon that really stops sending is still a fault within 0.3 s.
"""

from __future__ import annotations

import sys
import time
import uuid
from collections.abc import Iterator

import pytest

from hardware.sim.talon import SimTalonSrx
from hardware.talon.light import TalonSrxLight, TalonSrxParams
from tests import waiting


@pytest.fixture
def rig() -> Iterator[tuple[TalonSrxLight, SimTalonSrx]]:
    channel = f"talon-watchdog-{uuid.uuid4().hex}"
    with (SimTalonSrx.open("virtual", channel) as sim,
          TalonSrxLight(TalonSrxParams(channel=channel)) as light):
        light.set_duty(0.4)
        waiting.wait_for(lambda: light.status().current_a, 2.0, poll_s=0.002)
        yield light, sim


def _hold_the_gil(seconds: float) -> None:
    """Keep every other thread of this process from running for ``seconds``: a stall of the
    whole process as a starved CPU or a long computation holding the GIL makes it."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(seconds + 1.0)  # no forced hand-over of the GIL meanwhile
    try:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass
    finally:
        sys.setswitchinterval(interval)


def test_a_stall_of_the_process_is_not_a_silent_talon(rig) -> None:
    light, sim = rig
    sends = sim.status_sent
    _hold_the_gil(0.5)  # twice the 0.25 s timeout
    assert sim.status_sent == sends  # the simulated Talon was kept from sending too
    status = light.status()  # first thing after the stall, before anyone else ran
    assert status.fault is None, status.fault
    assert light.status_reader_pauses >= 1  # the reader saw its own pause


def test_a_silent_talon_is_a_fault_within_0_3_s(rig) -> None:
    light, sim = rig
    assert light.status().fault is None
    sim.silence(True)
    silenced_s = time.monotonic()  # the light's clock
    fault = None
    while fault is None and time.monotonic() - silenced_s < 2.0:
        fault = light.status().fault
        time.sleep(0.002)
    reported_s = time.monotonic() - silenced_s
    assert fault is not None and "no status" in fault
    # no earlier than the timeout less one status period; within 0.3 s
    assert 0.25 - sim.params.status_period_s <= reported_s <= 0.3, reported_s
    sim.silence(False)
    waiting.wait_for(lambda: light.status().fault is None, 2.0, poll_s=0.002)


def test_a_silence_that_begins_during_a_stall_is_still_reported(rig) -> None:
    light, sim = rig
    sim.silence(True)
    _hold_the_gil(0.4)
    assert light.status().fault is None  # not watched yet: the reader was stalled
    waiting.wait_for(lambda: "no status" in (light.status().fault or ""), 1.0, poll_s=0.002)
