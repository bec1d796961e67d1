"""Engines, schema creation and migration, start-up checks — against real SQLite files."""

from __future__ import annotations

import sqlite3
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from sqlalchemy import inspect, text
from sqlalchemy.engine import make_url

from lightwell.backend.storage import (
    SCHEMA_VERSION,
    IntegrityCheckError,
    create_db,
    default_url,
    get_run,
    init_schema,
    integrity_ok,
    is_sqlite,
    mark_interrupted_runs_aborted,
    open_database,
    schema_version,
    sqlite_pragmas,
    start_run,
)


def _url(path: Path) -> str:
    return f"sqlite:///{path}"


def test_create_db_makes_the_directory_and_sets_wal_and_pragmas(tmp_path: Path) -> None:
    db = tmp_path / "deep" / "er" / "lw.db"
    engine = create_db(_url(db), busy_timeout_ms=1234)
    init_schema(engine)
    assert db.exists()
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 1  # NORMAL
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 1234
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    # WAL is a property of the file: a plain sqlite3 connection sees it too
    with sqlite3.connect(db) as raw:
        assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_schema_has_every_table_and_the_time_indexes(tmp_path: Path) -> None:
    engine = create_db(_url(tmp_path / "lw.db"))
    assert init_schema(engine) == SCHEMA_VERSION
    insp = inspect(engine)
    assert {"run", "camera_sample", "light_sample", "event", "calibration",
            "schema_version"} <= set(insp.get_table_names())
    camera_indexes = {tuple(i["column_names"]) for i in insp.get_indexes("camera_sample")}
    assert ("run_id", "t_s") in camera_indexes
    assert ("camera_id", "t_s") in camera_indexes
    assert ("run_id", "t_s") in {tuple(i["column_names"]) for i in insp.get_indexes("light_sample")}
    assert schema_version(engine) == SCHEMA_VERSION
    assert init_schema(engine) == SCHEMA_VERSION  # a second start changes nothing


def test_default_url_is_a_file_under_the_data_directory(tmp_path: Path) -> None:
    url = default_url(tmp_path / "data")
    assert make_url(url).database == str(tmp_path / "data" / "lightwell.db")
    opened = open_database(url)
    assert (tmp_path / "data" / "lightwell.db").exists()
    assert opened.schema_version == SCHEMA_VERSION
    assert opened.aborted_run_ids == []


def _old_schema_v1(db: Path) -> None:
    """A database as release 1 made it: camera_sample without bracketing columns."""
    with sqlite3.connect(db) as raw:
        raw.executescript("""
            CREATE TABLE schema_version (version INTEGER NOT NULL);
            INSERT INTO schema_version VALUES (1);
            CREATE TABLE run (id INTEGER PRIMARY KEY, name VARCHAR NOT NULL,
                started_at DATETIME NOT NULL, ended_at DATETIME, mode VARCHAR NOT NULL,
                target_brightness FLOAT, status VARCHAR NOT NULL, rig_config JSON NOT NULL,
                controller_config JSON NOT NULL);
            CREATE TABLE camera_sample (id INTEGER PRIMARY KEY, run_id INTEGER REFERENCES run(id),
                t_s FLOAT NOT NULL, ts_utc DATETIME NOT NULL, camera_id VARCHAR NOT NULL,
                sequence INTEGER NOT NULL, brightness FLOAT NOT NULL, exposure_us FLOAT NOT NULL,
                gain_db FLOAT NOT NULL, metric FLOAT);
            INSERT INTO camera_sample (t_s, ts_utc, camera_id, sequence, brightness,
                exposure_us, gain_db, metric)
                VALUES (1.5, '2024-01-01 00:00:00.000000', 'cam0', 7, 60.0, 1000.0, 2.0, 0.5);
        """)


def test_migration_from_an_older_schema_adds_columns_and_keeps_rows(tmp_path: Path) -> None:
    db = tmp_path / "old.db"
    _old_schema_v1(db)
    engine = create_db(_url(db))
    assert schema_version(engine) == 1
    assert init_schema(engine) == SCHEMA_VERSION
    cols = {c["name"] for c in inspect(engine).get_columns("camera_sample")}
    assert {"bracket_level", "standard", "weight"} <= cols
    assert {"fault", "temperature_c"} <= {c["name"] for c in
                                          inspect(engine).get_columns("light_sample")}
    with engine.connect() as conn:
        row = conn.execute(text("SELECT camera_id, sequence, standard, bracket_level "
                                "FROM camera_sample")).one()
    assert tuple(row) == ("cam0", 7, 1, None)  # the old row survives with the default
    assert schema_version(engine) == SCHEMA_VERSION
    # the new indexes were created on the old table too
    assert ("run_id", "t_s") in {tuple(i["column_names"])
                                 for i in inspect(engine).get_indexes("camera_sample")}


def test_a_database_without_a_version_table_is_migrated_too(tmp_path: Path) -> None:
    db = tmp_path / "older.db"
    _old_schema_v1(db)
    with sqlite3.connect(db) as raw:
        raw.execute("DROP TABLE schema_version")
    engine = create_db(_url(db))
    assert schema_version(engine) == 0
    init_schema(engine)
    assert "standard" in {c["name"] for c in inspect(engine).get_columns("camera_sample")}


def test_a_newer_schema_is_refused(tmp_path: Path) -> None:
    engine = create_db(_url(tmp_path / "lw.db"))
    init_schema(engine)
    with engine.begin() as conn:
        conn.execute(text("UPDATE schema_version SET version = :v"), {"v": SCHEMA_VERSION + 1})
    with pytest.raises(RuntimeError, match="newer"):
        init_schema(engine)


def test_non_sqlite_urls_get_no_sqlite_pragmas() -> None:
    for url in ("postgresql://lw:secret@db:5432/lightwell",
                "postgresql+psycopg://lw@db/lightwell", "mysql+pymysql://lw@db/lightwell"):
        assert not is_sqlite(url)
        assert sqlite_pragmas(url) == []
    file_pragmas = sqlite_pragmas("sqlite+pysqlite:////data/lw.db", 250)
    assert "PRAGMA journal_mode=WAL" in file_pragmas
    assert "PRAGMA busy_timeout=250" in file_pragmas
    assert "PRAGMA foreign_keys=ON" in file_pragmas
    assert "PRAGMA journal_mode=WAL" not in sqlite_pragmas("sqlite://")  # memory: no WAL
    assert is_sqlite("sqlite+pysqlite:///x.db")


def test_bad_urls_raise_value_error_naming_the_field() -> None:
    with pytest.raises(ValueError, match="url"):
        create_db("")
    with pytest.raises(ValueError, match="url"):
        create_db("not a url at all ://")
    with pytest.raises(ValueError, match="busy_timeout_ms"):
        create_db("sqlite://", busy_timeout_ms=-1)


def test_integrity_ok_detects_a_damaged_file(tmp_path: Path) -> None:
    db = tmp_path / "lw.db"
    engine = create_db(_url(db))
    init_schema(engine)
    with engine.begin() as conn:
        conn.execute(text("CREATE TABLE filler (x TEXT)"))
        for _ in range(200):
            conn.execute(text("INSERT INTO filler VALUES (:x)"), {"x": "y" * 500})
    assert integrity_ok(engine)
    engine.dispose()  # the last connection closing checkpoints the WAL into the file
    data = bytearray(db.read_bytes())
    page = 4096
    for offset in range(2 * page, len(data) - page, page):  # scribble over page headers
        data[offset:offset + 16] = b"\xff" * 16
    db.write_bytes(bytes(data))
    damaged = create_db(_url(db))
    assert not integrity_ok(damaged)
    damaged.dispose()
    with pytest.raises(IntegrityCheckError, match="integrity_check"):
        open_database(_url(db))


def test_interrupted_runs_are_marked_aborted_at_their_last_record(tmp_path: Path) -> None:
    engine = create_db(_url(tmp_path / "lw.db"))
    init_schema(engine)
    run = start_run(engine, "crashed", "pid-consensus", 64.0, {}, {})
    last = datetime.now(UTC) + timedelta(seconds=5)
    with engine.begin() as conn:
        for t_s, ts in ((1.0, last - timedelta(seconds=1)), (2.0, last)):
            conn.execute(text("INSERT INTO camera_sample (run_id, robot_id, t_s, ts_utc, "
                              "camera_id, sequence, brightness, exposure_us, gain_db, standard) "
                              "VALUES (:r, :robot, :t, :ts, 'cam0', 0, 60, 1000, 0, 1)"),
                         {"r": run.id, "robot": run.robot_id, "t": t_s,
                          "ts": ts.replace(tzinfo=None)})
    assert mark_interrupted_runs_aborted(engine) == [run.id]
    again = get_run(engine, run.id)
    assert again is not None and again.status == "aborted"
    assert again.ended_at == last
    assert mark_interrupted_runs_aborted(engine) == []
    assert open_database(_url(tmp_path / "lw.db")).aborted_run_ids == []
