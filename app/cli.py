"""The ``trisphere`` command: launch the lab, run the paper's experiments, benchmark.

Every failure the user can cause (a bad flag, an unknown arena, a port in use, a broken model
file) ends in one line on stderr and a non-zero exit status, not a traceback.
"""

from __future__ import annotations

import argparse
import ipaddress
import sys
from collections.abc import Sequence

LOOPBACK = "127.0.0.1"
# Listed here so that `trisphere --help` stays fast (the experiments import MuJoCo and
# matplotlib); tests check it against robot.experiments.EXPERIMENTS.
EXPERIMENTS = ("fig3", "fig4a", "fig4b", "fig4c", "corner", "ablation", "all")


class CliError(Exception):
    """An error worth one line to the user."""


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 0..65535 (0 = any free port): {port}")
    return port


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1: {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive finite number: {text}")
    return value


def _angles(text: str) -> tuple[float, ...]:
    try:
        angles = tuple(float(a) for a in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of degrees: {text!r}"
        ) from None
    if not all(10 <= a <= 170 for a in angles):
        raise argparse.ArgumentTypeError(f"corner angles must lie in 10..170 deg: {text}")
    return angles


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    serve = sub.add_parser("serve", help="run the live lab in the browser")
    serve.add_argument(
        "--host",
        default=LOOPBACK,
        help="interface to listen on (default %(default)s: this machine only)",
    )
    serve.add_argument("--port", type=_port, default=8080, help="port (default %(default)s)")
    serve.add_argument("--arena", default="flat", help="arena to start in (default %(default)s)")
    serve.add_argument(
        "--wheels",
        default="friction",
        help="omni-wheel model: friction or rollers (default %(default)s)",
    )
    serve.add_argument("--open", action="store_true", help="also open the lab in a browser")
    serve.add_argument(
        "--traces",
        metavar="DIR",
        default=None,
        help="keep every recorded trace as CSV files in DIR (default: a temporary folder, "
        "removed on exit; the page's download button gives the last hour or more)",
    )

    run = sub.add_parser("run", help="run one of the paper's experiments headless")
    run.add_argument("experiment", metavar="EXPERIMENT", help=f"one of: {', '.join(EXPERIMENTS)}")
    run.add_argument("--out", required=True, help="output folder (figures, CSV, summary.md)")
    run.add_argument(
        "--jobs", type=_positive, default=1, help="worker processes (results do not depend on it)"
    )
    run.add_argument("--trials", type=_positive, default=None, help="trials per condition")
    run.add_argument(
        "--angles",
        type=_angles,
        default=None,
        help="corner angles in degrees for 'corner', comma-separated (default 60,90,120)",
    )
    run.add_argument(
        "--seconds-scale",
        type=_positive_float,
        default=1.0,
        help="multiply every simulated duration (quick looks: 0.25)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bars")

    bench = sub.add_parser(
        "bench", help="benchmark: control loop against bare mj_step, and the lab server's cost"
    )
    bench.add_argument("--json", action="store_true", help="print the figures as JSON")
    bench.add_argument(
        "--seconds",
        type=_positive_float,
        default=30.0,
        help="simulated seconds per wheel model for the loop benchmark (default %(default)s)",
    )
    bench.add_argument(
        "--lab-seconds",
        type=_positive_float,
        default=15.0,
        help="wall-clock seconds of the lab server benchmark (default %(default)s)",
    )
    return parser


def _serve(args: argparse.Namespace) -> None:
    import robot

    if args.arena not in robot.ARENAS:
        raise CliError(f"unknown arena {args.arena!r}; choose from {', '.join(robot.ARENAS)}")
    if args.wheels not in robot.WHEEL_MODELS:
        raise CliError(
            f"unknown wheel model {args.wheels!r}; choose from {', '.join(robot.WHEEL_MODELS)}"
        )
    if not _is_loopback(args.host):
        print(
            f"trisphere: warning: listening on {args.host}: anyone who can reach this machine "
            "can open and drive the lab",
            file=sys.stderr,
        )
    from app import server

    server.serve(
        host=args.host,
        port=args.port,
        arena=args.arena,
        wheels=args.wheels,
        open_browser=args.open,
        trace_dir=args.traces,
    )


def _run(args: argparse.Namespace) -> None:
    from pathlib import Path

    from robot import experiments

    kwargs = {} if args.angles is None else {"angles": args.angles}
    summary = experiments.run(
        args.experiment,
        Path(args.out),
        jobs=args.jobs,
        trials=args.trials,
        seconds_scale=args.seconds_scale,
        progress=not args.quiet,
        **kwargs,
    )
    print(f"summary: {summary}")


def _bench(args: argparse.Namespace) -> None:
    import contextlib
    import json
    import logging
    import os
    import platform

    import mujoco

    import robot
    from robot import bench as loop_bench

    loops = [loop_bench.measure(w, args.seconds) for w in robot.WHEEL_MODELS]
    logging.getLogger("viser").setLevel(logging.WARNING)
    from app import bench as lab_bench

    # viser prints its URL banner on stdout; keep stdout for the figures (JSON must parse).
    with contextlib.redirect_stdout(sys.stderr):
        labs = [lab_bench.measure(args.lab_seconds, "friction")]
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
        }
        print(json.dumps(report, indent=2))
        return
    print(f"machine: {machine}")
    print(
        "\nControl loop (sensors + controller + mapping + physics) against bare mj_step, CPU time:"
    )
    print(loop_bench.format_table(loops))
    print("\nLab server with one headless websocket client:")
    print(lab_bench.format_table(labs))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        {"serve": _serve, "run": _run, "bench": _bench}[args.command](args)
    except KeyboardInterrupt:
        return 130
    except (CliError, OSError, ValueError) as exc:
        print(f"trisphere: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
