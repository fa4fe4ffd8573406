"""The Dask side of a sweep: a cluster to fly on, and the tasks' results as they finish.

By default a LocalCluster of one single-threaded worker process per core on loopback, started and
stopped here; with an address, any running Dask scheduler (`dask scheduler`, `dask worker ADDR`, or a
cluster manager such as dask-jobqueue): the same sweep scales out unchanged. Tasks carry explicit keys
(identical arguments would otherwise be computed once) and return only metric rows. A worker lost
mid-task has its task rerun elsewhere by the scheduler.

Work too small to pay for a cluster (measured: under IN_PROCESS_S of one core's flying, with neither
--workers nor --scheduler given) is flown in this process instead (InProcess): the same tasks in order,
each block on the fleet engine's threads, the same bits (a block's numbers do not depend on where or on
how many threads it flies).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import signal
import warnings
from collections.abc import Callable, Iterator

from sitl_iasmc.sweep.plan import IN_PROCESS_S
from sitl_iasmc.sweep.task import Chunk, fly_chunk

CONNECT_TIMEOUT_S = 10
WORKER_SETUP = "sitl_iasmc.sweep.worker_setup"  # a Dask preload: each local worker ignores SIGINT
DASHBOARD = "127.0.0.1:8787"  # dask moves to a free port if another cluster holds this one
_ADDRESS = re.compile(r"^((tcp|tls|ws|wss|ucx)://)?[^\s/:]+:\d+$")  # Dask's schemes; none means tcp


class SweepError(RuntimeError):
    """A one-line reason the sweep cannot go on (a scheduler that does not answer, a failed task)."""


def _quiet() -> None:
    for name in ("distributed", "bokeh", "tornado"):
        logging.getLogger(name).setLevel(logging.ERROR)


class InProcess:
    """Where the tasks fly when no cluster is worth starting: this process, on `threads` threads."""

    def __init__(self, threads: int):
        self.threads = threads

    def run(self, fn: Callable[[], object]) -> dict[str, object]:
        """fn() here, as Client.run gives it from each worker."""
        return {"this process": fn()}


def dask_asked_for(workers: int | None, scheduler: str | None) -> bool:
    """--workers or --scheduler given: Dask, whatever the work (else the work decides, in_process)."""
    return workers is not None or bool(scheduler)


def in_process(workers: int | None, scheduler: str | None, work_s: float | None) -> bool:
    """Whether to fly here: no --workers or --scheduler asked for, and less than IN_PROCESS_S of work."""
    return not dask_asked_for(workers, scheduler) and work_s is not None and work_s < IN_PROCESS_S


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None, work_s: float | None = None) -> Iterator:
    """A distributed.Client: on a new LocalCluster of `workers` processes (default: one per core), or
    on the scheduler at `scheduler`; or InProcess for `work_s` (one core's seconds of flying, measured)
    under IN_PROCESS_S with neither given. Closed (and the LocalCluster stopped) on the way out."""
    if in_process(workers, scheduler, work_s):
        from sitl_iasmc.bench import cores

        yield InProcess(cores())
        return
    _quiet()
    from distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        check_address(scheduler)
        probe(scheduler)
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(
                f"--scheduler {scheduler}: no Dask scheduler answered within {CONNECT_TIMEOUT_S} s ({_first_line(exc)})"
            ) from None
    else:
        # The workers ignore SIGINT (worker_setup.py, run in each as it starts): Ctrl-C in a terminal
        # reaches the whole process group, and the sweep decides what stops. A Ctrl-C while the cluster
        # starts is held and raised once it is up (ignoring it here, as the workers once inherited it,
        # lost it: the start takes seconds). One that reaches a worker before its preload ends that
        # worker (it prints its traceback) and the start with it: that is a Ctrl-C too.
        held: list[int] = []
        previous = signal.getsignal(signal.SIGINT) or signal.SIG_DFL  # (None: not set from Python)
        if previous is not signal.SIG_IGN:  # (a command started with SIGINT ignored keeps it so)
            signal.signal(signal.SIGINT, lambda signum, _frame: held.append(signum))
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Port .* is already in use")  # the printed link says where
                cluster = LocalCluster(
                    n_workers=workers or os.cpu_count() or 1,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    scheduler_port=0,
                    dashboard_address=DASHBOARD,
                    silence_logs=logging.ERROR,
                    preload=[WORKER_SETUP],
                )
        except Exception:
            if held:  # a worker that the Ctrl-C ended
                raise KeyboardInterrupt from None
            raise
        finally:
            signal.signal(signal.SIGINT, previous)
        if held:
            close(None, cluster)
            raise KeyboardInterrupt
        client = Client(cluster, set_as_default=False)
    try:
        yield client
    finally:
        close(client, cluster)


PROBE_S = 3.0  # a Dask scheduler sends its handshake as soon as it accepts: this long is plenty


def probe(scheduler: str) -> None:
    """Whether a Dask scheduler answers at a tcp:// address, within PROBE_S in every case: a scheduler
    writes its comm handshake (a msgpack map naming "compression") the moment it accepts a connection;
    something else (an HTTP server, the dashboard's port, a closed or silent port) does not. Dask's
    own connect would wait on such a peer far longer than its timeout says. tls://, ws:// and wss:// run
    over TCP too: a refused or unreachable port fails here at once (Dask's connect would retry it for
    its whole timeout); what answers there is Dask's own connect's to judge (its handshake is inside TLS
    or a websocket). ucx:// is not probed."""
    import socket

    scheme, _, rest = scheduler.rpartition("://")
    if scheme not in ("", "tcp", "tls", "ws", "wss"):
        return  # (ucx: Dask's own connect decides)
    host, _, port = rest.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=PROBE_S) as s:
            if scheme not in ("", "tcp"):
                return
            s.settimeout(PROBE_S)
            data = b""
            while len(data) < 64 and b"compression" not in data:
                chunk = s.recv(256)
                if not chunk:
                    break
                data += chunk
    except TimeoutError:
        data = None
    except OSError as exc:
        raise SweepError(f"--scheduler {scheduler}: nothing answers there ({exc.strerror or exc})") from None
    if data is None or b"compression" not in data:
        what = "sent nothing" if not data else "sent something else"
        raise SweepError(
            f"--scheduler {scheduler}: accepted a connection but {what} within {PROBE_S:g} s: not a Dask scheduler "
            "(the dashboard is another port; a scheduler's default is 8786)"
        )


def check_address(scheduler: str) -> None:
    if not _ADDRESS.match(scheduler):
        raise SweepError(f"--scheduler {scheduler}: expected an address such as tcp://HOST:8786 (or HOST:8786)")


def close(client, cluster) -> None:
    """Stop quickly (a Ctrl-C must end the sweep within seconds)."""
    if client is not None:
        with contextlib.suppress(Exception):
            client.close(timeout=3)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=5)


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def worker_count(client) -> int:
    if isinstance(client, InProcess):
        return 0
    return len(client.scheduler_info(n_workers=-1).get("workers", {}))


def dashboard(client) -> str:
    """The scheduler's dashboard address, or why there is none (a scheduler started without it)."""
    import urllib.error
    import urllib.request

    link = client.dashboard_link
    for _ in range(3):  # a busy machine may take a few seconds to serve its first page
        try:
            with urllib.request.urlopen(link, timeout=2) as reply:
                if reply.status == 200:
                    return link
        except ValueError:
            break  # not a URL: nothing to retry
        except (OSError, urllib.error.URLError):
            pass
    return f"none (nothing served at {link})"


def versions(client) -> dict[str, str]:
    """sitl-iasmc's version on each worker now connected."""
    from sitl_iasmc.sweep.task import version

    return client.run(version)


def fly(
    client,
    chunks: list[Chunk],
    token: str,
    done: Callable[[Chunk, list[dict]], None],
) -> None:
    """Submit every chunk, call done(chunk, rows) as each finishes (in whatever order). `token` names
    this sweep's tasks on a shared scheduler."""
    if isinstance(client, InProcess):
        for ch in chunks:
            try:
                rows = fly_chunk(ch, client.threads)
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as exc:  # noqa: BLE001 - a task's error ends the sweep in one line, as on Dask
                raise SweepError(_failed(ch, exc)) from None
            done(ch, rows)
        return
    from distributed import as_completed

    futures = {}
    for ch in chunks:
        fl = ch.flights
        fut = client.submit(fly_chunk, ch, key=f"sitl-iasmc-sweep-{token}-{fl[0]}-{len(fl)}", pure=False)
        futures[fut.key] = (fut, ch)
    try:
        for fut in as_completed([f for f, _ in futures.values()], loop=client.loop):
            ch = futures[fut.key][1]
            try:
                rows = fut.result()
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException as exc:  # noqa: BLE001 - a task's error, or its cancellation, ends the sweep in one line
                raise SweepError(_failed(ch, exc)) from None
            fut.release()
            done(ch, rows)
    finally:
        pending = [f for f, _ in futures.values() if f.status == "pending"]
        if pending:
            with contextlib.suppress(Exception):
                client.cancel(pending, force=True)


def _failed(ch: Chunk, exc: BaseException) -> str:
    fl = ch.flights
    return f"the task flying flights {fl[0]}-{fl[-1]} failed: {type(exc).__name__}: {_first_line(exc)}"
