"""Runs: start/stop a named run, the recent runs, and a review of one stored run's curves
(read from the database, not from the live buffers)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import viser

from backend import storage
from backend.service import Service
from frontend._common import TIME_SCALES, colour, line, resample, x_series
from frontend.markup import md_text

RECENT = 10
REVIEW_LIMIT = 20000


def runs_markdown(runs: Sequence[storage.Run]) -> str:
    if not runs:
        return "*no runs recorded yet*"
    rows = ["| id | name | mode | status | started |", "|---|---|---|---|---|"]
    for r in runs:
        started = r.started_at.strftime("%m-%d %H:%M:%S") if r.started_at else "—"
        rows.append(f"| {r.id} | {md_text(r.name)} | {md_text(r.mode)} | {md_text(r.status)} "
                    f"| {started} |")
    return "\n".join(rows)


Arrays = tuple[np.ndarray, ...]


def review_arrays(camera_rows: list[dict], light_rows: list[dict],
                  camera_ids: Sequence[str]) -> tuple[Arrays, Arrays]:
    """Brightness per camera and duty/power of a stored run, against seconds since its start."""
    std = [r for r in camera_rows if r.get("standard", True)]
    t0 = min([r["t_s"] for r in std] + [r["t_s"] for r in light_rows] or [0.0])
    x = np.unique(np.round([r["t_s"] - t0 for r in std], 3)) if std else np.zeros(1)
    cams = []
    for cam in camera_ids:
        rows = [r for r in std if r["camera_id"] == cam]
        cams.append(resample([r["t_s"] for r in rows], [r["brightness"] for r in rows], t0, x))
    lt = np.asarray([r["t_s"] - t0 for r in light_rows]) if light_rows else np.zeros(1)
    duty = np.asarray([r["duty"] for r in light_rows] or [0.0], np.float64)
    power = resample([r["t_s"] for r in light_rows],
                     [np.nan if r["power_w"] is None else r["power_w"] for r in light_rows],
                     t0, lt)
    return (x, *cams), (lt, duty, power)


class RunsPanel:
    def __init__(self, server: viser.ViserServer, service: Service,
                 notify: Callable[[viser.ClientHandle | None, str, str], None]) -> None:
        self.service, self.notify = service, notify
        gui, cams = server.gui, service.rig.camera_ids
        self.name = gui.add_text("Run name", "run")
        self.start = gui.add_button("Start run", color="green")
        self.stop = gui.add_button("Stop run", color="red")
        self.recent = gui.add_markdown("*no runs recorded yet*")
        with gui.add_folder("Review a stored run"):
            self.pick = gui.add_dropdown("Run", ("—",), initial_value="—")
            self.load = gui.add_button("Load curves")
            self.review_info = gui.add_markdown("")
            zero = np.zeros(1)
            self.review_b = gui.add_uplot(
                (zero, *[zero] * len(cams)),
                (x_series("t since start (s)"),
                 *[line(c, colour(i)) for i, c in enumerate(cams)]),
                title="Stored brightness", aspect=2.0, scales=TIME_SCALES)
            self.review_l = gui.add_uplot(
                (zero, zero, zero),
                (x_series("t since start (s)"), line("duty", "#e6a700", scale="duty"),
                 line("power (W)", "#d62728", scale="W")),
                title="Stored duty and power", aspect=2.2, scales=TIME_SCALES,
                axes=({}, {"scale": "duty"}, {"scale": "W", "side": 1, "grid": {"show": False}}))
        self.start.on_click(self._start)
        self.stop.on_click(self._stop)
        self.load.on_click(self._load)
        self.refresh()

    def _start(self, event: viser.GuiEvent) -> None:
        try:
            self.service.start_run(self.name.value.strip() or "run")
        except (ValueError, storage.StorageError) as exc:
            self.notify(event.client, "Run not started", str(exc))
        # (the run-start event has every dashboard refresh its list)

    def _stop(self, event: viser.GuiEvent) -> None:
        try:
            self.service.stop_run()
        except (ValueError, storage.StorageError) as exc:
            self.notify(event.client, "Run not stopped", str(exc))

    def refresh(self) -> None:
        """Re-read the recent runs (on start-up and on run start/stop events)."""
        runs = storage.list_runs(self.service.engine, limit=RECENT)
        self.recent.content = runs_markdown(runs)
        options = tuple(str(r.id) for r in runs) or ("—",)
        if tuple(self.pick.options) != options:
            keep = self.pick.value if self.pick.value in options else options[0]
            self.pick.options = options
            self.pick.value = keep

    def _load(self, event: viser.GuiEvent) -> None:
        if not self.pick.value.isdigit():
            return
        self.review(int(self.pick.value))

    def review(self, run_id: int) -> None:
        """Show run ``run_id``'s stored curves."""
        engine = self.service.engine
        cam_rows = storage.samples(engine, "camera", run_id=run_id, limit=REVIEW_LIMIT)
        light_rows = storage.samples(engine, "light", run_id=run_id, limit=REVIEW_LIMIT)
        brightness, light = review_arrays(cam_rows, light_rows, self.service.rig.camera_ids)
        self.review_b.data = brightness
        self.review_l.data = light
        self.review_info.content = (f"run **{run_id}**: {len(cam_rows)} camera samples, "
                                    f"{len(light_rows)} light samples")
