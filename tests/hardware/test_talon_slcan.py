"""Across processes: the light and the simulated Talon talk slcan over a socat pseudo-terminal pair.

slcan is a real serial CAN adapter protocol; socat joins two ptys back to back, so each process
sees an slcan adapter and the other's frames arrive as if from the bus. No network, no kernel CAN.
Every process started here ends by itself; the fixtures end them by PID only if they did not.
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from lightwell.hardware.sim.talon import SimTalonSrx
from lightwell.hardware.talon.light import TalonSrxLight, TalonSrxParams
from tests import waiting

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}
if shutil.which("socat") is None and os.environ.get("CI"):
    raise RuntimeError("the slcan tests must run in CI: install socat (.ci/run)")
pytestmark = pytest.mark.skipif(shutil.which("socat") is None,
                                reason="socat is not installed (apt-get install socat)")


def wait_for(predicate: Callable[[], bool], timeout_s: float = 3.0) -> None:
    waiting.wait_for(predicate, timeout_s, poll_s=0.002)


def _lines(stream: object) -> queue.Queue[str]:
    """Pump a child's text stream into a queue, so reads can have a deadline."""
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        for line in stream:  # type: ignore[attr-defined]
            lines.put(line)

    threading.Thread(target=pump, daemon=True).start()
    return lines


def _end(proc: subprocess.Popen[str], timeout_s: float = 5.0) -> None:
    """Wait for a child we started to end; terminate it by PID if it does not."""
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.terminate()
        proc.wait(timeout=timeout_s)


@pytest.fixture
def ptys() -> Iterator[tuple[str, str]]:
    proc = subprocess.Popen(
        ["socat", "-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines, paths = _lines(proc.stderr), []
        while len(paths) < 2:
            match = re.search(r"PTY is (\S+)", lines.get(timeout=5.0))
            if match:
                paths.append(match.group(1))
        yield paths[0], paths[1]
    finally:
        proc.terminate()
        _end(proc)


def test_cross_process_control_over_slcan(ptys: tuple[str, str]) -> None:
    sim_pty, light_pty = ptys
    sim = subprocess.Popen(
        [sys.executable, "-m", "lightwell.hardware.sim.talon", "--interface", "slcan",
         "--channel", sim_pty, "--idle-exit-s", "0.3", "--duration-s", "20"],
        cwd=REPO, env=ENV, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        out = _lines(sim.stdout)
        assert out.get(timeout=10.0).strip() == "ready"
        params = TalonSrxParams(
            interface="slcan", channel=light_pty, bus_options={"sleep_after_open": 0}
        )
        with TalonSrxLight(params) as light:
            light.set_duty(0.36)
            wait_for(lambda: (light.status().current_a or 0) > 5)
            status = light.status()
            assert status.fault is None
            assert status.duty == pytest.approx(0.36, abs=1e-3)
            assert status.power_w == pytest.approx(126, abs=3)
        # closing sent demand 0 and a disable; the simulated Talon goes idle and exits by itself
        summary = json.loads(out.get(timeout=10.0))
        assert summary["max_applied_duty"] == pytest.approx(368 / 1023)
        assert summary["applied_duty"] == 0.0 and summary["last_demand"] == 0
        assert summary["enable_frames"] > 0 and summary["control_frames"] > 0
        _end(sim)
        assert sim.returncode == 0
    finally:
        if sim.poll() is None:
            sim.terminate()
            _end(sim)


LIGHT_PROCESS = textwrap.dedent(
    """
    import sys, time
    from lightwell.hardware.talon.light import TalonSrxLight, TalonSrxParams
    light = TalonSrxLight(TalonSrxParams(
        interface="slcan", channel=sys.argv[1], bus_options={"sleep_after_open": 0}))
    light.set_duty(0.5)
    print("ready", flush=True)
    time.sleep(20)  # killed long before; ends by itself otherwise
    """
)


def test_led_goes_dark_when_the_light_process_dies(ptys: tuple[str, str]) -> None:
    sim_pty, light_pty = ptys
    with SimTalonSrx.open("slcan", sim_pty, sleep_after_open=0) as sim:
        proc = subprocess.Popen(
            [sys.executable, "-c", LIGHT_PROCESS, light_pty],
            cwd=REPO, env=ENV, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            assert _lines(proc.stdout).get(timeout=10.0).strip() == "ready"
            wait_for(lambda: sim.applied_duty > 0.49)
            os.kill(proc.pid, signal.SIGKILL)  # a crash: no safe_off, no disable frame
            proc.wait(timeout=5.0)
            wait_for(lambda: sim.applied_duty == 0.0, timeout_s=1.0)
            assert not sim.enabled and sim.demand == 512  # off by the enable timeout alone
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=5.0)
