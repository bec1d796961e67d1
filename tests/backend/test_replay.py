"""``lightwell replay``: a controller driven open loop over a run recorded by a running service
(a real worker process on the simulated rig, a real SQLite file), compared with what the run
commanded; and the bad inputs."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlmodel import Session, select
from typer.testing import CliRunner

from lightwell.backend.api.app import create_app
from lightwell.backend.cli import app
from lightwell.backend.recording import frames_dir
from lightwell.backend.replay import (
    RecordedFrame,
    group_cycles,
    load_recorded_run,
    replay_run,
)
from lightwell.backend.storage.errors import NotFoundError
from lightwell.backend.storage.models import FrameRow
from lightwell.controllers.field_error import FieldError
from tests.backend.service_fixture import small_rig, start_service, wait_for

LOCAL = "http://127.0.0.1"
RUN_S = 8.0
#: well-lit: the exposure settles inside the limits (~3700-4000 µs at 0 dB), so agreement is
#: not two values pinned at a limit. Measured: the run's own pid-consensus replayed gives a
#: median |difference| of 0.006-0.010 stop per camera (worst 0.04), all steps within 1/3
#: stop; the bound leaves a 10x margin
OWN_MEDIAN_STOPS = 0.1
#: manual at a fixed 1000 µs / 0 dB against that: about 1.9-2 stops
MANUAL_PARAMS = {"exposure_us": 1000.0}
MANUAL_MEDIAN_STOPS = 1.0


def _count(engine, run_id: int) -> int:
    with Session(engine) as session:
        return len(session.exec(select(FrameRow).where(FrameRow.run_id == run_id)).all())


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Iterator[tuple[object, int, int]]:
    """(service, id of an 8 s run recorded at 2 Hz in well-lit, id of a run without frames)."""
    data = tmp_path_factory.mktemp("replay")
    service = start_service(data, small_rig(scenario="well-lit"))
    with TestClient(create_app(service), base_url=LOCAL) as client:
        run = client.post("/api/v1/runs", json={"name": "recorded"}).json()
        time.sleep(RUN_S)
        client.post("/api/v1/runs/current/stop")
        counts: list[int] = []

        def settled() -> bool:
            service.writer.flush()
            counts.append(_count(service.engine, run["id"]))
            return len(counts) >= 3 and counts[-1] == counts[-2] == counts[-3] > 0

        wait_for(settled, what="the frame rows to settle", poll_s=0.3)
        client.put("/api/v1/recording", json={"enabled": False, "rate_hz": 2.0})
        empty = client.post("/api/v1/runs", json={"name": "no frames"}).json()
        time.sleep(0.3)
        client.post("/api/v1/runs/current/stop")
        service.writer.flush()
        yield service, run["id"], empty["id"]


@pytest.fixture
def data_env(recorded, monkeypatch) -> Path:
    service, _, _ = recorded
    data_dir = service.settings.data_dir
    monkeypatch.setenv("LIGHTWELL_DATA_DIR", str(data_dir))
    return Path(data_dir)


def test_own_mode_replay_agrees_and_manual_does_not(recorded):
    service, run_id, _ = recorded
    rec = load_recorded_run(service.engine, service.settings.data_dir, run_id)
    assert rec.mode == "pid-consensus" and {f.camera_id for f in rec.frames} == {"cam0", "cam1"}
    own = replay_run(rec)
    summary = {c.camera_id: c for c in own.summary()}
    assert set(summary) == {"cam0", "cam1"} and own.missing_images == 0
    # one observation per camera per cycle: as many cycles as frames of a camera (about 2 Hz)
    assert own.cycles <= len(rec.frames) // 2 + 2
    for c in summary.values():
        assert c.steps >= RUN_S * 1.0, c
        assert c.median_diff_stops is not None and c.median_diff_stops < OWN_MEDIAN_STOPS, c
        assert c.within_third_stop is not None and c.within_third_stop >= 0.8, c
        assert c.median_duty_diff is not None and c.median_duty_diff < 0.2, c
    manual = {c.camera_id: c for c in replay_run(rec, "manual", MANUAL_PARAMS).summary()}
    for cam, c in manual.items():
        assert c.median_diff_stops is not None
        assert c.median_diff_stops > MANUAL_MEDIAN_STOPS, c
        assert c.median_diff_stops > 3 * (summary[cam].median_diff_stops or 0.0), c
    print({cam: (c.median_diff_stops, c.worst_diff_stops, c.within_third_stop)
           for cam, c in summary.items()},
          {cam: c.median_diff_stops for cam, c in manual.items()})


def test_bad_input_is_refused(recorded):
    service, run_id, empty_id = recorded
    with pytest.raises(NotFoundError):
        load_recorded_run(service.engine, service.settings.data_dir, 9999)
    with pytest.raises(FieldError, match="PUT /api/v1/recording"):
        load_recorded_run(service.engine, service.settings.data_dir, empty_id)
    rec = load_recorded_run(service.engine, service.settings.data_dir, run_id)
    with pytest.raises(FieldError, match=r"^mode: unknown controller 'nope'"):
        replay_run(rec, "nope")
    with pytest.raises(FieldError, match=r"^params\.exposure_us"):
        replay_run(rec, "manual", {"exposure_us": -1})


def test_missing_images_are_skipped_and_counted(recorded):
    service, run_id, _ = recorded
    rec = load_recorded_run(service.engine, service.settings.data_dir, run_id)
    gone = {f.luma_path for f in rec.frames[:3]}
    full = replay_run(rec).summary()
    folder = frames_dir(service.settings.data_dir, run_id)

    def load(rel: str):
        from lightwell.backend.replay import png_loader

        return None if rel in gone else png_loader(folder)(rel)

    result = replay_run(rec, load=load)
    assert result.missing_images == 3
    assert sum(c.steps for c in result.summary()) == sum(c.steps for c in full) - 3


def test_cycles_group_by_nearest_time():
    def f(t: float, cam: str) -> RecordedFrame:
        return RecordedFrame(t, cam, 0, 1000.0, 0.0, None, "")

    frames = [f(0.0, "a"), f(0.03, "b"), f(0.5, "a"), f(0.52, "b"), f(0.98, "b"), f(1.01, "a"),
              f(1.5, "a")]
    assert [[x.camera_id for x in c] for c in group_cycles(frames)] == [
        ["a", "b"], ["a", "b"], ["b", "a"], ["a"]]


def test_the_cli(recorded, data_env):
    _, run_id, empty_id = recorded
    runner = CliRunner()
    r = runner.invoke(app, ["replay", str(run_id), "--json"])
    assert r.exit_code == 0, r.output
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    summary = lines[-1]["summary"]
    assert summary["mode"] == "pid-consensus" and summary["missing_images"] == 0
    assert {c["camera_id"] for c in summary["cameras"]} == {"cam0", "cam1"}
    assert len(lines) - 1 == sum(c["steps"] for c in summary["cameras"])
    assert {"diff_stops", "duty_diff", "replay_exposure_us", "run_exposure_us"} <= set(lines[0])
    r = runner.invoke(app, ["replay", str(run_id), "--mode", "manual",
                            "--params", '{"exposure_us": 500}'])
    assert r.exit_code == 0 and "with manual" in r.stdout and "cam1" in r.stdout, r.output
    for args, code, text in (
            (["9999"], 2, "run 9999 does not exist"),
            ([str(empty_id)], 2, "record frames first: PUT /api/v1/recording"),
            ([str(run_id), "--mode", "nope"], 2, "error: mode: unknown controller 'nope'"),
            ([str(run_id), "--mode", "manual", "--params", '{"gain_db": 99}'], 2,
             "error: params.gain_db:"),
            ([str(run_id), "--params", "{not json"], 2, "error: params: not valid JSON")):
        r = runner.invoke(app, ["replay", *args])
        assert r.exit_code == code, (args, r.output)
        assert text in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
    assert os.environ["LIGHTWELL_DATA_DIR"] == str(data_env)
