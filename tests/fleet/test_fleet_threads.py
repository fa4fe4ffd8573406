"""The fleet on several threads (`fly(..., threads=N)`, `sim --threads N`): each flight's numbers and
record are the same bits for any thread count, and the count is checked in one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sitl_iasmc.control import registry
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import ParamError, load_params


def _fly(threads: int, batch_vehicles: int = 8192):
    p = load_params(overrides=["scenario.duration_s=2"])
    flights = [Flight(p, c, s) for c in registry.names() for s in range(1, 8)]  # 7 a controller: uneven parts
    return fly(flights, records=[0, 9, len(flights) - 1], threads=threads, batch_vehicles=batch_vehicles)


def test_any_thread_count_flies_the_same_bits():
    one = _fly(1)
    for threads, batch in ((2, 8192), (3, 8192), (2, 10)):  # (10: several batches, each split)
        other = _fly(threads, batch)
        assert json.dumps([r.run for r in other]) == json.dumps([r.run for r in one]), (threads, batch)
        for a, b in zip(one, other):
            assert (a.record is None) == (b.record is None)
            if a.record is not None:
                for key, column in a.record.data.items():
                    assert np.array_equal(column, b.record.data[key], equal_nan=True), (threads, key)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_a_thread_count_below_one_or_not_an_integer_is_refused(bad):
    with pytest.raises(ParamError, match=r"threads must be an integer >= 1"):
        fly([Flight(load_params(), "iasmc", 1)], threads=bad)


def test_sim_threads_is_checked_in_one_line_and_does_not_make_another_run(tmp_path):
    cmd = [sys.executable, "-m", "sitl_iasmc", "sim", "--seeds", "30", "--set", "scenario.duration_s=1"]
    bad = subprocess.run([*cmd, "--threads", "0"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines()[-1] == (
        "sitl-iasmc sim: error: argument --threads: must be >= 1 (got 0) (see sitl-iasmc sim --help)"
    )
    out = ["--no-figures", "--engine", "fleet", "--out", str(tmp_path)]
    first = subprocess.run([*cmd, *out, "--threads", "2"], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert json.loads((tmp_path / "metrics.json").read_text())["timing"]["threads"] == 2
    again = subprocess.run([*cmd, *out, "--threads", "1"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "already holds this run's results" in again.stderr, again.stderr


def test_ctrl_c_stops_every_thread_within_seconds_and_keeps_nothing(tmp_path):
    """Each part checks between chunks whether it is told to stop: the command does not wait for its
    parts to finish their batch (20,000 flights: batches of 2,000, about 15 s each here; the limit after
    the signal is 10 s)."""
    import signal
    import time

    from tests.integration.peers import interruptible

    cmd = [sys.executable, "-m", "sitl_iasmc", "sim", "--controller", "all", "--seeds", "5000", "--threads", "2"]
    proc = subprocess.Popen(
        [*cmd, "--engine", "fleet", "--no-figures", "--out", str(tmp_path)],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        preexec_fn=interruptible,
    )
    try:
        time.sleep(8)  # loaded, flying its first batch
        assert proc.poll() is None, proc.communicate()[1]
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == (
        f"sitl-iasmc sim: interrupted; after 0 of 20000 flights; kept in {tmp_path}: nothing; no metrics.json"
    )
    assert not (tmp_path / "metrics.json").exists()
