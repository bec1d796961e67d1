"""Ray, imported on demand: a clear message naming the extra when it is missing."""

from __future__ import annotations

import os
from types import ModuleType

EXTRA_HINT = "pip install -e '.[sweep]'  (Ray, Ray Tune and Optuna)"


class RayMissing(RuntimeError):
    """Ray (or Ray Tune / Optuna) is not installed."""


def require(module: str = "ray") -> ModuleType:
    """``import module`` or :class:`RayMissing` naming the extra to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise RayMissing(f"{module} is not installed ({exc.name}): {EXTRA_HINT}") from None


def init(address: str | None, workers: int | None) -> ModuleType:
    """Ray connected: to ``address`` (or ``RAY_ADDRESS``) when given — an existing cluster —
    otherwise a local Ray on ``workers`` CPUs of this machine (all of them when None)."""
    ray = require("ray")
    address = address or os.environ.get("RAY_ADDRESS") or None
    if ray.is_initialized():
        return ray
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        # on loopback only: a local Ray otherwise binds the machine's first network address
        ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
                 log_to_driver=False, configure_logging=False, _node_ip_address="127.0.0.1")
    return ray
