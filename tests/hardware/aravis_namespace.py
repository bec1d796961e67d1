"""Running an Aravis fake-camera scenario in a private network namespace, for the tests.

A scenario script (``aravis_*scenario.py``) runs under ``unshare -n`` (root) so that GigE Vision
discovery and the fake cameras stay off the machine's networks, and prints its findings as JSON
on its last line. Missing prerequisites skip the test outside CI and fail it in CI (``CI`` set).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from lightwell.hardware.base import MissingDependency

REPO = Path(__file__).resolve().parents[2]


def missing_prerequisite() -> str | None:
    """Why a namespace scenario cannot run here, or None."""
    if os.geteuid() != 0:
        return "needs root (unshare -n, ip addr add)"
    for tool in ("unshare", "ip"):
        if shutil.which(tool) is None:
            return f"needs the '{tool}' command"
    try:
        from lightwell.hardware.aravis.gi_loader import load_aravis

        load_aravis()
    except MissingDependency as exc:
        return str(exc)
    return None


def run_scenario(script: Path, timeout_s: float, what: str,
                 stderr_chars: int = 6000) -> dict[str, Any]:
    """``script``'s JSON report, run in a private network namespace; ``what`` names the
    tests in the failure raised in CI when a prerequisite is missing."""
    missing = missing_prerequisite()
    if missing:
        if os.environ.get("CI"):
            pytest.fail(f"{what} must run in CI: {missing}")
        pytest.skip(missing)
    proc = subprocess.run(["unshare", "-n", sys.executable, str(script)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout_s, check=False)
    assert proc.returncode == 0, f"scenario failed:\n{proc.stderr[-stderr_chars:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])
