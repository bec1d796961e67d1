"""Runs: start (one at a time), stop, list, get, the one running now."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal, get_args

from pydantic import Field
from sqlalchemy import Engine, func
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, select

from lightwell.backend.storage.arguments import (
    JsonObject,
    Key,
    Limit,
    Offset,
    OneOf,
    RowId,
    Text,
    validated,
)
from lightwell.backend.storage.db import for_writing
from lightwell.backend.storage.errors import NotFoundError, RunConflictError
from lightwell.backend.storage.models import Run, utcnow

EndStatus = Literal["completed", "aborted"]
END_STATUSES: tuple[str, ...] = get_args(EndStatus)
Status = Annotated[str, OneOf(EndStatus)]
#: A run's target brightness as stored: any brightness B (the control state bounds the target).
StoredTarget = Annotated[float, Field(ge=0.0, le=255.0)]


@validated
def start_run(engine: Engine, name: Text, mode: Key, target: StoredTarget | None,
              rig_config: JsonObject, controller_config: JsonObject) -> Run:
    """Record a new running run. Raises :class:`RunConflictError` when one is running already.

    The database enforces "one running run" with a partial unique index, so two processes
    racing to start cannot both succeed.
    """
    running = current_run(engine)
    if running is not None:
        raise RunConflictError(f"run {running.id} ({running.name!r}) is running; stop it "
                               "before starting another")
    with Session(engine, expire_on_commit=False) as session:
        run = Run(name=name, mode=mode, target_brightness=target, status="running",
                  rig_config=rig_config, controller_config=controller_config)
        session.add(run)
        try:
            session.commit()
        except IntegrityError as exc:
            session.rollback()
            raise RunConflictError("another run was started at the same moment") from exc
        session.refresh(run)
        return run


@validated
def stop_run(engine: Engine, run_id: RowId, status: Status = "completed",
             ended_at: datetime | None = None) -> Run:
    """End a running run as ``completed`` (or ``aborted``)."""
    with Session(for_writing(engine), expire_on_commit=False) as session:
        run = session.get(Run, run_id)
        if run is None:
            raise NotFoundError(f"run {run_id} does not exist")
        if run.status != "running":
            raise RunConflictError(f"run {run_id} is not running (it is {run.status})")
        run.status = status
        run.ended_at = ended_at or utcnow()
        session.add(run)
        session.commit()
        session.refresh(run)
        return run


@validated
def get_run(engine: Engine, run_id: RowId) -> Run | None:
    with Session(engine, expire_on_commit=False) as session:
        return session.get(Run, run_id)


def current_run(engine: Engine) -> Run | None:
    """The running run, if any (samples are tagged with its id)."""
    with Session(engine, expire_on_commit=False) as session:
        return session.exec(select(Run).where(Run.status == "running")).first()


@validated
def list_runs(engine: Engine, limit: Limit = 100, offset: Offset = 0) -> list[Run]:
    """Runs, newest first."""
    with Session(engine, expire_on_commit=False) as session:
        query = select(Run).order_by(Run.started_at.desc(), Run.id.desc())
        return list(session.exec(query.limit(limit).offset(offset)))


def count_runs(engine: Engine) -> int:
    with Session(engine) as session:
        return int(session.exec(select(func.count()).select_from(Run)).one())
