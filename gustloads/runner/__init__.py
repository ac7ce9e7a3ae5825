"""The runner: owns the path from a deck's cases to the results file.

Modules, from the bottom up:

- :mod:`~gustloads.runner.plan`: jobs, the cases that share frequency responses;
- :mod:`~gustloads.runner.models`: :func:`load_model`, cached per process;
- :mod:`~gustloads.runner.methods`: the state-space methods' rational fit, a case's state space;
- :mod:`~gustloads.runner.solve_job`: :func:`run_job`, one job whatever its method
  (the only place a case is solved: the CLI, plots and exports all go through it);
- :mod:`~gustloads.runner.executors`: serial, process and dask executors, one map protocol;
- :mod:`~gustloads.runner.pipeline`: :func:`run_cases`, :func:`run_deck`, :func:`validate_deck`.
"""

from gustloads.jobs import OPEN_LOOP
from gustloads.runner.executors import (
    DASK_LOCAL_CONFIG,
    FAULT_KILL_ENV,
    DaskExecutor,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
)
from gustloads.runner.methods import RUNNER_RFA, case_state_space, rational_fit
from gustloads.runner.models import describe_model, load_model, model_info
from gustloads.runner.pipeline import (
    RunInterrupted,
    RunSummary,
    Validation,
    export_state_space,
    run_cases,
    run_deck,
    validate_deck,
)
from gustloads.runner.plan import Job, plan
from gustloads.runner.solve_job import run_job

__all__ = [
    "DASK_LOCAL_CONFIG", "FAULT_KILL_ENV", "OPEN_LOOP", "RUNNER_RFA", "DaskExecutor", "Executor",
    "Job", "ProcessExecutor", "RunInterrupted", "RunSummary", "SerialExecutor", "Validation",
    "case_state_space", "describe_model", "export_state_space", "load_model", "make_executor",
    "model_info", "plan", "rational_fit", "run_cases", "run_deck", "run_job", "validate_deck",
]
