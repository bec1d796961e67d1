"""Samples and events as CSV (header row, stable column order) or JSON text.

CSV cells: floats as Python's shortest round-trip repr, booleans ``true``/``false``, missing
values empty, times ISO 8601 UTC, event ``data`` as compact JSON.
"""

from __future__ import annotations

import csv
import io
import json
from typing import Any

from sqlalchemy import Engine

from lightwell.backend.storage.queries import EVENT_COLUMNS, events, sample_columns, samples


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, dict | list):
        return json.dumps(value, separators=(",", ":"))
    return value


def to_csv(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return out.getvalue()


def samples_csv(engine: Engine, kind: str, run_id: int | None = None,
                camera_id: str | None = None, t_start_s: float | None = None,
                t_end_s: float | None = None, limit: int = 1000, offset: int = 0,
                robot_id: str | None = None) -> str:
    """:func:`~backend.storage.queries.samples` as CSV text (a header row even when empty)."""
    rows = samples(engine, kind, run_id=run_id, camera_id=camera_id, t_start_s=t_start_s,
                   t_end_s=t_end_s, limit=limit, offset=offset, robot_id=robot_id)
    return to_csv(rows, sample_columns(kind))


def samples_json(engine: Engine, kind: str, run_id: int | None = None,
                 camera_id: str | None = None, t_start_s: float | None = None,
                 t_end_s: float | None = None, limit: int = 1000, offset: int = 0,
                 robot_id: str | None = None) -> str:
    """:func:`~backend.storage.queries.samples` as a JSON array of objects."""
    rows = samples(engine, kind, run_id=run_id, camera_id=camera_id, t_start_s=t_start_s,
                   t_end_s=t_end_s, limit=limit, offset=offset, robot_id=robot_id)
    return json.dumps(rows)


def events_csv(engine: Engine, **filters: Any) -> str:
    """:func:`~backend.storage.queries.events` (same keyword filters) as CSV text."""
    return to_csv(events(engine, **filters), EVENT_COLUMNS)
