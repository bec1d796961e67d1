"""Calibrations: response curves and vignette maps per camera, one active per camera and kind."""

from __future__ import annotations

from typing import Annotated

from pydantic import StringConstraints
from sqlalchemy import Engine, update
from sqlmodel import Session, select

from lightwell.backend.storage.arguments import NOT_BLANK, Key, OneOf, RowId, validated
from lightwell.backend.storage.db import for_writing
from lightwell.backend.storage.errors import NotFoundError
from lightwell.backend.storage.models import Calibration, CalibrationKind

MAX_DATA_CHARS = 64 * 1024 * 1024
MAX_NOTES_CHARS = 10_000
Data = Annotated[str, StringConstraints(max_length=MAX_DATA_CHARS, pattern=NOT_BLANK)]
Notes = Annotated[str, StringConstraints(max_length=MAX_NOTES_CHARS)]
Kind = Annotated[str, OneOf(CalibrationKind)]


@validated
def add_calibration(engine: Engine, camera_id: Key, kind: Kind, data: Data,
                    activate: bool = False, notes: Notes = "") -> Calibration:
    """Store a serialised calibration; with ``activate`` it becomes the active one (atomically)."""
    with Session(for_writing(engine), expire_on_commit=False) as session:
        if activate:
            _deactivate(session, camera_id, kind)
        calibration = Calibration(camera_id=camera_id, kind=kind, data=data, notes=notes,
                                  active=activate)
        session.add(calibration)
        session.commit()
        session.refresh(calibration)
        return calibration


@validated
def activate_calibration(engine: Engine, calibration_id: RowId) -> Calibration:
    """Make one calibration the active one of its camera and kind, in one transaction."""
    with Session(for_writing(engine), expire_on_commit=False) as session:
        calibration = session.get(Calibration, calibration_id)
        if calibration is None:
            raise NotFoundError(f"calibration {calibration_id} does not exist")
        _deactivate(session, calibration.camera_id, calibration.kind)
        session.execute(update(Calibration).where(Calibration.id == calibration_id)
                        .values(active=True))
        session.commit()
        session.refresh(calibration)
        return calibration


def _deactivate(session: Session, camera_id: str, kind: str) -> None:
    session.execute(update(Calibration)
                    .where(Calibration.camera_id == camera_id, Calibration.kind == kind,
                           Calibration.active.is_(True))
                    .values(active=False))
    session.flush()


@validated
def active_calibration(engine: Engine, camera_id: Key,
                       kind: Kind) -> Calibration | None:
    with Session(engine, expire_on_commit=False) as session:
        return session.exec(select(Calibration).where(
            Calibration.camera_id == camera_id, Calibration.kind == kind,
            Calibration.active.is_(True))).first()


@validated
def get_calibration(engine: Engine, calibration_id: RowId) -> Calibration | None:
    with Session(engine, expire_on_commit=False) as session:
        return session.get(Calibration, calibration_id)


@validated
def list_calibrations(engine: Engine, camera_id: Key | None = None,
                      kind: Kind | None = None) -> list[Calibration]:
    """Calibrations, newest first, optionally of one camera and/or kind."""
    query = select(Calibration)
    if camera_id is not None:
        query = query.where(Calibration.camera_id == camera_id)
    if kind is not None:
        query = query.where(Calibration.kind == kind)
    with Session(engine, expire_on_commit=False) as session:
        return list(session.exec(query.order_by(Calibration.created_at.desc(),
                                                Calibration.id.desc())))
