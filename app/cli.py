"""The ``trisphere`` command: launch the lab, run the paper's experiments, benchmark.

Every failure the user can cause (a bad flag, an unknown arena, a port in use, a broken model
file) ends in one line on stderr and a non-zero exit status, not a traceback: 2 for a bad
argument (an unknown arena or experiment, a value out of range), including a --host that does
not resolve or cannot be bound here, 1 otherwise (a run that fails part-way).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.web.addresses import (
    AddressError,
    bind_address,
    check_host_name,
    check_port,
    is_loopback,
    normalize_host,
)
from app.web.gate.limits import MAX_CONNECTIONS

if TYPE_CHECKING:
    from app.sim.requests import SetCompare

LOOPBACK = "127.0.0.1"
# Listed here so that `trisphere --help` stays fast (the experiments import MuJoCo and
# matplotlib); tests check them against the experiments package.
EXPERIMENTS = (
    "fig3", "fig4a", "fig4b", "fig4c", "corner", "avoidance", "ablation", "memory", "damage",
    "evolve",
    "all",
)  # fmt: skip
WHEELS = ("friction", "rollers")
"""Wheel models (robot.WHEEL_MODELS)."""
MECHANICS = ("lab", "paper")
"""Mechanics (robot.MECHANICS)."""
NOT_WITH_A_NETWORK = ("ablation", "memory", "damage", "evolve", "all")
"""Experiments a network file cannot be run in (experiments.network_file.NOT_WITH_A_FILE)."""
SECONDS_SCALE_RANGE = (0.01, 100.0)
"""Valid --seconds-scale values (experiments.SECONDS_SCALE_RANGE)."""
MAX_TRIALS = 10_000
"""Trials per condition (the corner default is 100): a bound, so that a slip such as 1e9 ends in
a message, not in a run that never finishes or runs out of memory listing its trials."""
MAX_ANGLES = 12
"""Corner angles per run: each adds a column of plots and a full set of trials."""
BENCH_SECONDS_RANGE = (1.0, 3600.0)
"""--seconds and --lab-seconds of the benchmark: the loop benchmark times whole blocks of one
simulated second, and an hour is plenty for stable figures."""


class CliError(Exception):
    """An error worth one line to the user."""


class CliArgumentError(CliError):
    """A bad combination of arguments: one line, exit status 2."""


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text[:40]!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 0..65535 (0 = any free port): {port}")
    return port


def _integer(text: str) -> int:
    """An integer, refused in the CLI's own words (not argparse's "invalid int value")."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text[:40]!r}") from None


def _positive(text: str) -> int:
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1: {value}")
    return value


def _seed(text: str) -> int:
    from app.server import MAX_SEED

    value = _integer(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be in 0..{MAX_SEED}: {value}")
    return value


def _batch_trials(text: str) -> int:
    value = _positive(text)
    if not 3 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"must be in 3..1024: {value}")
    return value


def _connections(text: str) -> int:
    value = _positive(text)
    if value > 1000:
        raise argparse.ArgumentTypeError(f"at most 1000 connections: {value}")
    return value


def _trials(text: str) -> int:
    value = _positive(text)
    if value > MAX_TRIALS:
        raise argparse.ArgumentTypeError(f"must be <= {MAX_TRIALS}: {text}")
    return value


def _number(text: str) -> float:
    """A number, refused in the CLI's own words (not argparse's "invalid float value"); the
    range is left to the caller."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None


def number_in(low: float, high: float) -> Callable[[str], float]:
    """A parser for a finite number in ``low..high``: NaN and infinities parse as floats and
    would otherwise slip past a plain comparison, or run forever."""

    def parse(text: str) -> float:
        value = _number(text)
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"must be in {low:g}..{high:g}: {text[:40]}")
        return value

    return parse


def _folder(text: str) -> str:
    """An output folder: refuses the empty string, which would silently mean the current
    folder, and an existing file, which mkdir would only report as a cryptic error later."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "an empty folder name would write into the current folder; say . if you mean that"
        )
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    return text


def _angles(text: str) -> tuple[float, ...]:
    try:
        angles = tuple(float(a) for a in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of degrees: {text!r}"
        ) from None
    if not all(10 <= a <= 170 for a in angles):
        raise argparse.ArgumentTypeError(f"corner angles must lie in 10..170 deg: {text[:60]}")
    if len(angles) > MAX_ANGLES:
        raise argparse.ArgumentTypeError(f"at most {MAX_ANGLES} corner angles, got {len(angles)}")
    # Results are keyed by the angle as printed (90 and 90.0000001 are one key).
    if len({f"{a:g}" for a in angles}) != len(angles):
        raise argparse.ArgumentTypeError(f"corner angles repeat: {text[:60]}")
    return angles


def _wheels(text: str) -> tuple[str, ...]:
    names = tuple(WHEELS) if text.strip() == "both" else tuple(t.strip() for t in text.split(","))
    for name in names:
        if name not in WHEELS:
            raise argparse.ArgumentTypeError(
                f"unknown wheel model {name[:40]!r}; choose from {', '.join(WHEELS)} or both"
            )
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"wheel models repeat: {text[:60]}")
    return names


def _mechanics(text: str) -> str:
    if text not in MECHANICS:
        raise argparse.ArgumentTypeError(
            f"unknown mechanics {text[:40]!r}; choose from {', '.join(MECHANICS)}"
        )
    return text


def _network_file(text: str) -> object:
    """A network file (``neuro.save``) read as ``neuro.load`` reads it; its one-line message
    (with the line of the mistake) otherwise."""
    import neuro

    try:
        return neuro.load(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(" ".join(str(exc).split())) from None
    except RecursionError:  # tomllib recurses into nested arrays
        raise argparse.ArgumentTypeError(f"{text}: not valid TOML (nested too deeply)") from None


COMPARE_KINDS = ("network", "no-memory", "braitenberg")
"""Controllers a second robot can run by name (neuro.KINDS); else a network file."""


def _compare_with(text: str) -> tuple[str, object, str]:
    """--compare: (kind, None, "") for a controller's name, ("file", network, its name)
    for a network file."""
    if text in COMPARE_KINDS:
        return (text, None, "")
    if not text.endswith(".toml") and not Path(text).is_file():
        raise argparse.ArgumentTypeError(
            f"unknown controller {text[:40]!r}; choose from {', '.join(COMPARE_KINDS)} "
            "or a network file (FILE.toml)"
        )
    return ("file", _network_file(text), Path(text).name)


def _one_wheel_model(text: str) -> str:
    if text not in WHEELS:
        raise argparse.ArgumentTypeError(
            f"unknown wheel model {text[:40]!r}; choose from {', '.join(WHEELS)}"
        )
    return text


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def cap_jobs(jobs: int, cores: int) -> tuple[int, str | None]:
    """``jobs`` limited to ``cores``, and the note to print when it was: more worker processes
    than cores only compete for them (and each holds a MuJoCo model in memory)."""
    if jobs <= cores:
        return jobs, None
    return cores, f"--jobs {jobs} is more than the {cores} core(s) here; using {cores}"


def _version() -> str:
    """The installed package's version (pyproject.toml is the one place it is written)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trisphere-lab")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


class _Parser(argparse.ArgumentParser):
    """argparse with errors on one line (no usage dump), exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="trisphere",
        description="Interactive lab for the neural control of a three-legged reconfigurable "
        "robot with omnidirectional wheels (Manoonpong et al., CLAWAR 2013).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_serve(sub)
    _add_replay(sub)
    _add_run(sub)
    _add_bench(sub)
    _add_sweep(sub)
    _add_evolve(sub)
    _add_render(sub)
    return parser


def _add_serve(sub: Any) -> None:
    """The ``serve`` command and its options."""
    serve = sub.add_parser("serve", help="run the live lab in the browser")
    _add_server_options(serve)
    serve.add_argument("--arena", default="flat", help="arena to start in (default %(default)s)")
    serve.add_argument(
        "--wheels",
        default="friction",
        help="omni-wheel model: friction or rollers (default %(default)s)",
    )
    serve.add_argument(
        "--mechanics",
        type=_mechanics,
        default="lab",
        help="the robot's mechanics: lab (the tuned model) or paper (legs straight up and "
        "down, no toe-in, free wheels); the page can switch it (default %(default)s)",
    )
    serve.add_argument(
        "--network",
        metavar="FILE",
        type=_network_file,
        default=None,
        help="start with this network file (neuro.save, or the page's Download network) "
        "instead of the paper's network",
    )
    serve.add_argument(
        "--compare",
        metavar="WITH",
        type=_compare_with,
        default=None,
        help="a second robot beside the first, from the same start (a translucent ghost): "
        "braitenberg, no-memory, network (the paper's) or a network file FILE.toml",
    )
    serve.add_argument(
        "--compare-wheels",
        type=_one_wheel_model,
        default=None,
        help="the second robot's wheel model (default: as --wheels); without --compare it "
        "runs the first robot's controller",
    )
    serve.add_argument(
        "--compare-mechanics",
        type=_mechanics,
        default=None,
        help="the second robot's mechanics, lab or paper (default: as --mechanics); without "
        "--compare it runs the first robot's controller",
    )
    serve.add_argument(
        "--seed",
        type=_seed,
        default=0,
        help="seed of the IR sensors' noise, 0..2**32-1: equal seeds give equal runs "
        "(default %(default)s)",
    )
    serve.add_argument(
        "--traces",
        metavar="DIR",
        type=_folder,
        default=None,
        help="keep every recorded trace part in DIR (the second robot's, when comparing, in "
        "DIR/second-robot): the rows as CSV and, for rewinding, each "
        "row's simulation state (an hour: about 66 MB of CSV, 150 MB of state with the friction "
        "wheels, 370 MB with the rollers; default: a temporary folder holding the CSV of the "
        "last 60-70 minutes and the state of the last 10-20, removed on exit; the page's "
        "download button gives that CSV)",
    )


def _allowed_host(text: str) -> str:
    try:
        return check_host_name(text, "--allow-host")
    except AddressError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--allow-host: ")) from None


def _add_server_options(command: Any) -> None:
    """Where and to whom a lab command (``serve``, ``replay``) serves the page."""
    command.add_argument(
        "--host",
        default=LOOPBACK,
        help="interface to listen on (default %(default)s: this machine only; 0.0.0.0: every "
        "interface); a name must resolve, and the address be this machine's, or nothing starts",
    )
    command.add_argument("--port", type=_port, default=8080, help="port (default %(default)s)")
    command.add_argument("--open", action="store_true", help="also open the lab in a browser")
    command.add_argument(
        "--allow-host",
        metavar="NAME",
        action="append",
        type=_allowed_host,
        default=[],
        help="also answer to pages reached under NAME, on any port (a reverse proxy's name); "
        "repeatable. Loopback names are always answered on any port, so an SSH tunnel "
        "(ssh -L 9000:localhost:8080) needs no option; the token is still required",
    )
    command.add_argument(
        "--no-token",
        action="store_true",
        help="serve without the access token (loopback hosts only): any program of any user "
        "on this machine can then drive the lab",
    )
    command.add_argument(
        "--max-connections",
        type=_connections,
        default=MAX_CONNECTIONS,
        help="browser tabs and scripts served at once (default %(default)s)",
    )


def _add_replay(sub: Any) -> None:
    """The ``replay`` command and its options."""
    replay = sub.add_parser(
        "replay",
        help="open a saved run (Parquet, from the page's Download run) in the lab: replay it, "
        "scrub it, resume from any row",
    )
    replay.add_argument("file", metavar="FILE", help="a trace saved as Parquet")
    _add_server_options(replay)


def _add_run(sub: Any) -> None:
    """The ``run`` command and its options."""
    run = sub.add_parser("run", help="run one of the paper's experiments headless")
    run.add_argument("experiment", metavar="EXPERIMENT", help=f"one of: {', '.join(EXPERIMENTS)}")
    run.add_argument(
        "--out", type=_folder, required=True, help="output folder (figures, CSV, summary.md)"
    )
    run.add_argument("--force", action="store_true", help="replace the summary already in --out")
    run.add_argument(
        "--jobs",
        type=_positive,
        default=1,
        help="worker processes, at most one per core (results do not depend on it)",
    )
    run.add_argument(
        "--trials",
        type=_trials,
        default=None,
        help=f"trials per condition (1..{MAX_TRIALS}; corner: evaluation trials, default 20; "
        "avoidance: runs, default 6; ablation: corner trials, default 20; memory: trials "
        "per cell, default 10; evolve: fitness trials per candidate and held-out trials per "
        "angle, default 9 and 10)",
    )
    run.add_argument(
        "--tuning-trials",
        type=_trials,
        default=None,
        help="tuning trials of the Braitenberg family per member (corner: per angle and wheel "
        "model, default 2; avoidance: per wheel model, default 2)",
    )
    run.add_argument(
        "--angles",
        type=_angles,
        default=None,
        help="corner angles in degrees for 'corner', comma-separated, 10..170, at most "
        f"{MAX_ANGLES} (default 45,60,90,120,150)",
    )
    run.add_argument(
        "--wheels",
        type=_wheels,
        default=None,
        help="wheel models, comma-separated, or both: corner and avoidance run each (default "
        "both), the other experiments the first (default friction)",
    )
    run.add_argument(
        "--mechanics",
        type=_mechanics,
        default="lab",
        help="the robot's mechanics: lab (the tuned model) or paper (legs straight up and "
        "down, no toe-in, free wheels); fig4c always shows both (default %(default)s)",
    )
    low, high = SECONDS_SCALE_RANGE
    run.add_argument(
        "--seconds-scale",
        type=number_in(low, high),
        default=1.0,
        help=f"multiply every simulated duration, {low:g}..{high:g} (quick looks: 0.25; below "
        "about 0.2, fig3 has too few CPG cycles to measure frequency and phase: nan)",
    )
    run.add_argument(
        "--network",
        metavar="FILE",
        type=_network_file,
        default=None,
        help="a network file (neuro.save) run wherever the experiment runs the paper's network; "
        "the baselines stay the paper's (not for ablation and all)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bars")


def _add_bench(sub: Any) -> None:
    """The ``bench`` command and its options."""
    bench = sub.add_parser(
        "bench", help="benchmark: control loop against bare mj_step, and the lab server's cost"
    )
    bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    low, high = BENCH_SECONDS_RANGE
    bench.add_argument(
        "--seconds",
        type=number_in(low, high),
        default=30.0,
        help=f"simulated seconds per wheel model for the loop benchmark, {low:g}..{high:g} "
        "(default %(default)s)",
    )
    bench.add_argument(
        "--lab-seconds",
        type=number_in(low, high),
        default=15.0,
        help=f"wall-clock seconds of the lab server benchmark, {low:g}..{high:g} "
        "(default %(default)s)",
    )
    bench.add_argument(
        "--batch-trials",
        type=_batch_trials,
        default=150,
        help="corner trials of the batched-engine benchmark (a third per controller, up to "
        "min(--seconds, 20) simulated s each), 3..1024 (default %(default)s)",
    )


def _add_sweep(sub: Any) -> None:
    """The ``sweep`` command and its options."""
    sweep = sub.add_parser(
        "sweep",
        help="seeded trials over a grid of weights, biases, controllers, wheels, mechanics "
        "and corner angles (batched; here or on a Ray cluster)",
        description="Run every trial of a grid (see docs/sweeps.md): results "
        "go to OUT/results.parquet, one row per trial; the table does not depend on the "
        "engine or the workers.",
    )
    sweep.add_argument("experiment", metavar="EXPERIMENT", help="corner or avoidance")
    sweep.add_argument(
        "--weight",
        action="append",
        metavar="SRC>TGT=V1,V2,...",
        help="a weight axis: the synapse from SRC to TGT (H1>H1: H1's self connection) takes "
        "each value, listed or as lo:hi:n; SRC>TGT,SRC>TGT=... ties synapses to one axis "
        "(H1>H1,H2>H2: both self connections); repeatable",
    )
    sweep.add_argument(
        "--bias",
        action="append",
        metavar="NEURON=V1,V2,...",
        help="a bias axis (as --weight); repeatable",
    )
    sweep.add_argument(
        "--controller",
        default=None,
        help="controllers, comma-separated: network, no-memory, braitenberg (default network; "
        "weights and biases apply to the networks, braitenberg runs once per other setting)",
    )
    sweep.add_argument(
        "--wheels", default=None, help="wheel models, comma-separated (default friction)"
    )
    sweep.add_argument(
        "--mechanics", default=None, help="lab and/or paper, comma-separated (default lab)"
    )
    sweep.add_argument(
        "--angles",
        default=None,
        help="corner angles in degrees, comma-separated, 10..170 (default 90)",
    )
    sweep.add_argument(
        "--trials", type=_positive, default=20, help="trials per grid point (default %(default)s)"
    )
    sweep.add_argument(
        "--seconds",
        default=None,
        help="trial length, simulated s (default: the experiment's, 20 for a corner trial)",
    )
    sweep.add_argument(
        "--network",
        metavar="FILE",
        default=None,
        help="a network file (neuro.save) in place of the built-in network",
    )
    sweep.add_argument(
        "--sampler",
        choices=("grid", "optuna"),
        default="grid",
        help="grid: every cell; optuna: --budget settings of the weight and bias axes' ranges "
        "chosen adaptively (TPE) on the same seeded trials (default %(default)s)",
    )
    sweep.add_argument(
        "--budget", type=_positive, default=None, help="settings an optuna sweep runs"
    )
    sweep.add_argument("--seed", type=int, default=0, help="the optuna sampler's seed (0)")
    sweep.add_argument(
        "--objective",
        default=None,
        help="the measure an optuna sweep optimises (default: corner single_turn, avoidance "
        "contacts_per_min)",
    )
    _add_sweep_running(sweep)


def _add_sweep_running(sweep: Any, what: str = "sweep") -> None:
    """How a sweep or an evolution runs: where (engine, cluster, workers), into which folder,
    how loudly."""
    sweep.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="local (this process, physics in threads) or ray (default %(default)s)",
    )
    sweep.add_argument(
        "--address",
        default=None,
        help="the Ray cluster to join: HOST:PORT of its head, or auto (default: start a local one)",
    )
    sweep.add_argument(
        "--workers",
        type=_positive,
        default=None,
        help="local: physics threads (default the cores); ray: tasks at once (default the "
        "cluster's CPUs)",
    )
    outputs = {
        "sweep": "folder of results.parquet, summary.csv/.md and figures/",
        "evolution": "folder of evolution.parquet, trials.parquet, best.toml, summary.md and "
        "figures/",
    }
    sweep.add_argument("--out", type=_folder, required=True, help=outputs[what])
    sweep.add_argument(
        "--force",
        action="store_true",
        help="replace a summary.md in --out that no sweep there made (--resume continues one)",
    )
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in --out: the trials already there are skipped"
        if what == "sweep"
        else "continue the evolution in --out after its last finished generation",
    )
    if what == "sweep":
        sweep.add_argument(
            "--yes", action="store_true", help="allow a grid of more than 20,000 trials"
        )
        sweep.add_argument(
            "--keep-traces",
            metavar="N|QUERY",
            type=_keep_traces,
            default=None,
            help="also keep, in OUT/traces/, the traces (Parquet with state: trisphere replay "
            "opens them) of the first N trials of every condition, or of the trials a query of "
            "the table chooses ('not escaped'); corner sweeps, at most 500",
        )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")


def _keep_traces(text: str) -> int | str:
    """--keep-traces: a number of trials per condition, else a query of the table."""
    return int(text) if text.strip().isdigit() else text


def _add_evolve(sub: Any) -> None:
    """The ``evolve`` command and its options (experiments.evolve)."""
    ev = sub.add_parser(
        "evolve",
        help="evolve weights and biases (CMA-ES) or a module's structure (ENS3-style) on "
        "seeded trials, here or on a Ray cluster",
        description="Evolve the network as the MRC was evolved: every individual's fitness "
        "from seeded trials (new each generation); OUT/evolution.parquet has a row per "
        "individual, OUT/best.toml is the best network. The table does not depend on the "
        "engine or the workers.",
    )
    ev.add_argument("experiment", metavar="EXPERIMENT", help="corner or avoidance")
    ev.add_argument(
        "--weight",
        action="append",
        metavar="SRC>TGT[=LO:HI]",
        help="a weight to evolve (H1>H1: H1's self connection), within LO:HI (default "
        "-10:10); repeatable; default with no --weight and no --bias: the MRC's H1>H1, H2>H2, "
        "H1>H2, H2>H1 and biases H1, H2",
    )
    ev.add_argument(
        "--bias", action="append", metavar="NEURON[=LO:HI]",
        help="a bias to evolve (default bounds -3:3); repeatable",
    )  # fmt: skip
    ev.add_argument(
        "--structure",
        action="store_true",
        help="evolve the structure of the parameters' module: ENS3-style insertion and "
        "deletion of synapses, a cost per synapse, a (mu+lambda) evolution",
    )
    ev.add_argument(
        "--neurons", action="store_true", help="with --structure: also insert and delete neurons"
    )
    ev.add_argument(
        "--generations", type=_positive, default=10, help="generations (default %(default)s)"
    )
    ev.add_argument(
        "--population", type=_positive, default=8,
        help="individuals per generation, >= 2 (default %(default)s)",
    )  # fmt: skip
    ev.add_argument(
        "--trials", type=_positive, default=6,
        help="fitness trials per individual and generation (default %(default)s)",
    )  # fmt: skip
    ev.add_argument("--seed", type=int, default=0, help="the evolution's seed (default 0)")
    ev.add_argument(
        "--start", default="paper",
        help="paper (the paper's weights), zeroed (the MRC's recurrent weights 0) or random "
        "(default %(default)s)",
    )  # fmt: skip
    ev.add_argument("--sigma", default="2", help="CMA-ES initial step size (default 2)")
    ev.add_argument(
        "--fitness", default=None, metavar="NAME=W,...",
        help="weights of the fitness components (corner: one_turn=1,escape=0.5,time=0.25; "
        "avoidance: coverage=1,contacts=0.1,stuck=1)",
    )  # fmt: skip
    ev.add_argument(
        "--synapse-cost", default="0.01", help="fitness per synapse with --structure (0.01)"
    )
    ev.add_argument(
        "--angles", default=None,
        help="training corner angles, comma-separated (default 60,90,120)",
    )  # fmt: skip
    ev.add_argument(
        "--seconds", default=None, help="trial length, simulated s (default the experiment's)"
    )
    ev.add_argument("--wheels", default="friction", help="wheel model (default %(default)s)")
    ev.add_argument("--mechanics", default="lab", help="lab or paper (default %(default)s)")
    ev.add_argument(
        "--heldout", type=int, default=10,
        help="held-out trials per angle for the final evaluation, 0 for none (default 10)",
    )  # fmt: skip
    _add_sweep_running(ev, what="evolution")


def _add_render(sub: Any) -> None:
    """The ``render`` command and its options."""
    render = sub.add_parser(
        "render",
        help="render a saved run (a Parquet trace) to a video, headless",
        description="Draw a recorded run with MuJoCo's offscreen renderer (EGL or OSMesa), "
        "with the IR rays and the body's trail, and write it as H.264 video (robot.render).",
    )
    render.add_argument("file", metavar="FILE", help="a trace with state (robot.Trace.to_parquet)")
    render.add_argument("--out", required=True, help="the video: .mp4, .mov or .mkv")
    render.add_argument(
        "--force", action="store_true", help="replace --out if it exists (never the run itself)"
    )
    render.add_argument(
        "--fps",
        type=_number,
        default=25.0,
        help="frames per second, 1..120 (default %(default)g: one frame per recorded row at "
        "--speed 1)",
    )
    render.add_argument(
        "--width", type=_integer, default=1280, help="even, px (default %(default)s)"
    )
    render.add_argument(
        "--height", type=_integer, default=720, help="even, px (default %(default)s)"
    )
    render.add_argument(
        "--camera",
        default="follow",
        help="follow (tracks the robot), top (the whole path from above) or side (the whole "
        "path from its -y side) (default %(default)s)",
    )
    render.add_argument("--azimuth", type=_number, default=None, help="camera bearing, deg")
    render.add_argument("--elevation", type=_number, default=None, help="camera elevation, deg")
    render.add_argument("--distance", type=_number, default=None, help="camera distance, m")
    render.add_argument("--start", type=_number, default=None, help="first simulated second shown")
    render.add_argument("--end", type=_number, default=None, help="last simulated second shown")
    render.add_argument(
        "--speed",
        type=_number,
        default=1.0,
        help="playback speed, 0.01..100 (0.25: slow motion; default %(default)g)",
    )
    render.add_argument("--run", type=_integer, default=None, help="run number (default the last)")
    render.add_argument("--no-rays", action="store_true", help="leave out the IR rays")
    render.add_argument("--no-trail", action="store_true", help="leave out the trail")
    render.add_argument("--no-label", action="store_true", help="leave out the time and mode")
    render.add_argument("--quiet", action="store_true", help="no progress bar")


def _compare_request(args: argparse.Namespace) -> SetCompare | None:
    """The second robot of ``serve`` (an ``app.sim.requests.SetCompare``), or None."""
    if args.compare is None and args.compare_wheels is None and args.compare_mechanics is None:
        return None
    from app.sim.requests import SetCompare

    if args.compare is not None:
        kind, network, source = args.compare
    elif args.network is not None:  # another wheel model or mechanics for the same network
        kind, network = "file", args.network
        source = str(getattr(network, "name", "--network"))
    else:
        kind, network, source = "network", None, ""
    return SetCompare(kind, args.compare_wheels, args.compare_mechanics, network, source)


def _server_options(args: argparse.Namespace) -> dict[str, Any]:
    """The server keywords of ``app.server.serve`` from the shared options, checked before
    anything starts (viser answers an address it cannot bind by trying the next thousand
    ports and then waiting forever, and a name may hang in the resolver), with a warning for
    what opens the lab to others."""
    address = bind_address(args.host)
    check_port(address, args.port)
    name = normalize_host(args.host)
    if args.no_token:
        if not is_loopback(address):
            raise AddressError(
                f"--no-token is allowed only on a loopback host, not on {name}: anyone who "
                "can reach the address could drive the lab"
            )
        print(
            "trisphere: warning: serving without an access token: any program on this "
            "machine can open and drive the lab",
            file=sys.stderr,
        )
    if not is_loopback(address):
        shown = address if address == name else f"{name} ({address})"
        print(
            f"trisphere: warning: listening on {shown}: anyone who can reach this machine "
            "can open and drive the lab",
            file=sys.stderr,
        )
    for allowed in args.allow_host:
        print(
            f"trisphere: note: also answering to pages reached as {allowed} (any port); "
            "they still need the token",
            file=sys.stderr,
        )
    # The server checks the name again and binds the address it finds; it keeps the user's
    # name for the URL it prints.
    return {
        "host": name,
        "port": args.port,
        "open_browser": args.open,
        "require_token": not args.no_token,
        "max_connections": args.max_connections,
        "allow_hosts": tuple(args.allow_host),
    }


def _serve(args: argparse.Namespace) -> None:
    import robot

    if args.arena not in robot.ARENAS:
        raise CliArgumentError(
            f"--arena: unknown arena {args.arena!r}; choose from {', '.join(robot.ARENAS)}"
        )
    if args.wheels not in robot.WHEEL_MODELS:
        raise CliArgumentError(
            f"--wheels: unknown wheel model {args.wheels!r}; choose from "
            f"{', '.join(robot.WHEEL_MODELS)}"
        )
    options = _server_options(args)
    from app import server

    server.serve(
        arena=args.arena,
        wheels=args.wheels,
        mechanics=args.mechanics,
        network=args.network,
        compare=_compare_request(args),
        trace_dir=args.traces,
        seed=args.seed,
        **options,
    )


def _replay(args: argparse.Namespace) -> None:
    """The lab, built for a saved run's model and showing it; a file it cannot replay is one
    line and exit status 2, before anything is served."""
    options = _server_options(args)
    from app import server
    from app.sim import replay
    from app.sim.state import SimSettings

    name = Path(args.file).name
    try:
        trace = replay.read_run(args.file)
        _, settings, controller = replay.simulation_for(
            trace, name, SimSettings(), server.default_simulation, server.default_controller
        )
    except replay.ReplayError as exc:
        raise CliArgumentError(str(exc)) from None
    server.serve(
        arena=settings.arena,
        wheels=settings.wheels,
        mechanics=settings.mechanics,
        network=controller,
        replay=(trace, name),
        **options,
    )


def _run(args: argparse.Namespace) -> None:
    if args.experiment not in EXPERIMENTS:
        raise CliArgumentError(
            f"unknown experiment {args.experiment[:40]!r}; choose from {', '.join(EXPERIMENTS)}"
        )
    jobs, note = cap_jobs(args.jobs, available_cores())
    if note is not None:
        print(f"trisphere: note: {note}", file=sys.stderr)
    import experiments

    try:  # before anything runs: the folder's summary is the user's until --force
        experiments.check_out(args.experiment, args.out, args.force)
    except FileExistsError as exc:
        raise CliArgumentError(str(exc)) from None
    kwargs = {} if args.angles is None else {"angles": args.angles}
    if args.network is not None:
        if args.experiment in NOT_WITH_A_NETWORK:
            raise CliArgumentError(
                f"--network cannot be used with {args.experiment}: the ablation removes "
                "modules from the paper's network"
            )
        import neuro

        kwargs["network"] = neuro.files.dumps(args.network)
    result = experiments.run(
        args.experiment,
        jobs=jobs,
        trials=args.trials,
        seconds_scale=args.seconds_scale,
        progress=not args.quiet,
        wheels=args.wheels,
        mechanics=args.mechanics,
        tuning_trials=args.tuning_trials,
        **kwargs,
    )
    print(f"summary: {experiments.write(result, Path(args.out), force=args.force)}")


def _bench(args: argparse.Namespace) -> None:
    import contextlib
    import json
    import logging
    import platform

    import mujoco

    import robot
    from robot import bench as loop_bench

    loops = [loop_bench.measure(w, args.seconds) for w in robot.WHEEL_MODELS]
    batched = loop_bench.measure_batch(args.batch_trials, min(args.seconds, 20.0))
    from experiments import evolve as evolve_module  # noqa: F401 (the package binds the function)

    evolved = sys.modules["experiments.evolve"].bench(seconds=min(args.seconds, 20.0))
    logging.getLogger("viser").setLevel(logging.WARNING)
    from app.testing import lab_bench

    # viser prints its URL banner on stdout; keep stdout for the figures (JSON must parse).
    with contextlib.redirect_stdout(sys.stderr):
        labs = lab_bench.measure_all(args.lab_seconds, "friction")
    machine = {
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
    }
    if args.json:
        report = {
            "machine": machine,
            "loop": [r.as_dict() for r in loops],
            "lab": [r.as_dict() for r in labs],
            "batch": batched.as_dict(),
            "evolve": evolved,
        }
        print(json.dumps(report, indent=2))
        return
    print(f"machine: {machine}")
    print(
        "\nControl loop (sensors + controller + mapping + physics) against bare mj_step, CPU time:"
    )
    print(loop_bench.format_table(loops))
    print("\nLab server with 1 and 10 headless websocket clients:")
    print(lab_bench.format_table(labs))
    print(
        "\nBatched corner trials (robot.batch: one model, N MjData, physics in threads) against "
        "bare mj_step on copies of the same trials:"
    )
    print(loop_bench.format_batch(batched))
    print(
        f"\nEvolution (CMA-ES, {evolved['evaluations']} individuals x "
        f"{evolved['trials_per_evaluation']} corner trials): {evolved['evaluations_per_s']:.2f} "
        f"evaluations/s, {evolved['parallel_ratio']:.3f} of bare mj_step in the same threads"
    )


def _sweep(args: argparse.Namespace) -> None:
    workers = args.workers
    if args.engine == "local" and workers is not None:
        workers, note = cap_jobs(workers, available_cores())
        if note is not None:
            print(f"trisphere: note: {note.replace('--jobs', '--workers')}", file=sys.stderr)
    from experiments.sweep import SweepError, SweepFailed, cli_names, sweep

    try:
        with cli_names():
            df = sweep(
                args.experiment,
                weights=args.weight,
                biases=args.bias,
                controllers=args.controller,
                wheels=args.wheels,
                mechanics=args.mechanics,
                angles=args.angles,
                trials=args.trials,
                seconds=args.seconds,
                network=args.network,
                engine=args.engine,
                address=args.address,
                workers=workers,
                out=args.out,
                resume=args.resume,
                force=args.force,
                yes=args.yes,
                progress=not args.quiet,
                keep_traces=args.keep_traces,
                **(
                    {
                        "sampler": "optuna",
                        "budget": args.budget,
                        "seed": args.seed,
                        "objective": args.objective,
                    }
                    if args.sampler == "optuna"
                    else {"budget": args.budget, "objective": args.objective}
                ),  # fmt: skip
            )
    except SweepError as exc:  # bad input: one line, exit 2, nothing written
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except SweepFailed as exc:  # stopped part-way: what finished is saved
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    out = Path(args.out)
    print(f"results: {out / 'results.parquet'} ({len(df)} trials); summary: {out / 'summary.md'}")


def _evolve(args: argparse.Namespace) -> None:
    workers = args.workers
    if args.engine == "local" and workers is not None:
        workers, note = cap_jobs(workers, available_cores())
        if note is not None:
            print(f"trisphere: note: {note.replace('--jobs', '--workers')}", file=sys.stderr)
    from experiments.evolve import TABLE, EvolveError, evolve
    from experiments.sweep import SweepError, SweepFailed

    try:
        df = evolve(
            args.experiment,
            weights=args.weight,
            biases=args.bias,
            structure=args.structure,
            neurons=args.neurons,
            generations=args.generations,
            population=args.population,
            trials=args.trials,
            seed=args.seed,
            start=args.start,
            sigma=args.sigma,
            angles=args.angles,
            seconds=args.seconds,
            wheels=args.wheels,
            mechanics=args.mechanics,
            fitness=args.fitness,
            synapse_cost=args.synapse_cost,
            heldout=args.heldout,
            engine=args.engine,
            address=args.address,
            workers=workers,
            out=args.out,
            resume=args.resume,
            progress=not args.quiet,
        )
    except (EvolveError, SweepError) as exc:  # bad input: one line, exit 2, nothing written
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except SweepFailed as exc:  # stopped part-way: the finished generations are saved
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    out = Path(args.out)
    print(
        f"evolution: {out / TABLE} ({len(df)} individuals); best: {out / 'best.toml'}; "
        f"summary: {out / 'summary.md'}"
    )


def _render(args: argparse.Namespace) -> None:
    from robot import render

    try:
        done = render.render_file(
            args.file,
            args.out,
            fps=args.fps,
            width=args.width,
            height=args.height,
            camera=args.camera,
            azimuth=args.azimuth,
            elevation=args.elevation,
            distance=args.distance,
            start=args.start,
            end=args.end,
            speed=args.speed,
            rays=not args.no_rays,
            trail=not args.no_trail,
            label=not args.no_label,
            run=args.run,
            progress=not args.quiet,
            force=args.force,
        )
    except render.RenderError as exc:  # bad input or no OpenGL: one line, exit 2, nothing written
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(
        f"video: {done.path} ({done.frames} frames, {done.width}x{done.height}, "
        f"{done.seconds:.2f} s at {done.fps:g} fps; {done.frames_per_s:.1f} frames/s with "
        f"{done.backend.upper()})"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        commands = {
            "serve": _serve,
            "replay": _replay,
            "run": _run,
            "bench": _bench,
            "sweep": _sweep,
            "evolve": _evolve,
            "render": _render,
        }
        commands[args.command](args)
    except KeyboardInterrupt:
        return 130
    except (AddressError, CliArgumentError) as exc:
        print(f"trisphere: error: {exc}", file=sys.stderr)
        return 2
    except (CliError, OSError, ValueError) as exc:
        print(f"trisphere: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
