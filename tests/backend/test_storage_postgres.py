"""Storage on a real PostgreSQL server (a throwaway one on a Unix socket)."""

import os

import pytest

from lightwell.backend import storage
from tests.backend.postgres_server import find_bin, postgres_url

if find_bin() is None or not __import__("importlib").util.find_spec("psycopg"):
    if os.environ.get("CI"):
        raise RuntimeError("CI must install postgresql and psycopg (see .ci/run)")
    pytest.skip("PostgreSQL server binaries or psycopg not installed", allow_module_level=True)


@pytest.fixture(scope="module")
def engine():
    with postgres_url() as url:
        opened = storage.open_database(url)
        yield opened.engine
        opened.engine.dispose()


def test_schema_runs_samples_calibrations_on_postgres(engine):
    assert storage.schema_version(engine) == storage.SCHEMA_VERSION
    assert not storage.is_sqlite(engine)
    run = storage.start_run(engine, "pg run", "pid-consensus", 64.0, {"rig": "x"}, {"mode": "p"})
    with pytest.raises(storage.RunConflictError):
        storage.start_run(engine, "second", "manual", None, {}, {})
    with storage.BatchWriter(engine, flush_interval_s=0.05) as writer:
        for i in range(200):
            writer.put_row(storage.CameraSampleRow, {
                "run_id": run.id, "t_s": i / 30, "camera_id": f"cam{i % 2}", "sequence": i,
                "brightness": 60 + i % 5, "exposure_us": 5000.0, "gain_db": 3.0,
                "standard": True})
        assert writer.flush()
    rows = storage.samples(engine, "camera", run_id=run.id, camera_id="cam1", limit=1000)
    assert len(rows) == 100 and rows[0]["sequence"] == 1
    ranged = storage.samples(engine, "camera", run_id=run.id, t_start_s=1.0, t_end_s=2.0,
                             limit=1000)
    assert all(1.0 <= r["t_s"] <= 2.0 for r in ranged) and len(ranged) == 31  # both ends
    a = storage.add_calibration(engine, "cam0", "response", '{"x": 1}', activate=True)
    b = storage.add_calibration(engine, "cam0", "response", '{"x": 2}', activate=False)
    storage.activate_calibration(engine, b.id)
    assert storage.active_calibration(engine, "cam0", "response").id == b.id
    assert not storage.get_calibration(engine, a.id).active
    assert storage.mark_interrupted_runs_aborted(engine) == [run.id]
    assert storage.get_run(engine, run.id).status == "aborted"
