"""Reading samples and events back: filters by run, camera, time range (on ``t_s``), paging.

Time ranges are inclusive at both ends: ``t_start_s <= t_s <= t_end_s``. Rows come ordered by
``t_s`` then id, so pages with the same filters never overlap. Results are JSON-ready dicts
(times as ISO 8601 UTC strings) with the keys in the stable order of :data:`CAMERA_COLUMNS`,
:data:`LIGHT_COLUMNS` and :data:`EVENT_COLUMNS`.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import datetime
from typing import Any

from sqlalchemy import Engine, select

from lightwell.backend.storage import _validate as v
from lightwell.backend.storage.models import (
    EVENT_LEVELS,
    CameraSampleRow,
    DiagnosticRow,
    EventRow,
    LightSampleRow,
)

SAMPLE_KINDS = ("camera", "light")
CAMERA_COLUMNS: tuple[str, ...] = (
    "id", "run_id", "t_s", "ts_utc", "camera_id", "sequence", "brightness", "exposure_us",
    "gain_db", "metric", "weight", "standard", "bracket_level")
LIGHT_COLUMNS: tuple[str, ...] = (
    "id", "run_id", "t_s", "ts_utc", "duty", "power_w", "current_a", "bus_voltage_v",
    "temperature_c", "fault")
EVENT_COLUMNS: tuple[str, ...] = (
    "id", "run_id", "t_s", "ts_utc", "level", "kind", "message", "data")


def sample_columns(kind: str) -> tuple[str, ...]:
    v.choice("kind", kind, SAMPLE_KINDS)
    return CAMERA_COLUMNS if kind == "camera" else LIGHT_COLUMNS


def _jsonable(value: Any) -> Any:
    return value.isoformat() if isinstance(value, datetime) else value


def _select(engine: Engine, table: Any, columns: tuple[str, ...], where: list[Any],
            run_id: int | None, t_start_s: float | None, t_end_s: float | None, limit: int,
            offset: int, order: str = "asc") -> list[dict[str, Any]]:
    """Rows of ``table`` meeting ``where`` and the run / time-range filters, ordered by ``t_s``
    then id (``order`` "asc" oldest first, "desc" newest first), one page; the common
    arguments are validated here."""
    query = _query(table, columns, where, run_id, t_start_s, t_end_s, limit, offset, order)
    with engine.connect() as conn:
        return [{c: _jsonable(row[i]) for i, c in enumerate(columns)}
                for row in conn.execute(query)]


def _query(table: Any, columns: tuple[str, ...], where: list[Any], run_id: int | None,
           t_start_s: float | None, t_end_s: float | None, limit: int, offset: int,
           order: str = "asc") -> Any:
    run_id = v.optional_id("run_id", run_id)
    start, end = v.time_range(t_start_s, t_end_s)
    limit, offset = v.paging(limit, offset)
    if run_id is not None:
        where.append(table.run_id == run_id)
    if start is not None:
        where.append(table.t_s >= start)
    if end is not None:
        where.append(table.t_s <= end)
    order = v.choice("order", order, ORDERS)
    keys = (table.t_s, table.id) if order == "asc" else (table.t_s.desc(), table.id.desc())
    return (select(*[getattr(table, c) for c in columns]).where(*where)
            .order_by(*keys).limit(limit).offset(offset))


def _sample_filter(kind: str, camera_id: str | None) -> tuple[Any, tuple[str, ...], list[Any]]:
    """(table, columns, where) of the ``kind`` samples, filtered by camera when one is given."""
    columns = sample_columns(kind)
    table = CameraSampleRow if kind == "camera" else LightSampleRow
    where = []
    if camera_id is not None:
        if kind != "camera":
            raise ValueError("camera_id: light samples have no camera; drop the filter")
        where.append(CameraSampleRow.camera_id == v.text_field("camera_id", camera_id))
    return table, columns, where


def iter_samples(engine: Engine, kind: str, run_id: int | None = None,
                 camera_id: str | None = None, t_start_s: float | None = None,
                 t_end_s: float | None = None, limit: int = 1000, offset: int = 0,
                 chunk: int = 500) -> Iterator[list[dict[str, Any]]]:
    """:func:`samples`, ``chunk`` rows at a time, read as they are sent (a response streams
    them: memory stays one chunk, whatever the page size). Arguments are validated before the
    first chunk is asked for (ValueError at the call, not mid-stream)."""
    table, columns, where = _sample_filter(kind, camera_id)
    query = _query(table, columns, where, run_id, t_start_s, t_end_s, limit, offset)

    def chunks() -> Iterator[list[dict[str, Any]]]:
        with engine.connect() as conn:
            result = conn.execution_options(stream_results=True).execute(query)
            for part in result.partitions(chunk):
                yield [{c: _jsonable(row[i]) for i, c in enumerate(columns)} for row in part]

    return chunks()


def samples(engine: Engine, kind: str, run_id: int | None = None, camera_id: str | None = None,
            t_start_s: float | None = None, t_end_s: float | None = None,
            limit: int = 1000, offset: int = 0) -> list[dict[str, Any]]:
    """Camera or light samples matching the filters, ordered by ``t_s``."""
    table, columns, where = _sample_filter(kind, camera_id)
    return _select(engine, table, columns, where, run_id, t_start_s, t_end_s, limit, offset)


def events(engine: Engine, run_id: int | None = None, level: str | None = None,
           kind: str | None = None, t_start_s: float | None = None,
           t_end_s: float | None = None, limit: int = 1000,
           offset: int = 0, order: str = "desc") -> list[dict[str, Any]]:
    """Events matching the filters, newest first by default (``order="asc"``: oldest first),
    so that ``limit=N`` gives the latest N."""
    where = []
    if level is not None:
        where.append(EventRow.level == v.choice("level", level, EVENT_LEVELS))
    if kind is not None:
        where.append(EventRow.kind == v.text_field("kind", kind, max_len=64))
    return _select(engine, EventRow, EVENT_COLUMNS, where, run_id, t_start_s, t_end_s, limit,
                   offset, order)


ORDERS = ("asc", "desc")
DIAGNOSTIC_COLUMNS: tuple[str, ...] = ("id", "run_id", "t_s", "ts_utc", "mode", "data")


def diagnostics(engine: Engine, run_id: int | None = None, t_start_s: float | None = None,
                t_end_s: float | None = None, limit: int = 100,
                offset: int = 0) -> list[dict[str, Any]]:
    """Stored controller diagnostics (PID components, GP fits), ordered by ``t_s``."""
    return _select(engine, DiagnosticRow, DIAGNOSTIC_COLUMNS, [], run_id, t_start_s, t_end_s,
                   limit, offset)
