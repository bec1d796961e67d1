"""FieldError: a refused value and the field it was given for.

Everything below the API that refuses an argument or a setting (a controller's parameters,
storage, the control state, the service) raises it: ``field`` is the dotted path of the value
(``"limit"``, ``"params.exposure_pid.kp"``), ``reason`` says why, and ``str()`` is
``"field: reason"``. The API's 422 names ``field`` as the ``loc``. It is a ``ValueError``, so
code catching those still does. It lives with the controllers, the layer every other imports.
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError


class FieldError(ValueError):
    """A bad value of ``field`` (a dotted path), refused for ``reason``."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason

    def __reduce__(self) -> tuple[Any, ...]:  # pickles (e.g. across processes) as it was made
        return type(self), (self.field, self.reason)

    @classmethod
    def from_validation(cls, exc: ValidationError, prefix: str = "") -> FieldError:
        """The first error of ``exc``: its location (under ``prefix``) and pydantic's message."""
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        field = f"{prefix}.{where}" if prefix and where else (prefix or where)
        return cls(field, err["msg"])
