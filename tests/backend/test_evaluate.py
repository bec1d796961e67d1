"""Closed-loop evaluation on every built-in scenario, in virtual time at reduced resolution."""

import json
import math

import pytest
from typer.testing import CliRunner

from backend.cli import app
from backend.evaluate.feasible import least_feasible_duty
from backend.evaluate.metrics import summarize
from backend.evaluate.run import run_scenario
from hardware.sim.scenarios import SCENARIOS

RES = (200, 138)
KEYS = {"settle_ms", "overshoot_pct", "steady_error_levels", "spread_levels", "oscillations",
        "mean_duty", "energy_wh", "saturated_pct", "gradient_metric", "orb_detected",
        "orb_tracked", "output_hz"}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_runs_and_reports_all_metrics(name):
    trace = run_scenario(name, "pid-consensus", cameras=4, resolution=RES)
    m = summarize(trace)
    assert set(m) >= KEYS
    assert m["output_hz"] == pytest.approx(30.0, abs=0.5)
    assert len(trace.t_s) == round(SCENARIOS[name].seconds * 30)


def test_well_lit_light_stays_off():
    m = summarize(run_scenario("well-lit", "pid-consensus", resolution=RES))
    assert m["mean_duty"] == 0.0 and m["energy_wh"] == 0.0
    assert m["steady_error_levels"] < 2 and m["spread_levels"] < 2


def test_dark_conduit_least_light_and_consensus():
    least = least_feasible_duty("dark-conduit", resolution=RES)
    trace = run_scenario("dark-conduit", "pid-consensus", resolution=RES)
    m = summarize(trace)
    assert 0.2 < least < 0.8
    assert m["mean_duty"] <= least + 0.02
    tail = trace.duty[-150:]
    assert abs(sum(tail) / len(tail) - least) <= 0.03  # settles at the least feasible light
    assert m["spread_levels"] <= 2.0 and m["steady_error_levels"] <= 2.0
    assert m["energy_wh"] > 0


def test_light_switch_settles_for_both_papers_methods():
    pid = summarize(run_scenario("light-switch", "pid-consensus", cameras=1, resolution=RES))
    brk = summarize(run_scenario("light-switch", "bracketing", cameras=1, resolution=RES))
    assert math.isfinite(pid["settle_ms"]) and pid["settle_ms"] <= 1000
    assert brk["settle_ms"] <= 300
    assert brk["output_hz"] < 20  # only standard frames are published


def test_cli_json_single_run(tmp_path):
    result = CliRunner().invoke(app, [
        "evaluate", "--scenario", "well-lit", "--mode", "bracketing", "--cameras", "2",
        "--seconds", "2", "--resolution", "200x138", "--json", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert set(payload) >= KEYS and payload["mode"] == "bracketing"
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert "well-lit_bracketing_curves.png" in pngs and "well-lit_bracketing_gp.png" in pngs


def test_cli_compare_covers_every_mode_and_scenario():
    result = CliRunner().invoke(app, ["evaluate", "--compare", "--seconds", "1", "--cameras",
                                      "1", "--resolution", "64x44", "--json"])
    assert result.exit_code == 0, result.output
    runs = json.loads(result.stdout)["runs"]
    modes = {r["mode"] for r in runs}
    assert {"pid-consensus", "bracketing", "builtin-mean", "shim", "kim"} <= modes
    assert {r["scenario"] for r in runs} == set(SCENARIOS)  # the radiance map ships with it


def test_cli_rejects_bad_arguments():
    runner = CliRunner()
    for args in (["--scenario", "moon"], ["--scenario", "well-lit", "--mode", "nope"],
                 ["--scenario", "well-lit", "--resolution", "12x3"], []):
        result = runner.invoke(app, ["evaluate", *args])
        assert result.exit_code == 2, (args, result.output)


def test_controller_errors_are_counted():
    from controllers import registry
    from controllers.base import Controller

    class Broken(Controller):
        name = "test-broken"

        def step(self, observations, now_s):
            raise RuntimeError("broken on purpose")

    registry.register(Broken)
    try:
        trace = run_scenario("well-lit", "test-broken", cameras=1, seconds=0.5, resolution=(64, 44))
    finally:
        registry.unregister("test-broken")
    assert summarize(trace)["controller_errors"] == len(trace.t_s) == 15


def test_compare_leaves_out_a_scenario_whose_data_is_missing(tmp_path, monkeypatch):
    monkeypatch.setenv("LIGHTWELL_SCENES_DIR", str(tmp_path))  # no radiance maps here
    result = CliRunner().invoke(app, ["evaluate", "--compare", "--mode", "pid-consensus",
                                      "--seconds", "0.5", "--cameras", "1", "--resolution",
                                      "64x44", "--json"])
    assert result.exit_code == 0, result.output
    assert "hdr-panorama: left out" in result.stderr and str(tmp_path) in result.stderr
    runs = json.loads(result.stdout)["runs"]
    assert {r["scenario"] for r in runs} == set(SCENARIOS) - {"hdr-panorama"}
    # named explicitly, it is not left out: the missing file is the error
    result = CliRunner().invoke(app, ["evaluate", "--scenario", "hdr-panorama", "--seconds",
                                      "0.5", "--cameras", "1", "--resolution", "64x44"],
                                env={"COLUMNS": "400"})  # typer's error box: one line
    assert result.exit_code == 2 and "StageEnvLatLong.hdr is not here" in result.output
