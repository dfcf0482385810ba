"""Parameter sweeps (the code is in :mod:`experiments.sweep.grid`)."""

from experiments.sweep.grid import *  # noqa: F403
from experiments.sweep.grid import (  # noqa: F401
    CRASH_ENV,
    FORMAT,
    MAX_PART_BYTES,
    RAY_JOIN_TIMEOUT_S,
    CornerSweep,
    _check_engine,
    _grid_angles,
    _listed,
    _number,
    _plan,
    _ray,
    _results_there,
    _version,
    batch_size_for,
    bias_column,
    cli_names,
    experiments_available,
    plan_tasks,
    ray_session,
    run_tasks,
    weight_column,
)
