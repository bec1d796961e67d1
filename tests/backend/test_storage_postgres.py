"""Storage on a real PostgreSQL server (a throwaway one on a Unix socket): the schema, runs,
samples and calibrations; the migration from schema 4; two services of two robots recording
into one database at once."""

import os
import threading

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, inspect
from sqlalchemy.engine import make_url

from lightwell.backend import storage
from lightwell.backend.api.app import create_app
from tests.backend.postgres_server import find_bin, postgres_url
from tests.backend.schema_v4 import v4_statements
from tests.backend.service_fixture import start_service, wait_for

if find_bin() is None or not __import__("importlib").util.find_spec("psycopg"):
    if os.environ.get("CI"):
        raise RuntimeError("CI must install postgresql and psycopg (see .ci/run)")
    pytest.skip("PostgreSQL server binaries or psycopg not installed", allow_module_level=True)


@pytest.fixture(scope="module")
def server_url():
    with postgres_url() as url:
        yield url


@pytest.fixture(scope="module")
def engine(server_url):
    opened = storage.open_database(server_url)
    yield opened.engine
    opened.engine.dispose()


def _fresh_database(server_url: str, name: str) -> str:
    """A new empty database ``name`` on the server; its URL."""
    admin = create_engine(server_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.exec_driver_sql(f"CREATE DATABASE {name}")
    admin.dispose()
    return make_url(server_url).set(database=name).render_as_string(hide_password=False)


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


A, B = "rover-a", "rover-b"


def test_migration_from_schema_4_on_postgres(server_url):
    url = _fresh_database(server_url, "v4")
    old = create_engine(url)
    with old.begin() as conn:
        for statement in v4_statements("postgresql"):
            conn.exec_driver_sql(statement)
    old.dispose()
    opened = storage.open_database(url, robot_id=A)
    engine = opened.engine
    try:
        assert opened.schema_version == storage.SCHEMA_VERSION
        assert opened.aborted_run_ids == [2]  # the old running run: the migrating robot's
        insp = inspect(engine)
        for table in ("run", "camera_sample", "light_sample", "event", "diagnostic",
                      "calibration"):
            robot = next(c for c in insp.get_columns(table) if c["name"] == "robot_id")
            assert not robot["nullable"] and robot["default"] is None, table  # as create_all
        indexes = {i["name"]: i for i in insp.get_indexes("run")}
        assert "ix_run_one_running" not in indexes
        assert indexes["ix_run_one_running_per_robot"]["column_names"] == ["status", "robot_id"]
        assert indexes["ix_run_one_running_per_robot"]["unique"]
        assert {r.robot_id for r in storage.list_runs(engine)} == {A}
        assert len(storage.samples(engine, "camera", robot_id=A)) == 2
        assert storage.active_calibration(engine, "cam0", "vignette", A) is not None
        storage.start_run(engine, "a", "manual", None, {}, {}, robot_id=A)
        storage.start_run(engine, "b", "manual", None, {}, {}, robot_id=B)  # per robot
        with pytest.raises(storage.RunConflictError):
            storage.start_run(engine, "b2", "manual", None, {}, {}, robot_id=B)
    finally:
        engine.dispose()


def test_two_services_of_two_robots_record_into_one_postgres_at_once(server_url, tmp_path):
    url = _fresh_database(server_url, "fleet")
    services, errors = {}, []

    def start(robot: str) -> None:  # both at once: the schema is made under the advisory lock
        try:
            services[robot] = start_service(tmp_path / robot, database_url=url, robot_id=robot)
        except Exception as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=start, args=(robot,)) for robot in (A, B)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    try:
        assert not errors, errors
        a, b = services[A], services[B]
        run_a, run_b = a.start_run("north wall"), b.start_run("south wall")
        assert (run_a.robot_id, run_b.robot_id) == (A, B)
        running = {r.robot_id: r.id for r in storage.list_runs(a.engine) if r.status == "running"}
        assert running == {A: run_a.id, B: run_b.id}  # both running at once
        assert (a.run_id, b.run_id) == (run_a.id, run_b.id)
        for svc, run in ((a, run_a), (b, run_b)):
            wait_for(lambda svc=svc, run=run: len(storage.samples(
                svc.engine, "camera", run_id=run.id, limit=100)) >= 20,
                what=f"samples of {run.robot_id}'s run")
        # a third robot starting meanwhile aborts nobody else's run
        third = storage.open_database(url, robot_id="rover-c")
        assert third.aborted_run_ids == []
        third.engine.dispose()
        for svc, run, robot in ((a, run_a, A), (b, run_b, B)):
            for kind in ("camera", "light"):
                rows = storage.samples(b.engine, kind, robot_id=robot, limit=10_000)
                assert rows and {r["robot_id"] for r in rows} == {robot}, kind
                assert {r["run_id"] for r in rows} <= {None, run.id}, kind
            events = storage.events(a.engine, robot_id=robot, limit=1000)
            assert {e["robot_id"] for e in events} == {robot}
            assert any(e["kind"] == "run-start" and e["run_id"] == run.id for e in events)
            assert svc.status().robot_id == robot and svc.status().run_id == run.id
        every = storage.samples(a.engine, "camera", limit=10_000)
        assert {r["robot_id"] for r in every} == {A, B}
        with TestClient(create_app(a, close_service=False), base_url="http://127.0.0.1") as c:
            assert c.get("/api/v1/status").json()["robot_id"] == A
            theirs = c.get("/api/v1/runs", params={"robot_id": B}).json()
            assert [(r["id"], r["status"]) for r in theirs] == [(run_b.id, "running")]
            cams = c.get("/api/v1/samples", params={"robot_id": B, "run_id": run_b.id}).json()
            assert cams and {r["robot_id"] for r in cams} == {B}
        assert a.stop_run().id == run_a.id and b.stop_run().id == run_b.id
        for svc in (a, b):
            assert svc.writer.flush()
            stats = svc.writer.stats()
            assert (stats.dropped, stats.last_error, svc.storage_error) == (0, None, None)
            assert svc.degraded() == []
        assert {r.status for r in storage.list_runs(a.engine)} == {"completed"}
    finally:
        for svc in services.values():
            svc.close()
