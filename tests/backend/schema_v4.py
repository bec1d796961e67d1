"""A database as schema version 4 made it (before robot_id), for the migration tests.

The DDL is release 4's (``git show 2c81159:backend/storage/models.py`` compiled by SQLAlchemy
for SQLite and PostgreSQL, which differ only in the id and timestamp types), kept here as literal
SQL so that the test does not depend on the models it migrates. The rows: a completed run and a
run left running (a crash), samples, an event, a diagnostic, an active calibration.
"""

from __future__ import annotations

from typing import Any

V4_DDL = """
CREATE TABLE schema_version (version INTEGER NOT NULL);
INSERT INTO schema_version (version) VALUES (4);
CREATE TABLE calibration (
    id {serial} NOT NULL, camera_id VARCHAR NOT NULL, kind VARCHAR NOT NULL,
    created_at {ts} NOT NULL, active BOOLEAN NOT NULL, data TEXT NOT NULL,
    notes VARCHAR NOT NULL, PRIMARY KEY (id),
    CONSTRAINT ck_calibration_kind CHECK (kind IN ('response', 'vignette')));
CREATE INDEX ix_calibration_camera_kind ON calibration (camera_id, kind, created_at);
CREATE UNIQUE INDEX ix_calibration_one_active ON calibration (camera_id, kind) WHERE active;
CREATE TABLE run (
    id {serial} NOT NULL, name VARCHAR NOT NULL, started_at {ts} NOT NULL, ended_at {ts},
    mode VARCHAR NOT NULL, target_brightness FLOAT, status VARCHAR NOT NULL,
    rig_config JSON NOT NULL, controller_config JSON NOT NULL, PRIMARY KEY (id),
    CONSTRAINT ck_run_status CHECK (status IN ('running', 'completed', 'aborted')));
CREATE UNIQUE INDEX ix_run_one_running ON run (status) WHERE status = 'running';
CREATE INDEX ix_run_started_at ON run (started_at);
CREATE TABLE camera_sample (
    id {serial} NOT NULL, run_id INTEGER, t_s FLOAT NOT NULL, ts_utc {ts} NOT NULL,
    camera_id VARCHAR NOT NULL, sequence INTEGER NOT NULL, brightness FLOAT NOT NULL,
    exposure_us FLOAT NOT NULL, gain_db FLOAT NOT NULL, metric FLOAT, weight FLOAT,
    standard BOOLEAN NOT NULL, bracket_level VARCHAR, PRIMARY KEY (id),
    FOREIGN KEY(run_id) REFERENCES run (id));
CREATE INDEX ix_camera_sample_camera_t ON camera_sample (camera_id, t_s);
CREATE INDEX ix_camera_sample_run_t ON camera_sample (run_id, t_s);
CREATE INDEX ix_camera_sample_t ON camera_sample (t_s);
CREATE TABLE diagnostic (
    id {serial} NOT NULL, run_id INTEGER, t_s FLOAT NOT NULL, ts_utc {ts} NOT NULL,
    mode VARCHAR NOT NULL, data JSON NOT NULL, PRIMARY KEY (id),
    FOREIGN KEY(run_id) REFERENCES run (id));
CREATE INDEX ix_diagnostic_run_t ON diagnostic (run_id, t_s);
CREATE INDEX ix_diagnostic_t ON diagnostic (t_s);
CREATE TABLE event (
    id {serial} NOT NULL, run_id INTEGER, t_s FLOAT NOT NULL, ts_utc {ts} NOT NULL,
    level VARCHAR NOT NULL, kind VARCHAR NOT NULL, message VARCHAR NOT NULL, data JSON,
    PRIMARY KEY (id), CONSTRAINT ck_event_level CHECK (level IN ('info', 'warning', 'error')),
    FOREIGN KEY(run_id) REFERENCES run (id));
CREATE INDEX ix_event_run_t ON event (run_id, t_s);
CREATE INDEX ix_event_t ON event (t_s);
CREATE TABLE light_sample (
    id {serial} NOT NULL, run_id INTEGER, t_s FLOAT NOT NULL, ts_utc {ts} NOT NULL,
    duty FLOAT NOT NULL, power_w FLOAT, current_a FLOAT, bus_voltage_v FLOAT,
    temperature_c FLOAT, fault VARCHAR, PRIMARY KEY (id),
    FOREIGN KEY(run_id) REFERENCES run (id));
CREATE INDEX ix_light_sample_run_t ON light_sample (run_id, t_s);
CREATE INDEX ix_light_sample_t ON light_sample (t_s);
INSERT INTO run (name, started_at, ended_at, mode, status, rig_config, controller_config)
    VALUES ('old done', {t0}, {t1}, 'manual', 'completed', '{{}}', '{{}}');
INSERT INTO run (name, started_at, mode, status, rig_config, controller_config)
    VALUES ('old crashed', {t1}, 'pid-consensus', 'running', '{{}}', '{{}}');
INSERT INTO camera_sample (run_id, t_s, ts_utc, camera_id, sequence, brightness, exposure_us,
    gain_db, standard) VALUES (1, 1.0, {t0}, 'cam0', 1, 60.0, 1000.0, 0.0, TRUE);
INSERT INTO camera_sample (run_id, t_s, ts_utc, camera_id, sequence, brightness, exposure_us,
    gain_db, standard) VALUES (2, 2.0, {t1}, 'cam0', 2, 61.0, 1000.0, 0.0, TRUE);
INSERT INTO light_sample (run_id, t_s, ts_utc, duty) VALUES (2, 2.0, {t1}, 0.5);
INSERT INTO event (run_id, t_s, ts_utc, level, kind, message)
    VALUES (2, 2.0, {t1}, 'info', 'old', 'before robot ids');
INSERT INTO diagnostic (run_id, t_s, ts_utc, mode, data) VALUES (2, 2.0, {t1}, 'manual', '{{}}');
INSERT INTO calibration (camera_id, kind, created_at, active, data, notes)
    VALUES ('cam0', 'vignette', {t0}, TRUE, '{{"x": 1}}', '');
"""

DIALECTS: dict[str, dict[str, str]] = {
    "sqlite": {"serial": "INTEGER", "ts": "DATETIME", "t0": "'2024-01-01 00:00:00.000000'",
               "t1": "'2024-01-01 00:01:00.000000'"},
    "postgresql": {"serial": "SERIAL", "ts": "TIMESTAMP WITH TIME ZONE",
                   "t0": "'2024-01-01 00:00:00+00'", "t1": "'2024-01-01 00:01:00+00'"},
}


def v4_statements(dialect: str) -> list[str]:
    """Release 4's schema and the rows above, one statement each, for ``dialect``."""
    script = V4_DDL.format(**DIALECTS[dialect])
    return [s.strip() for s in script.split(";\n") if s.strip()]


def make_v4(conn: Any, dialect: str) -> None:
    """Run :func:`v4_statements` on a DB-API connection (``sqlite3`` or ``psycopg``)."""
    for statement in v4_statements(dialect):
        conn.execute(statement)
