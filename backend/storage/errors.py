"""Storage exceptions. Bad arguments raise :class:`~lightwell.controllers.field_error.FieldError`
(a ``ValueError``) naming the argument."""

from __future__ import annotations


class StorageError(Exception):
    """Base of the storage errors (the REST layer maps the subclasses to status codes)."""


class NotFoundError(StorageError, LookupError):
    """A run or calibration id that does not exist (HTTP 404)."""


class RunConflictError(StorageError):
    """Starting a run while one is running, or stopping one that is not running (HTTP 409)."""


class IntegrityCheckError(StorageError):
    """``PRAGMA integrity_check`` reported damage when the database was opened."""


class DatabaseUnavailable(StorageError):
    """The configured database URL is invalid or its server cannot be reached (one line)."""
