"""The tuning objective: the worst case, over a matrix's runs, of the reference-based metrics
(never one tuned point, never the controller's own output). Lower is better.

    score(run) = settle_ms (a run that never settles: twice its length)
               + 1000 · median exposure error in stops against the simulator's reference
               + 50 · (clipped percentage above 5 %, saturated and black each)
"""

from __future__ import annotations

from lightwell.backend.evaluate.runner import RunResult

CLIP_ALLOWANCE_PCT = 5.0


def run_score(result: RunResult, seconds: float) -> float:
    m = result.metrics
    settle = m.settle_ms if m.settled and m.settle_ms is not None else 2000.0 * seconds
    error = m.exposure_error_stops_median if m.exposure_error_stops_median is not None else 10.0
    clip = sum(max(0.0, (v or 0.0) - CLIP_ALLOWANCE_PCT) for v in (m.saturated_pct, m.black_pct))
    return float(settle + 1000.0 * error + 50.0 * clip)
