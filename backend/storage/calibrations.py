"""Calibrations: response curves and vignette maps per camera, one active per camera and kind."""

from __future__ import annotations

from sqlalchemy import Engine, update
from sqlmodel import Session, select

from lightwell.backend.storage import _validate as v
from lightwell.backend.storage.db import for_writing
from lightwell.backend.storage.errors import NotFoundError
from lightwell.backend.storage.models import CALIBRATION_KINDS, Calibration

MAX_DATA_CHARS = 64 * 1024 * 1024


def add_calibration(engine: Engine, camera_id: str, kind: str, data: str,
                    activate: bool = False, notes: str = "") -> Calibration:
    """Store a serialised calibration; with ``activate`` it becomes the active one (atomically)."""
    v.text_field("camera_id", camera_id, max_len=64)
    v.choice("kind", kind, CALIBRATION_KINDS)
    v.text_field("data", data, max_len=MAX_DATA_CHARS)
    v.text_field("notes", notes, allow_empty=True, max_len=10_000)
    if not isinstance(activate, bool):
        raise ValueError(f"activate: expected a bool, got {activate!r}")
    with Session(for_writing(engine), expire_on_commit=False) as session:
        if activate:
            _deactivate(session, camera_id, kind)
        calibration = Calibration(camera_id=camera_id, kind=kind, data=data, notes=notes,
                                  active=activate)
        session.add(calibration)
        session.commit()
        session.refresh(calibration)
        return calibration


def activate_calibration(engine: Engine, calibration_id: int) -> Calibration:
    """Make one calibration the active one of its camera and kind, in one transaction."""
    v.integer("calibration_id", calibration_id, lo=1)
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


def active_calibration(engine: Engine, camera_id: str, kind: str) -> Calibration | None:
    v.text_field("camera_id", camera_id, max_len=64)
    v.choice("kind", kind, CALIBRATION_KINDS)
    with Session(engine, expire_on_commit=False) as session:
        return session.exec(select(Calibration).where(
            Calibration.camera_id == camera_id, Calibration.kind == kind,
            Calibration.active.is_(True))).first()


def get_calibration(engine: Engine, calibration_id: int) -> Calibration | None:
    v.integer("calibration_id", calibration_id, lo=1)
    with Session(engine, expire_on_commit=False) as session:
        return session.get(Calibration, calibration_id)


def list_calibrations(engine: Engine, camera_id: str | None = None,
                      kind: str | None = None) -> list[Calibration]:
    """Calibrations, newest first, optionally of one camera and/or kind."""
    query = select(Calibration)
    if camera_id is not None:
        v.text_field("camera_id", camera_id, max_len=64)
        query = query.where(Calibration.camera_id == camera_id)
    if kind is not None:
        v.choice("kind", kind, CALIBRATION_KINDS)
        query = query.where(Calibration.kind == kind)
    with Session(engine, expire_on_commit=False) as session:
        return list(session.exec(query.order_by(Calibration.created_at.desc(),
                                                Calibration.id.desc())))
