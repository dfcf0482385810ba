"""What each trisphere command does once its arguments are parsed: one function per command,
each given the parsed arguments; a failure the user caused is a :class:`~app.cli.options.CliError`.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.cli.options import (
    EXPERIMENTS,
    NOT_WITH_A_NETWORK,
    CliArgumentError,
    available_cores,
    cap_jobs,
)
from app.web.addresses import (
    AddressError,
    bind_address,
    check_port,
    is_loopback,
    normalize_host,
)

if TYPE_CHECKING:
    from app.sim.requests import SetCompare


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


def _local_workers(args: argparse.Namespace) -> int | None:
    """``--workers`` of a local engine, at most the cores there are (with a note if fewer)."""
    workers: int | None = args.workers
    if args.engine == "local" and workers is not None:
        workers, note = cap_jobs(workers, available_cores())
        if note is not None:
            print(f"trisphere: note: {note.replace('--jobs', '--workers')}", file=sys.stderr)
    return workers


@contextlib.contextmanager
def _trial_errors(*bad_input: type[Exception]) -> Iterator[None]:
    """A sweep's or an evolution's errors as the CLI reports them: bad input (``bad_input``
    and ``SweepError``) one line and exit 2, nothing written; a run stopped part-way
    (``SweepFailed``: what finished is saved) one line and exit 1."""
    from experiments.sweep import SweepError, SweepFailed

    try:
        yield
    except (*bad_input, SweepError) as exc:
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except SweepFailed as exc:
        print(f"trisphere: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


def _sweep(args: argparse.Namespace) -> None:
    workers = _local_workers(args)
    from experiments.sweep import cli_names, sweep

    with _trial_errors(), cli_names():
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
    out = Path(args.out)
    print(f"results: {out / 'results.parquet'} ({len(df)} trials); summary: {out / 'summary.md'}")


def _evolve(args: argparse.Namespace) -> None:
    workers = _local_workers(args)
    from experiments.evolve import TABLE, EvolveError, evolve

    with _trial_errors(EvolveError):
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
