"""What one sweep task gives back: the run's result, or the error it died of."""

from __future__ import annotations

import traceback
from dataclasses import dataclass

from lightwell.backend.evaluate.runner import RunResult, RunSpec, evaluate_run


@dataclass(frozen=True)
class Outcome:
    index: int
    label: str
    result: RunResult | None
    error: str | None = None


def run_one(index: int, spec: RunSpec) -> Outcome:
    """One run as a pure function of its spec; an exception becomes the outcome's error (a run
    that fails is reported and does not stop the sweep)."""
    try:
        return Outcome(index, spec.label, evaluate_run(spec))
    except Exception as exc:  # any failure of one run is that run's result
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return Outcome(index, spec.label, None, last)
