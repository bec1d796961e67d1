"""Search ranges for tuning, read from a mode's ``Params`` model: every int or float field with
both a lower and an upper bound (``ge``/``gt`` and ``le``/``lt``) is searched within them —
log-uniformly when the range spans two decades or more of positive values — unless overridden.
Fields without both bounds, booleans, choices and lists are left at their values."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import annotated_types as at
from pydantic import BaseModel


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    integer: bool = False

    @property
    def log(self) -> bool:
        return self.low > 0 and self.high / self.low >= 100.0


def field_ranges(params: type[BaseModel]) -> dict[str, Range]:
    """The searchable fields of ``params`` and their bounds."""
    out: dict[str, Range] = {}
    for name, info in params.model_fields.items():
        if info.annotation not in (int, float):
            continue
        low = high = None
        for m in info.metadata:
            if isinstance(m, at.Ge | at.Gt):
                low = float(m.ge if isinstance(m, at.Ge) else m.gt)  # type: ignore[arg-type]
            elif isinstance(m, at.Le | at.Lt):
                high = float(m.le if isinstance(m, at.Le) else m.lt)  # type: ignore[arg-type]
        if low is None or high is None or not (math.isfinite(low) and math.isfinite(high)):
            continue
        if any(isinstance(m, at.Gt) for m in info.metadata):
            low = math.nextafter(low, math.inf) if info.annotation is float else low + 1
        if any(isinstance(m, at.Lt) for m in info.metadata):
            high = math.nextafter(high, -math.inf) if info.annotation is float else high - 1
        if low < high:
            out[name] = Range(low, high, integer=info.annotation is int)
    return out


def parse_override(text: str) -> tuple[str, Range]:
    """``name=low:high`` (as ``--range`` takes it); ValueError naming what is wrong."""
    name, sep, bounds = text.partition("=")
    lo, sep2, hi = bounds.partition(":")
    try:
        if not (sep and sep2 and name.strip()):
            raise ValueError
        low, high = float(lo), float(hi)
    except ValueError:
        raise ValueError(f"--range: expected name=low:high, got {text!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"--range {name}: need finite low < high, got {low}:{high}")
    return name.strip(), Range(low, high)


def search_space(params: type[BaseModel], overrides: dict[str, Range] | None = None,
                 only: list[str] | None = None) -> dict[str, Any]:
    """A Ray Tune ``param_space`` over the searchable fields (``only``: just these)."""
    from ray import tune

    ranges = field_ranges(params)
    for name, r in (overrides or {}).items():
        if name not in params.model_fields:
            raise ValueError(f"--range: {params.__name__} has no field {name!r}")
        field_type = params.model_fields[name].annotation
        ranges[name] = Range(r.low, r.high, integer=field_type is int)
    if only:
        unknown = [n for n in only if n not in ranges]
        if unknown:
            raise ValueError(f"--param: not searchable here: {unknown}; searchable: "
                             f"{sorted(ranges)}")
        ranges = {n: ranges[n] for n in only}
    space: dict[str, Any] = {}
    for name, r in ranges.items():
        if r.integer:
            space[name] = tune.randint(int(r.low), int(r.high) + 1)
        elif r.log:
            space[name] = tune.loguniform(r.low, r.high)
        else:
            space[name] = tune.uniform(r.low, r.high)
    return space
