"""The trisphere command line: every command, its options, their ranges and help texts."""

from __future__ import annotations

import argparse
from typing import Any

from app.cli.options import (
    BENCH_SECONDS_RANGE,
    EXPERIMENTS,
    LOOPBACK,
    MAX_ANGLES,
    MAX_TRIALS,
    SECONDS_SCALE_RANGE,
    _angles,
    _batch_trials,
    _compare_with,
    _connections,
    _folder,
    _integer,
    _mechanics,
    _network_file,
    _number,
    _one_wheel_model,
    _port,
    _positive,
    _seed,
    _trials,
    _version,
    _wheels,
    number_in,
)
from app.web.addresses import (
    AddressError,
    check_host_name,
)
from app.web.gate.limits import MAX_CONNECTIONS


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
