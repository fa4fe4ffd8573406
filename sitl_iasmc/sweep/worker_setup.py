"""Run by Dask in each worker process of the sweep's LocalCluster as it starts (a preload): the worker
ignores SIGINT. Ctrl-C in a terminal reaches the whole process group, and the sweep, not each worker,
decides what stops (it cancels the tasks and stops the cluster). Set here rather than inherited from
the command, so the command itself can hear a Ctrl-C while its cluster starts (cluster.connect)."""

from __future__ import annotations

import signal


def dask_setup(worker) -> None:  # noqa: ARG001 - Dask's preload hook
    signal.signal(signal.SIGINT, signal.SIG_IGN)
