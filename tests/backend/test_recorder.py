"""The recorder: rows derived from telemetry (each column spelled once, as a message field),
written through the batch writer into a real SQLite file, in the run they belong to."""

from __future__ import annotations

import dataclasses

import pytest
from sqlmodel import Session, select

from lightwell.backend import storage
from lightwell.backend.recorder import ROW_OF, Recorder, copied_columns, row_values
from lightwell.backend.telemetry import CameraSample, Diagnostics, Event, LightSample


@pytest.mark.parametrize("message", list(ROW_OF), ids=lambda t: t.__name__)
def test_every_stored_column_is_a_field_of_its_message(message):
    fields = {f.name for f in dataclasses.fields(message)}
    columns = set(copied_columns(ROW_OF[message]))
    assert columns, message
    assert columns <= fields, f"{ROW_OF[message].__name__} columns without a field in " \
                              f"{message.__name__}: {sorted(columns - fields)}"


def test_a_row_holds_the_message_values_and_the_run():
    sample = CameraSample(12.5, camera_id="cam1", sequence=7, brightness=99.5,
                          exposure_us=4000.0, gain_db=3.0, metric=0.25, weight=0.5,
                          standard=False, bracket_level="high")
    row = row_values(sample, 3)
    assert row == {"run_id": 3, "t_s": 12.5, "camera_id": "cam1", "sequence": 7,
                   "brightness": 99.5, "exposure_us": 4000.0, "gain_db": 3.0, "metric": 0.25,
                   "weight": 0.5, "standard": False, "bracket_level": "high"}
    assert row_values(Event(1.0, kind="x"), None)["data"] is None  # no data: NULL


@pytest.fixture
def recorder(tmp_path):
    engine = storage.open_database(f"sqlite:///{tmp_path / 'r.db'}").engine
    writer = storage.BatchWriter(engine)
    yield Recorder(engine, writer)
    writer.close()
    engine.dispose()


def _rows(recorder, table):
    with Session(recorder.engine) as session:
        return session.exec(select(table)).all()


def test_samples_land_in_the_run_and_outside_it(recorder):
    recorder.record([LightSample(1.0, duty=0.1)])
    run = recorder.start_run("north wall", "pid-consensus", 100.0, {}, {})
    recorder.record([LightSample(2.0, duty=0.2, power_w=3.0),
                     CameraSample(2.0, camera_id="cam0", brightness=90.0, exposure_us=1e3),
                     CameraSample(2.0, camera_id="cam1", online=False)])  # no frame: no row
    recorder.stop_run()
    recorder.record([LightSample(3.0, duty=0.3)])
    assert recorder.writer.flush()
    lights = sorted(_rows(recorder, storage.LightSampleRow), key=lambda r: r.t_s)
    assert [(r.t_s, r.duty, r.run_id) for r in lights] == [(1.0, 0.1, None), (2.0, 0.2, run.id),
                                                            (3.0, 0.3, None)]
    cams = _rows(recorder, storage.CameraSampleRow)
    assert [(c.camera_id, c.run_id, c.brightness) for c in cams] == [("cam0", run.id, 90.0)]


def test_diagnostics_once_a_second_and_events_as_they_come(recorder):
    recorder.record([Diagnostics(t, mode="manual", data={"t": t}) for t in (0.0, 0.5, 1.0, 1.2)])
    recorder.record([Event(5.0, level="warning", kind="k", message="m", data={"a": 1})])
    assert recorder.writer.flush()
    assert [d.t_s for d in _rows(recorder, storage.DiagnosticRow)] == [0.0, 1.0]
    (event,) = _rows(recorder, storage.EventRow)
    assert (event.level, event.kind, event.message, event.data) == ("warning", "k", "m", {"a": 1})


def test_stopping_without_a_run_is_a_conflict(recorder):
    with pytest.raises(storage.RunConflictError):
        recorder.stop_run()
