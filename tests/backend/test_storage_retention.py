"""Retention on a real SQLite file: samples outside runs kept for the idle window, runs' samples
kept (or for run_days when set), events kept; the pruner thread does it on its own."""

from __future__ import annotations

from sqlalchemy import func, select

from lightwell.backend import storage
from lightwell.backend.storage.models import CameraSampleRow, EventRow, LightSampleRow
from lightwell.backend.storage.retention import Pruner, RetentionPolicy, prune
from tests.waiting import wait_for

NOW_S = 1_800_000_000.0


def _fill(engine, run_id: int) -> None:
    writer = storage.BatchWriter(engine)
    for age_s in (30.0, 600.0, 3600.0, 3 * 86400.0):
        for rid in (None, run_id):
            writer.put_row(CameraSampleRow, {"run_id": rid, "t_s": NOW_S - age_s, "camera_id": "c",
                                          "sequence": 0, "brightness": 1.0, "exposure_us": 1.0,
                                          "gain_db": 0.0, "standard": True})
            writer.put_row(LightSampleRow, {"run_id": rid, "t_s": NOW_S - age_s, "duty": 0.1})
        writer.put_row(EventRow, {"run_id": None, "t_s": NOW_S - age_s, "level": "info",
                               "kind": "k", "message": "m"})
    assert writer.flush()
    writer.close()


def _ages(engine, table, run: bool) -> list[float]:
    which = table.run_id.is_not(None) if run else table.run_id.is_(None)
    with engine.connect() as conn:
        return sorted(NOW_S - t for (t,) in conn.execute(select(table.t_s).where(which)))


def test_idle_samples_past_the_window_go_runs_and_events_stay(tmp_path):
    engine = storage.create_db(f"sqlite:///{tmp_path / 'db.sqlite'}")
    storage.init_schema(engine)
    run = storage.start_run(engine, "r", "manual", 64.0, rig_config={}, controller_config={})
    _fill(engine, run.id)
    deleted = prune(engine, NOW_S, RetentionPolicy(idle_s=900.0))
    assert deleted == 2 * 2  # camera + light rows aged 3600 s and 3 days, outside the run
    for table in (CameraSampleRow, LightSampleRow):
        assert _ages(engine, table, run=False) == [30.0, 600.0]
        assert _ages(engine, table, run=True) == [30.0, 600.0, 3600.0, 3 * 86400.0]
    with engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(EventRow)).scalar_one() == 4


def test_run_samples_older_than_run_days_go_when_set(tmp_path):
    engine = storage.create_db(f"sqlite:///{tmp_path / 'db.sqlite'}")
    storage.init_schema(engine)
    run = storage.start_run(engine, "r", "manual", 64.0, rig_config={}, controller_config={})
    _fill(engine, run.id)
    prune(engine, NOW_S, RetentionPolicy(idle_s=60.0, run_days=1.0))
    assert _ages(engine, CameraSampleRow, run=False) == [30.0]
    assert _ages(engine, CameraSampleRow, run=True) == [30.0, 600.0, 3600.0]


def test_the_pruner_thread_prunes_by_itself(tmp_path):
    engine = storage.create_db(f"sqlite:///{tmp_path / 'db.sqlite'}")
    storage.init_schema(engine)
    writer = storage.BatchWriter(engine)
    writer.put_row(LightSampleRow, {"run_id": None, "t_s": 1000.0, "duty": 0.1})  # 1970: old
    assert writer.flush()
    writer.close()
    pruner = Pruner(engine, RetentionPolicy(idle_s=900.0), every_s=0.05)
    try:
        wait_for(lambda: pruner.deleted == 1, 10.0, "the pruner to delete the old row")
    finally:
        pruner.stop()
    assert _ages(engine, LightSampleRow, run=False) == []
