"""What the commands share: the errors main() turns into one line, the argument helpers, and loading
the parameters (the one place their warnings are printed)."""

from __future__ import annotations

import argparse
import shlex
import sys

from sitl_iasmc.link.ports import CONTROLLER_CONNECT_URL as CONTROLLER_CONNECT_URL
from sitl_iasmc.link.ports import GCS_LISTEN_URL as GCS_LISTEN_URL
from sitl_iasmc.link.ports import VEHICLE_GCS_URL as VEHICLE_GCS_URL
from sitl_iasmc.link.ports import VEHICLE_OFFBOARD_URL as VEHICLE_OFFBOARD_URL
from sitl_iasmc.params import ParamError, Params, load_params, scenario_names
from sitl_iasmc.sweep.plan import IN_PROCESS_S

EXIT_USAGE = 2
WORKERS_HELP = (
    "local worker processes (default: one per core; a run measured under "
    f"{IN_PROCESS_S:g} s of flying: none, it flies in this process)"
)
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports Ctrl-C


# The default URLs above are PX4 SITL's and QGroundControl's ports, every one defined in link/ports.py.


class LinkSetupError(RuntimeError):
    """A URL, port or key that cannot be used (raised with a message naming it)."""


class OutputDirError(RuntimeError):
    """An output folder that cannot be made or written."""


class AlreadyDone(Exception):
    """--out already holds this very run's finished results: nothing to do (the command exits 0)."""


class Interrupted(Exception):
    """Ctrl-C or SIGTERM, with what the command stopped and kept; main() prints it after "interrupted; "."""


def check_scheduler(address: str | None) -> None:
    """--scheduler checked before any work, so a wrong one writes nothing: its form, and that a Dask
    scheduler answers there (within a few seconds, whatever is there; a refused port at once, whatever
    the scheme: tcp, tls, ws or wss)."""
    if address:
        from sitl_iasmc.sweep.cluster import SweepError, check_address, probe

        try:
            check_address(address)
            probe(address)
        except SweepError as exc:
            raise LinkSetupError(str(exc)) from None


def resume_command(args: argparse.Namespace, out) -> str:
    """The command line that continues this one: the same flags (a spec, seeds, ...), `--out`, `--resume`."""
    argv = [a for a in getattr(args, "argv", []) if a != "--resume"]
    if not any(a == "--out" or a.startswith("--out=") for a in argv):
        argv += ["--out", str(out)]
    return shlex.join(["sitl-iasmc", *argv, "--resume"])


def add_param_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper-attitude", help=f"shipped scenario ({', '.join(scenario_names())})")
    p.add_argument("--config", metavar="FILE", help="TOML file layered over the scenario")
    p.add_argument(
        "--set",
        metavar="K=V",
        action="append",
        default=[],
        dest="overrides",
        help="override one parameter, e.g. --set actuator.delay_s=0.01 (repeatable; sitl-iasmc params lists them)",
    )
    p.add_argument("--seed", type=int, help="noise seed (default: the scenario's)")
    p.add_argument(
        "--estimator",
        metavar="NAME",
        action=_Estimator,
        help="attitude estimator the controller feeds back: ekf (default), gyro, mahony, an installed one or "
        "module.path:Name (the same as --set scenario.estimator=NAME)",
    )


class _Estimator(argparse.Action):
    """--estimator NAME: checked, then one more --set scenario.estimator=NAME (so every command and every
    child process it starts takes it as any other parameter)."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ARG002
        from sitl_iasmc.estimation import registry

        try:
            name = registry.argument(values)
        except argparse.ArgumentTypeError as exc:
            parser.error(f"argument --estimator: {exc}")
        namespace.overrides = [*getattr(namespace, "overrides", []), f"scenario.estimator={name}"]


def param_argv(args: argparse.Namespace) -> list[str]:
    """The flags of add_param_args as given (without --seed), to hand on to a child process."""
    argv = ["--scenario", args.scenario]
    if args.config:
        argv += ["--config", args.config]
    for item in args.overrides:
        argv += ["--set", item]
    return argv


def load(args: argparse.Namespace) -> Params:
    """The Params of add_param_args' flags; what loading warns about goes to stderr, one line each."""
    params = load_params(args.scenario, args.config, args.overrides, args.seed)
    for line in load_warnings(params):
        print(f"sitl-iasmc: warning: {line}", file=sys.stderr)
    return params


def load_warnings(params: Params) -> list[str]:
    """What loading had to say about a parameter set that loads: deprecated keys, torque limits beyond
    the rotors' authority at hover (params.Params.notes)."""
    return list(params.notes)


def add_health_arg(p: argparse.ArgumentParser) -> None:
    from sitl_iasmc.link.ports import default_url

    p.add_argument(
        "--health",
        default=default_url(),
        metavar="URL|none",
        help="answer heartbeat probes here (sitl-iasmc probe), e.g. udpin:127.0.0.1:14600 "
        "(default: $SITL_IASMC_HEALTH, else none)",
    )


def add_signing_arg(p: argparse.ArgumentParser, help: str = "32-byte key file (mode 600): sign and require signatures"):
    p.add_argument("--signing-key", metavar="FILE", help=help)


def add_verbose_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")


def setup_logging(verbose: bool) -> None:
    import logging

    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S"
    )
    logging.getLogger("pymavlink").setLevel(logging.WARNING)  # its per-stream signing chatter


def signing_key(path: str | None) -> bytes | None:
    from sitl_iasmc.link.signing import SigningKeyError, load_key

    if path is None:
        return None
    try:
        return load_key(path)
    except SigningKeyError as exc:
        raise LinkSetupError(str(exc)) from None


def url(value: str | None, flag: str, optional: bool = False) -> str | None:
    """A URL flag's value, checked by the link's own rules; an optional one is None for `none` or empty."""
    from sitl_iasmc.link.endpoint import EndpointError, check_url

    if optional and value in (None, "none", ""):
        return None
    try:
        check_url(value)
    except EndpointError as exc:
        raise LinkSetupError(f"{flag} {exc}") from None
    return value


def nonneg(value: float | None, flag: str) -> None:
    if value is not None and not value >= 0:
        raise ParamError(f"{flag} must be >= 0 (got {value})")


def console():
    """rich output; 120 columns when not on a terminal (a log file, CI), not rich's 80."""
    from rich.console import Console

    return Console() if sys.stdout.isatty() else Console(width=120, soft_wrap=True)
