"""Runs, sample and event queries, CSV/JSON export and calibrations on a real SQLite file."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine

from lightwell.backend.storage import (
    CAMERA_COLUMNS,
    LIGHT_COLUMNS,
    BatchWriter,
    CameraSampleRow,
    EventRow,
    LightSampleRow,
    NotFoundError,
    RunConflictError,
    activate_calibration,
    active_calibration,
    add_calibration,
    count_runs,
    current_run,
    events,
    events_csv,
    get_run,
    list_calibrations,
    list_runs,
    samples,
    samples_csv,
    samples_json,
    start_run,
    stop_run,
)
from lightwell.backend.storage.db import create_db, init_schema


@pytest.fixture
def engine(tmp_path: Path) -> Iterator[Engine]:
    eng = create_db(f"sqlite:///{tmp_path / 'lw.db'}")
    init_schema(eng)
    yield eng
    eng.dispose()


@pytest.fixture
def filled(engine: Engine) -> tuple[Engine, int]:
    """Two runs; run 2 has 3 cameras × 10 frames at 10 Hz, 10 light samples, 3 events."""
    first = start_run(engine, "warm-up", "manual", None, {}, {})
    stop_run(engine, first.id)
    run = start_run(engine, "tunnel", "pid-consensus", 64.0, {"cameras": 3}, {"kp": 0.5})
    with BatchWriter(engine, start=False) as writer:
        for i in range(10):
            for c in range(3):
                writer.put(CameraSampleRow(run_id=run.id, t_s=i / 10, camera_id=f"cam{c}",
                                        sequence=i, brightness=60.0 + c, exposure_us=1000.0,
                                        gain_db=1.5, metric=0.25, weight=1 / 3,
                                        standard=i % 2 == 0,
                                        bracket_level="mid" if c == 2 else None))
            writer.put(LightSampleRow(run_id=run.id, t_s=i / 10, duty=i / 10, power_w=2.0))
        writer.put(CameraSampleRow(t_s=5.0, camera_id="cam0", sequence=99, brightness=1.0,
                                exposure_us=1.0, gain_db=0.0))  # outside any run
        for t_s, level, kind in ((0.1, "info", "run-start"), (0.5, "warning", "camera-offline"),
                                 (0.9, "error", "worker-restart")):
            writer.put(EventRow(run_id=run.id, t_s=t_s, level=level, kind=kind, message=kind,
                             data={"t": t_s}))
        assert writer.flush()
    return engine, run.id


def test_one_run_at_a_time(engine: Engine) -> None:
    run = start_run(engine, "a", "pid-consensus", 64.0, {"rig": "x"}, {"kp": 1.0})
    assert run.id is not None and run.status == "running" and run.started_at.tzinfo is not None
    assert current_run(engine).id == run.id
    with pytest.raises(RunConflictError, match="is running"):
        start_run(engine, "b", "manual", None, {}, {})
    done = stop_run(engine, run.id)
    assert done.status == "completed" and done.ended_at >= done.started_at
    with pytest.raises(RunConflictError, match="not running"):
        stop_run(engine, run.id)
    with pytest.raises(NotFoundError):
        stop_run(engine, 12345)
    second = start_run(engine, "b", "manual", None, {}, {})
    assert [r.id for r in list_runs(engine)] == [second.id, run.id]  # newest first
    assert [r.id for r in list_runs(engine, limit=1, offset=1)] == [run.id]
    assert count_runs(engine) == 2
    detail = get_run(engine, run.id)
    assert detail.rig_config == {"rig": "x"} and detail.controller_config == {"kp": 1.0}
    assert get_run(engine, 999) is None


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"name": ""}, "name"),
    ({"mode": 3}, "mode"),
    ({"target": float("nan")}, "target"),
    ({"target": 300.0}, "target"),
    ({"rig_config": [1, 2]}, "rig_config"),
    ({"controller_config": {"f": object()}}, "controller_config"),
])
def test_start_run_validates_each_field(engine: Engine, kwargs: dict, field: str) -> None:
    args = {"name": "r", "mode": "pid-consensus", "target": 64.0, "rig_config": {},
            "controller_config": {}} | kwargs
    with pytest.raises(ValueError, match=f"^{field}:"):
        start_run(engine, **args)
    assert count_runs(engine) == 0


def test_stop_run_validates_status(engine: Engine) -> None:
    run = start_run(engine, "r", "manual", None, {}, {})
    with pytest.raises(ValueError, match=r"^status:"):
        stop_run(engine, run.id, status="running")
    assert stop_run(engine, run.id, status="aborted").status == "aborted"


def test_sample_filters_and_paging(filled: tuple[Engine, int]) -> None:
    engine, run_id = filled
    assert len(samples(engine, "camera")) == 31
    assert len(samples(engine, "camera", run_id=run_id)) == 30
    cam1 = samples(engine, "camera", run_id=run_id, camera_id="cam1")
    assert [r["sequence"] for r in cam1] == list(range(10))
    assert all(r["camera_id"] == "cam1" for r in cam1)
    window = samples(engine, "camera", run_id=run_id, camera_id="cam0", t_start_s=0.3,
                     t_end_s=0.6)
    assert [r["t_s"] for r in window] == [0.3, 0.4, 0.5, 0.6]  # inclusive at both ends
    pages = [samples(engine, "light", run_id=run_id, limit=4, offset=o) for o in (0, 4, 8)]
    assert [len(p) for p in pages] == [4, 4, 2]
    assert [r["t_s"] for p in pages for r in p] == [i / 10 for i in range(10)]
    assert list(pages[0][0]) == list(LIGHT_COLUMNS)
    first = samples(engine, "camera", run_id=run_id, limit=1)[0]
    assert list(first) == list(CAMERA_COLUMNS)
    assert first["ts_utc"].endswith("+00:00")
    assert first["standard"] is True and first["weight"] == pytest.approx(1 / 3)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"kind": "gyro"}, "kind"),
    ({"kind": "light", "camera_id": "cam0"}, "camera_id"),
    ({"t_start_s": 2.0, "t_end_s": 1.0}, "t_end_s"),
    ({"t_start_s": "soon"}, "t_start_s"),
    ({"limit": 0}, "limit"),
    ({"limit": 10**9}, "limit"),
    ({"offset": -1}, "offset"),
    ({"run_id": 0}, "run_id"),
])
def test_sample_queries_validate_each_field(filled: tuple[Engine, int], kwargs: dict,
                                            field: str) -> None:
    engine, _ = filled
    args = {"kind": "camera"} | kwargs
    with pytest.raises(ValueError, match=f"^{field}:"):
        samples(engine, **args)


def test_csv_export_has_a_stable_header_and_the_filtered_rows(filled: tuple[Engine, int]) -> None:
    engine, run_id = filled
    text = samples_csv(engine, "camera", run_id=run_id, camera_id="cam2", t_start_s=0.2,
                       limit=3, offset=1)
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == list(CAMERA_COLUMNS)
    body = [dict(zip(rows[0], r, strict=True)) for r in rows[1:]]
    assert [r["t_s"] for r in body] == ["0.3", "0.4", "0.5"]
    assert {r["bracket_level"] for r in body} == {"mid"}
    assert [r["standard"] for r in body] == ["false", "true", "false"]
    assert body[0]["metric"] == "0.25"
    empty = samples_csv(engine, "light", t_start_s=100.0)
    assert empty == ",".join(LIGHT_COLUMNS) + "\n"


def test_json_export_matches_the_query(filled: tuple[Engine, int]) -> None:
    engine, run_id = filled
    kwargs = {"run_id": run_id, "t_start_s": 0.45, "t_end_s": 0.75}
    parsed = json.loads(samples_json(engine, "light", **kwargs))
    assert parsed == samples(engine, "light", **kwargs)
    assert [r["duty"] for r in parsed] == [0.5, 0.6, 0.7]


def test_events_filters_and_csv(filled: tuple[Engine, int]) -> None:
    engine, run_id = filled
    assert [e["kind"] for e in events(engine, run_id=run_id, order="asc")] == [
        "run-start", "camera-offline", "worker-restart"]
    assert [e["kind"] for e in events(engine, level="error")] == ["worker-restart"]
    assert events(engine, kind="camera-offline")[0]["data"] == {"t": 0.5}
    assert [e["t_s"] for e in events(engine, t_start_s=0.2, t_end_s=0.9,
                                             order="asc")] == [0.5, 0.9]
    with pytest.raises(ValueError, match=r"^level:"):
        events(engine, level="debug")
    rows = list(csv.reader(io.StringIO(events_csv(engine, run_id=run_id, limit=1, order="asc"))))
    assert rows[1][rows[0].index("data")] == '{"t":0.1}'


def test_calibration_activation_keeps_one_active_per_camera_and_kind(engine: Engine) -> None:
    a = add_calibration(engine, "cam0", "response", '{"curve": [0, 1]}', activate=True)
    b = add_calibration(engine, "cam0", "response", '{"curve": [0, 2]}', activate=False)
    v = add_calibration(engine, "cam0", "vignette", '{"k": [0.1]}', activate=True)
    other = add_calibration(engine, "cam1", "response", "{}", activate=True, notes="bench")
    assert active_calibration(engine, "cam0", "response").id == a.id
    assert activate_calibration(engine, b.id).active
    assert active_calibration(engine, "cam0", "response").id == b.id
    # the others of that camera and kind were deactivated; other cameras/kinds untouched
    states = {c.id: c.active for c in list_calibrations(engine)}
    assert states == {a.id: False, b.id: True, v.id: True, other.id: True}
    c = add_calibration(engine, "cam0", "response", '{"curve": [0, 3]}', activate=True)
    assert [x.id for x in list_calibrations(engine, camera_id="cam0", kind="response")
            if x.active] == [c.id]
    assert [x.id for x in list_calibrations(engine, camera_id="cam0", kind="response")] == [
        c.id, b.id, a.id]  # newest first
    assert active_calibration(engine, "cam9", "response") is None
    assert active_calibration(engine, "cam1", "response").notes == "bench"
    with pytest.raises(NotFoundError):
        activate_calibration(engine, 9999)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"camera_id": ""}, "camera_id"),
    ({"kind": "colour"}, "kind"),
    ({"data": 42}, "data"),
    ({"data": ""}, "data"),
    ({"activate": "yes"}, "activate"),
])
def test_add_calibration_validates_each_field(engine: Engine, kwargs: dict, field: str) -> None:
    args = {"camera_id": "cam0", "kind": "response", "data": "{}", "activate": False} | kwargs
    with pytest.raises(ValueError, match=f"^{field}:"):
        add_calibration(engine, **args)
    assert list_calibrations(engine) == []
