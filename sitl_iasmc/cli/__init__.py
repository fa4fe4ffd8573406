"""`sitl-iasmc`: the command line, one module per command.

Each command is a module here with `register(subparsers)`, which adds its parser and sets
`func=run` (and `stop_on_sigterm=True` if SIGTERM should end it as Ctrl-C does). Adding a command is
that module and its name in COMMANDS. What commands share is in common.py (errors, argument helpers,
loading the parameters), outputs.py (output folders, params.json) and flights.py (sim's and run's
flights, tables and summary files).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Sequence

from sitl_iasmc import __version__
from sitl_iasmc.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    AlreadyDone,
    Interrupted,
    LinkSetupError,
    OutputDirError,
)
from sitl_iasmc.params import ParamError

EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a writer whose reader left

# In the order `sitl-iasmc --help` lists them.
COMMANDS = (
    "sim",
    "sweep",
    "tune",
    "margins",
    "vehicle",
    "controller",
    "gcs",
    "param",
    "params",
    "report",
    "run",
    "stack",
    "faults",
    "probe",
    "bench",
)


class Parser(argparse.ArgumentParser):
    def parse_args(self, args=None, namespace=None):
        """As argparse's, but a flag the command does not know is reported with the command's usage."""
        ns, extra = self.parse_known_args(args, namespace)
        if extra:
            getattr(ns, "command_parser", self).error(f"unrecognized arguments: {' '.join(extra)}")
        return ns


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="sitl-iasmc",
        description="MAVLink software-in-the-loop bridge for the Improved Adaptive Sliding Mode Controller.",
    )
    parser.add_argument("--version", action="version", version=f"sitl-iasmc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    for command_parser in sub.choices.values():
        command_parser.set_defaults(command_parser=command_parser)
    return parser


def _terminate(signum, frame):  # noqa: ARG001
    raise KeyboardInterrupt  # SIGTERM (timeout, CI cancel, docker stop) ends like Ctrl-C


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv  # the command line, for params.json
    previous = signal.signal(signal.SIGTERM, _terminate) if getattr(args, "stop_on_sigterm", False) else None
    try:
        return args.func(args)
    except (ParamError, LinkSetupError, OutputDirError) as exc:
        print(f"sitl-iasmc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except AlreadyDone as exc:
        print(f"sitl-iasmc {args.command}: {exc}", file=sys.stderr)
        return 0
    except Interrupted as exc:
        print(f"sitl-iasmc {args.command}: interrupted; {exc}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print(f"sitl-iasmc {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`sitl-iasmc params | head`): no traceback
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # so the exit flush is quiet
        except (OSError, ValueError):
            pass
        return EXIT_BROKEN_PIPE
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
