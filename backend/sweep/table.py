"""The per-run table of a sweep: one CSV row per run (the run's scalar metrics), errors too."""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Sequence
from pathlib import Path

from lightwell.backend.evaluate.results import RunMetrics, to_jsonable
from lightwell.backend.sweep.outcome import Outcome

METRIC_COLUMNS = tuple(f.name for f in dataclasses.fields(RunMetrics) if f.name != "segments")
COLUMNS = ("scenario", "mode", "variant", "seed", "elapsed_s", "error", *METRIC_COLUMNS)


def row(outcome: Outcome) -> dict[str, object]:
    label = outcome.label.split("/")
    out: dict[str, object] = dict.fromkeys(COLUMNS, "")
    out.update(scenario=label[0], mode=label[1], variant=label[2],
               seed=label[3].removeprefix("seed"), error=outcome.error or "")
    if outcome.result is not None:
        metrics = to_jsonable(outcome.result.metrics)
        out.update({c: "" if metrics[c] is None else metrics[c] for c in METRIC_COLUMNS})
        out["elapsed_s"] = round(outcome.result.elapsed_s, 3)
    return out


def write_csv(outcomes: Sequence[Outcome], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for outcome in outcomes:
            writer.writerow(row(outcome))
    return path
