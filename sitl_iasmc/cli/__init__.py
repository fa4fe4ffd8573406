"""`sitl-iasmc`: the command line, one module per command.

Each command is a module here with `register(subparsers)`, which adds its parser and sets
`func=run` (and `stop_on_sigterm=True` if SIGTERM should end it as Ctrl-C does). Adding a command is
that module and its name in COMMANDS. What commands share is in common.py (errors, argument helpers,
loading the parameters), outputs.py (output folders, params.json) and flights.py (sim's and run's
flights, tables and summary files).
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import os
import re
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
from sitl_iasmc.procutil import die_with_parent_if_asked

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


# A token that reads as a flag (`--name`, `--name=value`, `-x`); `-1,2,3` and `-0.5` are values.
_FLAG = re.compile(r"^(--[A-Za-z][\w-]*(=|$)|-[A-Za-z]$)")


class Parser(argparse.ArgumentParser):
    """argparse's parser with errors of one line, the same shape for the top level and every command:
    `sitl-iasmc CMD: error: WHAT (see sitl-iasmc CMD --help)`, exit 2, no usage block before it. A flag
    the parser does not know is what it reports first (argparse would report a missing --controller or
    a bad positional before the mistyped flag that caused it). The commands' parsers are of this class
    too: add_subparsers makes them of their parent's class."""

    _commands: argparse.Action | None = None  # the top level's COMMAND (its subparsers)

    def add_subparsers(self, **kwargs):
        self._commands = super().add_subparsers(**kwargs)
        return self._commands

    def parse_known_args(self, args=None, namespace=None):
        self._argv = list(sys.argv[1:] if args is None else args)  # what this parser read, for error()
        return super().parse_known_args(args, namespace)

    def parse_args(self, args=None, namespace=None):
        """As argparse's, but what the command does not know is reported by the command's parser."""
        ns, extra = self.parse_known_args(args, namespace)
        if extra:
            parser = self if self.unknown_flags(self._own_argv()) else getattr(ns, "command_parser", self)
            parser.error(f"unexpected argument{'s' * (len(extra) > 1)} {' '.join(extra)}")
        return ns

    def _own_argv(self) -> list[str]:
        """What this parser itself reads of its command line: at the top level, what comes before the command."""
        argv = getattr(self, "_argv", [])
        if self._commands is not None:
            words = [t for t in argv if not t.startswith("-")]
            return argv[: argv.index(words[0])] if words else argv
        return argv

    def error(self, message: str):
        if self._commands is not None:
            words = [t for t in getattr(self, "_argv", []) if not t.startswith("-")]
            if words and words[0] not in self._commands.choices:
                close = difflib.get_close_matches(words[0], list(self._commands.choices), n=1)
                hint = f"did you mean {close[0]}? " if close else ""
                message = f"unknown command {words[0]!r} ({hint}known: {', '.join(self._commands.choices)})"
        unknown = self.unknown_flags(self._own_argv())
        if unknown:
            message = f"unrecognised {', '.join(unknown)}"
            close = difflib.get_close_matches(unknown[0], self._flags(), n=1, cutoff=0.75) if len(unknown) == 1 else []
            if close:
                message += f"; did you mean {close[0]}?"
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def _flags(self) -> list[str]:
        return [o for a in self._actions for o in a.option_strings]

    def unknown_flags(self, argv: Sequence[str]) -> list[str]:
        """The flags in argv (up to a `--`) that this parser has not, a long one not even as an abbreviation."""
        flags = self._flags()
        out = []
        for token in argv:
            if token == "--":
                break
            if _FLAG.match(token):
                name = token.split("=", 1)[0]
                known = name in flags if not name.startswith("--") else any(f.startswith(name) for f in flags)
                if not known and name not in out:
                    out.append(name)
        return out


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
    die_with_parent_if_asked()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv  # the command line, for params.json
    previous = signal.signal(signal.SIGTERM, _terminate) if getattr(args, "stop_on_sigterm", False) else None
    try:
        return args.func(args)
    except (ParamError, LinkSetupError, OutputDirError) as exc:
        print(f"sitl-iasmc {args.command}: error: {exc}", file=sys.stderr)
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
