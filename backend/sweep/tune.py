"""``lightwell tune``: a mode's parameters searched with Ray Tune and Optuna over a matrix.

Each trial runs the matrix's runs in turn with the trial's parameters and reports the worst
score so far (:mod:`lightwell.backend.sweep.objective`) after every run, so ASHA stops trials that
are
already clearly worse than the others after a few runs. The best parameters are then checked
against the defaults on held-out seeds (the matrix's seeds shifted by ``HELD_OUT_SEED``), and
written as a rig file that ``lightwell serve --rig`` accepts.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lightwell.backend.evaluate.matrix import Matrix
from lightwell.backend.evaluate.runner import RunSpec, evaluate_run
from lightwell.backend.sweep import ray_env
from lightwell.backend.sweep.objective import run_score
from lightwell.backend.sweep.space import Range, search_space
from lightwell.hardware.sim.scenarios import get_scenario

HELD_OUT_SEED = 1000
REFUSED_SCORE = 1e12  # a trial whose parameters the mode's Params model refuses


@dataclass(frozen=True)
class TuneResult:
    mode: str
    best_params: dict[str, Any]
    tuned_score: float
    default_score: float
    """Both on the held-out seeds: worst score over the matrix's runs, lower is better."""
    trials: int


def _seconds(spec: RunSpec) -> float:
    return spec.seconds or get_scenario(spec.scenario).seconds


def worst_score(specs: list[RunSpec], params: dict[str, Any]) -> float:
    worst = 0.0
    for spec in specs:
        run = spec.model_copy(update={"params": {**spec.params, **params}})
        worst = max(worst, run_score(evaluate_run(run), _seconds(run)))
    return worst


def mode_specs(matrix: Matrix, mode: str, seed_offset: int = 0) -> list[RunSpec]:
    specs = [s for s in matrix.specs() if s.mode == mode]
    if not specs:
        raise ValueError(f"--mode: the matrix '{matrix.name}' has no runs of {mode!r}")
    return [s.model_copy(update={"seed": s.seed + seed_offset}) for s in specs]


def tune_mode(matrix: Matrix, mode: str, trials: int, *, address: str | None = None,
              workers: int | None = None, overrides: dict[str, Range] | None = None,
              only: list[str] | None = None) -> TuneResult:
    from lightwell.controllers import registry

    ray_env.init(address, workers)
    tune = ray_env.require("ray.tune")
    optuna_search = ray_env.require("ray.tune.search.optuna").OptunaSearch
    asha = ray_env.require("ray.tune.schedulers").ASHAScheduler

    params_model = registry.get(mode).Params
    space = search_space(params_model, overrides, only)
    if not space:
        raise ValueError(f"--mode: {mode} has no parameter with both bounds to search")
    specs = mode_specs(matrix, mode)

    def trainable(config: dict[str, Any]) -> None:
        try:  # fields searched one by one may combine into parameters the model refuses
            params_model.model_validate(config)
        except ValueError:
            tune.report({"worst": REFUSED_SCORE})
            return
        worst = 0.0
        for spec in specs:
            run = spec.model_copy(update={"params": {**spec.params, **config}})
            worst = max(worst, run_score(evaluate_run(run), _seconds(run)))
            tune.report({"worst": worst})

    with tempfile.TemporaryDirectory(prefix="lightwell-tune-") as storage:
        tuner = tune.Tuner(
            tune.with_resources(trainable, {"cpu": 1}),
            param_space=space,
            tune_config=tune.TuneConfig(
                metric="worst", mode="min", num_samples=trials,
                search_alg=optuna_search(seed=0),
                scheduler=asha(max_t=len(specs), grace_period=1, reduction_factor=2)),
            run_config=tune.RunConfig(storage_path=storage, name="tune", verbose=0))
        grid = tuner.fit()
        best = grid.get_best_result(metric="worst", mode="min", scope="last")
        best_params = {k: v for k, v in (best.config or {}).items() if k in space}
    params_model.model_validate(best_params)  # what a rig file will have to pass
    held_out = mode_specs(matrix, mode, HELD_OUT_SEED)
    return TuneResult(mode, best_params, worst_score(held_out, best_params),
                      worst_score(held_out, {}), trials)


def write_rig(result: TuneResult, path: Path) -> Path:
    """The embedded simulated rig with the tuned parameters as its ``[control]`` (a rig file
    for ``lightwell serve --rig``; for real hardware copy the ``[control]`` tables)."""
    lines = [
        f'name = "tuned-{result.mode}"',
        f"# lightwell tune: worst score on held-out seeds {result.tuned_score:.1f} "
        f"(defaults {result.default_score:.1f}), {result.trials} trials",
        "", '[[cameras]]', 'id = "cam0"', "", '[[cameras]]', 'id = "cam1"', "",
        "[light]", 'backend = "sim"', "",
        "[control]", f'mode = "{result.mode}"', "",
        f"[control.params.{result.mode}]",
        *(f"{k} = {_toml(v)}" for k, v in sorted(result.best_params.items())),
        "", "[sim]", 'scenario = "dark-conduit"', "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    return f'"{value}"'
