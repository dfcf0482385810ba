"""The ``trisphere`` command: launch the lab, run the paper's experiments, benchmark.

Every failure the user can cause (a bad flag, an unknown arena, a port in use, a broken model
file) ends in one line on stderr and a non-zero exit status, not a traceback: 2 for a bad
argument (an unknown arena or experiment, a value out of range), including a --host that does
not resolve or cannot be bound here, 1 otherwise (a run that fails part-way).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from app.cli.commands import _bench, _evolve, _render, _replay, _run, _serve, _sweep
from app.cli.options import CliArgumentError, CliError
from app.cli.parser import build_parser
from app.web.addresses import AddressError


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
