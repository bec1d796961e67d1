"""Sweep scaling on Ray: runs per minute with 1 and 2 local workers, and the overhead per task
against the same runs in sequence in this process (measured in the same benchmark)."""

from __future__ import annotations

import os
import time

from lightwell.backend.bench.registry import BenchResult, benchmark


@benchmark("sweep-scaling", target="overhead per task <= 10 % of the sequential run")
def bench_sweep_scaling() -> BenchResult:
    from lightwell.backend.evaluate.matrix import run_matrix
    from lightwell.backend.evaluate.runner import RunSpec
    from lightwell.backend.sweep import ray_env
    from lightwell.backend.sweep.sweep import sweep

    ray = ray_env.require("ray")
    n = int(os.environ.get("LIGHTWELL_BENCH_RUNS", "8"))
    specs = [RunSpec(scenario="light-switch", mode="pid-consensus", seed=i, cameras=2,
                     resolution=(200, 138), seconds=4.0) for i in range(n)]
    started = time.perf_counter()
    run_matrix(specs)
    sequential_s = time.perf_counter() - started
    per_worker: dict[int, float] = {}
    for workers in (1, 2):
        ray_env.init(None, workers)
        sweep(specs[:1], workers=workers, progress=False)  # start-up and imports: not counted
        started = time.perf_counter()
        outcomes = sweep(specs, workers=workers, progress=False)
        per_worker[workers] = time.perf_counter() - started
        ray.shutdown()
        assert all(o.result is not None for o in outcomes), [o.error for o in outcomes]
    overhead_pct = (per_worker[1] - sequential_s) / sequential_s * 100.0
    return BenchResult(
        median_ms=per_worker[2] / n * 1e3, reference_median_ms=sequential_s / n * 1e3,
        extra={"runs": n, "runs_per_min_sequential": round(n / sequential_s * 60, 1),
               "runs_per_min_1_worker": round(n / per_worker[1] * 60, 1),
               "runs_per_min_2_workers": round(n / per_worker[2] * 60, 1),
               "overhead_per_task_pct": round(overhead_pct, 1),
               "load_avg_1min": round(os.getloadavg()[0], 2)})
