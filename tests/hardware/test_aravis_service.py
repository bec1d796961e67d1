"""The running service keeps going when its GigE Vision camera vanishes, and takes it back.

tests/hardware/aravis_service_scenario.py runs ``lightwell serve`` with one camera on Aravis'
fake camera inside a private network namespace, kills the fake and starts it again.
"""

from __future__ import annotations

from pathlib import Path

from tests.hardware.aravis_namespace import run_scenario

SCENARIO = Path(__file__).with_name("aravis_service_scenario.py")


def test_service_reports_a_vanished_camera_and_reconnects_without_restarting():
    out = run_scenario(SCENARIO, timeout_s=180, what="Aravis service test", stderr_chars=4000)
    assert out["ready"]
    assert out["offline"] and out["offline_after_s"] < 5.0  # reported, not hung
    assert out["ready_during"]["cam-a"]["online"] is False
    assert out["online_again"] and out["online_after_s"] < 10.0  # reconnected when back
    assert out["restarts"] == 0  # a vanished camera is no dead worker
    assert out["events"].count("camera-offline") == 1 and "camera-online" in out["events"]
    before, during, after, final = out["cycles"]
    assert before < during < after < final  # the loop kept cycling throughout
