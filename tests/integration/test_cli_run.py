"""`run`'s --out through the real command line (a subprocess, real child processes): params.json as
sim writes it, a reused folder cleaned of the previous flights only, and what an interruption says."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.integration.peers import interruptible

SHORT = ["--set", "scenario.duration_s=1", "--no-figures"]


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def test_run_writes_params_json_and_a_second_run_replaces_only_its_own_files(tmp_path):
    out = tmp_path / "run"
    first = cli("run", "--controller", "smc", *SHORT, "--out", str(out))
    assert first.returncode == 0, first.stderr + first.stdout
    assert (out / "flights" / "smc_seed1" / "flight.tlog").exists()
    (out / "notes.txt").write_text("mine")
    (out / "flights" / "mine").mkdir()

    refused = cli("run", "--controller", "pid", *SHORT, "--out", str(out))
    assert refused.returncode == 2 and "--overwrite replaces them" in refused.stderr, refused.stderr
    second = cli("run", "--controller", "pid", *SHORT, "--out", str(out), "--overwrite")
    assert second.returncode == 0, second.stderr + second.stdout
    assert "removed the previous run's metrics.json, params.json, 1 entry in flights/" in second.stderr
    assert sorted(p.name for p in (out / "flights").iterdir()) == ["mine", "pid_seed1"]
    assert (out / "notes.txt").read_text() == "mine"

    sim = cli("sim", "--controller", "pid", *SHORT, "--out", str(tmp_path / "sim"))
    assert sim.returncode == 0, sim.stderr
    ran, simmed = (json.loads((tmp_path / d / "params.json").read_text()) for d in ("run", "sim"))
    assert ran.keys() == simmed.keys() and ran["params"] == simmed["params"]
    assert ran["command"] == f"sitl-iasmc run --controller pid {' '.join(SHORT)} --out {out} --overwrite"
    assert ran["version"] == simmed["version"] and ran["git_commit"] == simmed["git_commit"]


def _long_run(out, **popen) -> subprocess.Popen:
    """`run` of a 60 s flight, in a session of its own (a signal the test sends reaches it alone)."""
    argv = [sys.executable, "-m", "sitl_iasmc", "run", "--set", "scenario.duration_s=60", "--out", str(out)]
    return subprocess.Popen(argv, start_new_session=True, **popen)


def test_an_interrupted_run_says_it_stopped_its_children_and_what_it_kept(tmp_path):
    proc = _long_run(tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    try:
        deadline = time.monotonic() + 60
        # polled fast: vehicle.log appears just before the vehicle's fork, the moment a Ctrl-C was once lost
        # (handled inside an at-fork hook that a preexec_fn runs; 7 of 9 times at this rate, 1 in ~30 at 0.1 s)
        while not list(tmp_path.glob("flights/*/vehicle.log")) and time.monotonic() < deadline:
            time.sleep(0.001)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err[-3000:]
    assert err.strip().splitlines()[-1] == (
        f"sitl-iasmc run: interrupted; child processes stopped; after 0 of 1 flights; kept in {tmp_path}: "
        "the logs and records of the 1 flight begun in flights/; no metrics.json"
    )


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_killed_run_takes_its_children_with_it(tmp_path):
    """SIGKILL gives `run` no chance to stop its children: they must see to it themselves."""
    proc = _long_run(tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while len(kids := _children(proc.pid)) < 3 and time.monotonic() < deadline:  # gcs, controller, vehicle
            time.sleep(0.05)
        assert len(kids) == 3, kids
        # no wait: a child still starting when its parent dies must notice too
        proc.kill()
        proc.wait()
        killed = time.monotonic()
        while any(_alive(k) for k in kids) and time.monotonic() < killed + 20:
            time.sleep(0.01)
        assert not [k for k in kids if _alive(k)], "children outlived their killed parent"
        print(f"measured: all {len(kids)} children gone {time.monotonic() - killed:.2f} s after the SIGKILL")
    finally:
        for k in kids if "kids" in locals() else []:
            if _alive(k):
                os.kill(k, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
