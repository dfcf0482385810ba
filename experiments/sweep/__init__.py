"""Parameter sweeps: seeded trials over a grid of weights, biases, controllers, wheel models,
mechanics and corner angles, batched, on this machine or a Ray cluster, into a Parquet
dataset that a later run resumes.

A **grid** is the product of its axes: ``controllers x wheels x mechanics x angles x`` one
value per ``--weight`` axis ``x`` one value per ``--bias`` axis (a weight axis may name several
synapses, ``H1>H1,H2>H2``, that take each value together). Each point is a
**condition**; each condition runs ``trials`` trials, ``0 .. trials-1``. The weight and bias
axes apply to the network controllers; the Braitenberg baseline has neither, so it runs once
per other setting (its weight columns are empty), as the reference.

**Seeds** come from the experiment's own rule and the trial index alone: a corner trial's
seed is ``robot.metrics.trial_seed(corner_condition(controller, angle), index)``, exactly as
in ``trisphere run corner``. Every weight setting therefore meets the same starts and the
same IR noise (common random numbers: differences between cells are the weights', not the
draws'), the cell of the paper's weights *is* ``corner_trial(controller, angle, index)``
trial for trial, and the table is the same for any engine, any number of workers and any
batching. ``tests/experiments/test_sweep.py`` checks that.

**Engines.** ``local`` runs the batches (:mod:`robot.batch`) one after another in this
process, the physics in ``workers`` threads. ``ray`` sends them to a Ray cluster as tasks (a
local one when no address is given); Ray workers keep their compiled models between batches
(``robot.batch.compiled``); a task whose worker dies is retried (:data:`RAY_RETRIES`), and a
batch's rows are written once, by the driver, when its task returns, so a trial is never lost
nor counted twice. Workers report a fingerprint of their code; results from other code are
refused.

**Storage.** ``OUT/results.parquet`` is a directory of Parquet files (one per finished batch,
written atomically) that ``pandas.read_parquet`` reads as one table: one row per trial with
every parameter of its condition, its index and seed, and the experiment's measures. A resumed
sweep (``resume=True``) skips the trials that are there already. ``OUT/summary.csv`` and
``summary.md`` hold a row per condition (rates with Wilson 95 % intervals, means);
``OUT/figures/`` the heat maps (PNG and SVG) of each rate over the first two swept axes, with
the base network's values marked; ``OUT/sweep.json`` the grid.

The package, one job per module: :mod:`~experiments.sweep.syntax` (axis values and how errors
name arguments), :mod:`~experiments.sweep.runners` (the experiments a sweep runs),
:mod:`~experiments.sweep.condition` and :mod:`~experiments.sweep.grid` (a grid and its points),
:mod:`~experiments.sweep.store` (the Parquet dataset and the code's fingerprint),
:mod:`~experiments.sweep.engines` (local and Ray), :mod:`~experiments.sweep.driver` (the sweep
itself) and :mod:`~experiments.sweep.sweep_report` (summary, heat maps, output files). Their names
are all here, as ``experiments.sweep.NAME``.

Example:
    >>> import experiments
    >>> df = experiments.sweep(                                   # doctest: +SKIP
    ...     "corner", weights={"H1>H1,H2>H2": [2, 4, 5.4, 7], "H1>H2,H2>H1": [-6, -3.55, -1]},
    ...     angles=[90], trials=20, out="sweeps/mrc")
    >>> df.pivot_table("single_turn", "w:H1>H2,H2>H1", "w:H1>H1,H2>H2")  # doctest: +SKIP
"""

from experiments.sweep.condition import Condition
from experiments.sweep.driver import (
    MAX_KEPT_TRACES,
    _check_engine,
    _results_there,
    _version,
    keep_trial_traces,
    sweep,
)
from experiments.sweep.engines import (
    CRASH_ENV,
    ENGINES,
    LOCAL_BATCH,
    RAY_BATCH,
    RAY_JOIN_TIMEOUT_S,
    RAY_RETRIES,
    SweepFailed,
    _plan,
    _ray,
    batch_size_for,
    check_address,
    plan_tasks,
    ray_session,
    run_task,
    run_tasks,
)
from experiments.sweep.grid import TRIAL_LIMIT, Grid, _grid_angles, _listed, make_grid
from experiments.sweep.runners import (
    EXPERIMENTS,
    AvoidanceSweep,
    CornerSweep,
    experiments_available,
)
from experiments.sweep.store import (
    FORMAT,
    MAX_PART_BYTES,
    META_KEY,
    RESULTS,
    Store,
    code_fingerprint,
    write_table,
)
from experiments.sweep.sweep_report import (
    MAX_PANELS,
    heatmaps,
    summarize,
    summary_markdown,
    write_outputs,
)
from experiments.sweep.syntax import (
    FLAGS,
    MAX_VALUES,
    SweepError,
    _number,
    arg,
    bias_column,
    cli_names,
    parse_bias,
    parse_values,
    parse_weight,
    weight_column,
)

# Private helpers that experiments.adaptive and experiments.evolve call as ``sw._NAME``: named
# here so that they stay where those modules look them up.
_SHARED = (_check_engine, _grid_angles, _listed, _number, _plan, _ray, _results_there, _version)

__all__ = [
    "CRASH_ENV",
    "ENGINES",
    "EXPERIMENTS",
    "FLAGS",
    "FORMAT",
    "LOCAL_BATCH",
    "MAX_KEPT_TRACES",
    "MAX_PANELS",
    "MAX_PART_BYTES",
    "MAX_VALUES",
    "META_KEY",
    "RAY_BATCH",
    "RAY_JOIN_TIMEOUT_S",
    "RAY_RETRIES",
    "RESULTS",
    "TRIAL_LIMIT",
    "AvoidanceSweep",
    "Condition",
    "CornerSweep",
    "Grid",
    "Store",
    "SweepError",
    "SweepFailed",
    "arg",
    "batch_size_for",
    "bias_column",
    "check_address",
    "cli_names",
    "code_fingerprint",
    "experiments_available",
    "heatmaps",
    "keep_trial_traces",
    "make_grid",
    "parse_bias",
    "parse_values",
    "parse_weight",
    "plan_tasks",
    "ray_session",
    "run_task",
    "run_tasks",
    "summarize",
    "summary_markdown",
    "sweep",
    "weight_column",
    "write_outputs",
    "write_table",
]
