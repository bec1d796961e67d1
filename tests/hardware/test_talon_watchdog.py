"""The talon-srx status watchdog: a silence is one the reader watched, not one it slept through.

A process kept from running (CPU starved, or one thread holding the GIL) stalls the light's
status reader and a simulated Talon's sender alike; that must not read as a silent Talon. A
Talon that really stops sending is still a fault within 0.3 s.

Each scenario runs in a process of its own at the worker's priority (as the light runs in the
service: backend/worker/priority.py), so that the figures are the driver's and not those of a
test process starved by whatever else the machine is doing; the assertions are made here.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import can

from lightwell.hardware.sim.talon import SimTalonSrx
from lightwell.hardware.talon.light import TalonSrxLight, TalonSrxParams
from tests import waiting


def _child(name: str, results: Any) -> None:
    from lightwell.backend.worker.priority import raise_priority

    raise_priority()
    try:
        results.put(globals()[name]())
    except BaseException as exc:  # handed to the test to raise
        results.put(exc)


def as_worker(scenario: Callable[[], Any]) -> Any:
    """Run ``scenario`` (a function of this module) in a spawned process at the worker's
    priority; its return value, or its exception raised here."""
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    proc = ctx.Process(target=_child, args=(scenario.__name__, results))
    proc.start()
    try:
        result = results.get(timeout=120)
    finally:
        proc.join(10)
        if proc.is_alive():
            proc.kill()
    if isinstance(result, BaseException):
        raise result
    return result


@contextmanager
def _rig(**params: Any) -> Iterator[tuple[TalonSrxLight, SimTalonSrx]]:
    channel = f"talon-watchdog-{uuid.uuid4().hex}"
    with (SimTalonSrx.open("virtual", channel) as sim,
          TalonSrxLight(TalonSrxParams(channel=channel, **params)) as light):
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


# --- scenarios (run in the child) ------------------------------------------------------------
def stall_of_the_process() -> dict[str, Any]:
    with _rig() as (light, sim):
        sends = sim.status_sent
        _hold_the_gil(0.5)  # twice the 0.25 s timeout
        sent_meanwhile = sim.status_sent - sends
        fault = light.status().fault  # first thing after the stall, before anyone else ran
        return {"sent_meanwhile": sent_meanwhile, "fault": fault,
                "pauses": light.status_reader_pauses}


def silence() -> dict[str, Any]:
    with _rig() as (light, sim):
        before = light.status().fault
        sim.silence(True)
        silenced_s = time.monotonic()  # the light's clock
        fault = None
        while fault is None and time.monotonic() - silenced_s < 2.0:
            fault = light.status().fault
            time.sleep(0.002)
        reported_s = time.monotonic() - silenced_s
        sim.silence(False)
        waiting.wait_for(lambda: light.status().fault is None, 2.0, poll_s=0.002)
        return {"before": before, "fault": fault, "reported_s": reported_s,
                "period_s": sim.params.status_period_s}


def silence_during_a_stall() -> dict[str, Any]:
    with _rig() as (light, sim):
        sim.silence(True)
        _hold_the_gil(0.4)
        right_after = light.status().fault  # not watched yet: the reader was stalled
        later = waiting.wait_for(lambda: light.status().fault, 1.0, poll_s=0.002)
        return {"right_after": right_after, "later": later}


def bus_gone() -> str:
    channel = f"talon-watchdog-{uuid.uuid4().hex}"
    bus = can.Bus(interface="virtual", channel=channel)
    with (SimTalonSrx.open("virtual", channel),
          TalonSrxLight(TalonSrxParams(channel=channel, reader_timeout_s=0.3), bus=bus) as light):
        waiting.wait_for(lambda: light.status().current_a is not None, 2.0, poll_s=0.002)
        light.safe_off()  # stop the periodic frames before the bus goes
        bus.shutdown()  # every read now raises
        return waiting.wait_for(lambda: light.status().fault, 2.0, poll_s=0.002)


# --- tests -----------------------------------------------------------------------------------
def test_a_stall_of_the_process_is_not_a_silent_talon() -> None:
    r = as_worker(stall_of_the_process)
    assert r["sent_meanwhile"] == 0  # the simulated Talon was kept from sending too
    assert r["fault"] is None, r["fault"]
    assert r["pauses"] >= 1  # the reader saw its own pause


def test_a_silent_talon_is_a_fault_within_0_3_s() -> None:
    r = as_worker(silence)
    assert r["before"] is None
    assert r["fault"] is not None and "no status" in r["fault"]
    # no earlier than the timeout less one status period; within 0.3 s
    assert 0.25 - r["period_s"] <= r["reported_s"] <= 0.3, r["reported_s"]


def test_a_silence_that_begins_during_a_stall_is_still_reported() -> None:
    r = as_worker(silence_during_a_stall)
    assert r["right_after"] is None
    assert "no status" in r["later"]


def test_a_reader_that_cannot_read_the_bus_is_a_fault() -> None:
    fault = as_worker(bus_gone)
    assert "has not read the bus" in fault and "last error" in fault, fault
