"""The worker process's entry point: its CPU priority first, then the heavy imports.

``spawn`` imports the target's module before calling it; the control loop's module pulls in
numpy, OpenCV, SciPy, pydantic and every controller (seconds of CPU on a loaded 2-core
machine). This module imports only :mod:`lightwell.backend.worker.priority`, so the worker starts
up at
its own priority, not at the API's.
"""

from __future__ import annotations

from typing import Any


def worker_entry(*args: Any) -> None:
    """Raise the priority, then run :func:`lightwell.backend.worker.process.worker_main` with
    ``args``."""
    from lightwell.backend.worker.priority import raise_priority

    priority = raise_priority()
    from lightwell.backend.worker.process import worker_main

    worker_main(*args, priority=priority)
