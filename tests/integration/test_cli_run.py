"""`run`'s --out through the real command line (a subprocess, real child processes): params.json as
sim writes it, a reused folder cleaned of the previous flights only, and what an interruption says."""

import json
import signal
import subprocess
import sys
import time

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


def test_an_interrupted_run_says_it_stopped_its_children_and_what_it_kept(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_iasmc", "run", "--set", "scenario.duration_s=60", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob("flights/*/vehicle.log")) and time.monotonic() < deadline:
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == (
        f"sitl-iasmc run: interrupted; child processes stopped; after 0 of 1 flights; kept in {tmp_path}: "
        "the logs and records of the 1 flight begun in flights/; no metrics.json"
    )
