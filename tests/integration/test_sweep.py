"""`sitl-iasmc sweep` as a user runs it: real Dask clusters on loopback (a LocalCluster, or a `dask
scheduler` with `dask worker` processes), a worker SIGKILLed mid-sweep, Ctrl-C and SIGTERM, --resume.

Every sweep here flies the same spec (the paper's flight cut to 4 s, two gains, two controllers, 300
seeds: 1,200 rows; the SMC does not read iasmc.gamma, so its 300 flights are shared by both grid points:
900 flights), so each result can be compared with one undisturbed reference, byte for byte."""

import contextlib
import json
import math
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sitl_iasmc import metrics
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import simulate
from sitl_iasmc.sweep.task import flatten
from tests.integration.peers import interruptible

BIN = Path(sys.executable).parent
SPEC = 'controllers = ["iasmc", "smc"]\nseeds = 300\n[set]\nscenario.duration_s = 4\n[grid]\niasmc.gamma = [4, 8]\n'
N_ROWS, N_FLIGHTS = 1200, 900


def errors_of(stderr: str) -> list[str]:
    """The error lines, their prefix as `sitl-iasmc: error:` (the command line may name the command)."""
    lines = [re.sub(r"^sitl-iasmc( sweep)?: error: ", "sitl-iasmc: error: ", ln) for ln in stderr.splitlines()]
    return [ln for ln in lines if "warning:" not in ln]


def sweep_cmd(spec: Path, out: Path, *argv: str) -> list[str]:
    return [sys.executable, "-m", "sitl_iasmc", "sweep", "--spec", str(spec), "--out", str(out), "--no-figures", *argv]


def start(cmd: list[str], log: Path) -> subprocess.Popen:
    # a session of its own (so a test can end the whole group), and SIGINT at its default even when the
    # test runner was started with it ignored (a background job)
    return subprocess.Popen(
        cmd,
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        preexec_fn=interruptible,
    )


def wait_for(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def parts(out: Path) -> list[Path]:
    return sorted(out.glob("parts/part-*.parquet"))


def ctrl_c_to_the_group(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGINT)


def signalled(cmd: list[str], log: Path, ready, what: str, send) -> None:
    """Start cmd (its output to log); once ready(proc), send(proc): it exits 130 and its whole process
    group (the cluster's workers) is gone within seconds."""
    proc = start(cmd, log)
    try:
        wait_for(lambda: ready(proc), 120, what)
        send(proc)
        assert proc.wait(timeout=60) == 130
        wait_for(lambda: group_gone(proc.pid), 30, "the workers to stop")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "sweep.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory) -> Path:
    """The undisturbed sweep: one local worker, tasks of 400 flights."""
    out = tmp_path_factory.mktemp("reference")
    proc = subprocess.run(
        sweep_cmd(spec, out, "--workers", "1", "--chunk", "400"), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "dask: 1 worker (a local cluster on 127.0.0.1); dashboard http://127.0.0.1:" in proc.stdout
    assert f"{N_FLIGHTS:,}/{N_FLIGHTS:,} flights" in proc.stdout
    return out / "results.parquet"


def test_rows_equal_their_own_sim_flights(reference):
    table = pq.read_table(reference)
    assert len(table) == N_ROWS and table.column_names[:4] == ["controller", "seed", "iasmc.gamma", "flight_id"]
    for i in (0, 599, 1100):
        row = {k: v[0] for k, v in table.slice(i, 1).to_pydict().items()}
        params = load_params("paper-attitude", None, ["scenario.duration_s=4", f"iasmc.gamma={row['iasmc.gamma']}"])
        record, _ = simulate(params, row["controller"], row["seed"])
        for k, want in flatten(metrics.run_metrics(record)).items():
            got = row[k]
            assert (got is None and want is None) or math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-12), (
                i,
                k,
                got,
                want,
            )
    assert [table["controller"][i].as_py() for i in (0, 599, 1100)] == ["iasmc", "smc", "smc"]
    # row 1100 (gamma 8, SMC, seed 201) is the flight of row 500 (gamma 4): flown once, the same row
    ids = table["flight_id"].to_pylist()
    assert ids[1100] == ids[500] == 500 and len(set(ids)) == N_FLIGHTS


@pytest.fixture
def dask_cluster(tmp_path):
    """A real `dask scheduler` and two `dask worker` processes (one thread each) on 127.0.0.1."""
    from distributed import Client

    file = tmp_path / "scheduler.json"
    # --dashboard-address too: without the dashboard the scheduler still serves HTTP (health, metrics),
    # on every interface unless told
    cmd = [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
    cmd += ["--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(file)]
    procs = [start(cmd, tmp_path / "scheduler.log")]
    wait_for(lambda: file.exists() and file.stat().st_size > 0, 60, "the scheduler file")
    for name in ("wA", "wB"):
        cmd = [str(BIN / "dask"), "worker", "--scheduler-file", str(file), "--nthreads", "1", "--nworkers", "1"]
        cmd += ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--name", name]
        procs.append(start(cmd, tmp_path / f"{name}.log"))
    client = Client(scheduler_file=str(file), timeout="30s")
    try:
        client.wait_for_workers(2, timeout=60)
        yield client, {n: p for n, p in zip(("wA", "wB"), procs[1:])}
    finally:
        client.close()
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def test_a_worker_killed_mid_sweep_has_its_tasks_flown_elsewhere_each_flight_once(
    spec, reference, dask_cluster, tmp_path
):
    client, workers = dask_cluster
    address = client.scheduler.address
    out = tmp_path / "killed"
    proc = start(sweep_cmd(spec, out, "--scheduler", address, "--chunk", "160"), tmp_path / "sweep.log")
    try:

        def busy_victim():  # wA is flying a task, and some task has finished
            names = {a: w["name"] for a, w in client.scheduler_info(n_workers=-1)["workers"].items()}
            flying = client.processing()
            busy = {
                names.get(a) for a, keys in flying.items() if any(str(k).startswith("sitl-iasmc-sweep-") for k in keys)
            }
            return parts(out) and "wA" in busy

        wait_for(busy_victim, 120, "a finished task and worker wA flying one")
        os.killpg(workers["wA"].pid, signal.SIGKILL)  # the nanny and its worker: a machine gone
        workers["wA"].wait(timeout=10)
        assert proc.wait(timeout=240) == 0, (tmp_path / "sweep.log").read_text()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    log = (tmp_path / "sweep.log").read_text()
    assert f"dask: 2 workers ({address}); dashboard none (nothing served at http://127.0.0.1:" in log
    assert len(client.scheduler_info(n_workers=-1)["workers"]) == 1  # wA did not come back
    results = pq.read_table(out / "results.parquet")
    assert results.equals(pq.read_table(reference))  # every flight once, the same numbers, the same order
    assert (out / "results.parquet").read_bytes() == reference.read_bytes()


def test_ctrl_c_keeps_finished_tasks_and_resume_flies_only_the_rest(spec, reference, tmp_path):
    out = tmp_path / "interrupted"
    cmd = sweep_cmd(spec, out, "--workers", "2", "--chunk", "96")
    # as a terminal's Ctrl-C: to the whole group, the workers too
    signalled(cmd, tmp_path / "sweep.log", lambda _p: parts(out), "a finished task", ctrl_c_to_the_group)
    log = (tmp_path / "sweep.log").read_text()
    assert "Traceback" not in log and "KeyboardInterrupt" not in log, log  # the workers ignore it
    kept = parts(out)
    done = sum(pq.read_metadata(p).num_rows for p in kept)
    assert 0 < done < N_FLIGHTS, log  # (parts hold flights)
    assert f"sitl-iasmc sweep: interrupted; after {done} of {N_FLIGHTS} flights; kept in {out}:" in log
    assert not (out / "results.parquet").exists()

    changed = subprocess.run(
        sweep_cmd(spec, out, "--resume", "--seeds", "301"), capture_output=True, text=True, timeout=60
    )
    assert changed.returncode == 2
    errors = errors_of(changed.stderr)
    assert errors == [
        f"sitl-iasmc: error: --resume: {out} holds a different sweep: seeds 1-300 (300 seeds) there, 1-301 (301 seeds) here"
    ]
    assert parts(out) == kept  # nothing touched

    # the command the interrupted sweep printed, as a user would paste it
    hint = shlex.split(re.search(r"`(sitl-iasmc sweep [^`]*--resume)` flies the rest", log).group(1))
    assert hint == ["sitl-iasmc", *sweep_cmd(spec, out, "--workers", "2", "--chunk", "96")[3:], "--resume"]
    resumed = subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", *hint[1:]], capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resume: {done} of {N_FLIGHTS} flights already in {out}; {N_FLIGHTS - done} to fly" in resumed.stdout
    assert all(p in parts(out) for p in kept)
    assert sum(pq.read_metadata(p).num_rows for p in parts(out)) == N_FLIGHTS  # nothing flown twice
    assert (out / "results.parquet").read_bytes() == reference.read_bytes()


def test_ctrl_c_while_the_cluster_starts_is_not_lost(spec, tmp_path):
    """The local cluster takes seconds to start; a Ctrl-C meanwhile stops the sweep once it is up (it
    was ignored with the workers' SIGINT, and the sweep flew to its end)."""

    def has_children(pid: int) -> bool:  # the cluster's first worker process is starting
        for stat in Path("/proc").glob("[0-9]*/stat"):
            with contextlib.suppress(OSError, IndexError):
                # a multiprocessing child (not `git rev-parse` for sweep.json, before any flight)
                child = int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid
                if child and b"multiprocessing" in (stat.parent / "cmdline").read_bytes():
                    return True
        return False

    def ctrl_c(proc):
        assert "dask:" not in (tmp_path / "sweep.log").read_text()  # (it says so once the cluster is up)
        proc.send_signal(signal.SIGINT)

    out = tmp_path / "early"
    cmd = sweep_cmd(spec, out, "--workers", "2", "--chunk", "96")
    signalled(cmd, tmp_path / "sweep.log", lambda p: has_children(p.pid), "the cluster's workers to start", ctrl_c)
    log = (tmp_path / "sweep.log").read_text()
    assert "sitl-iasmc sweep: interrupted; after 0 of 900 flights" in log, log
    assert "Traceback" not in log and not (out / "results.parquet").exists()


def test_sigterm_stops_the_sweep_and_its_workers_within_seconds(spec, tmp_path):
    out = tmp_path / "terminated"
    cmd = sweep_cmd(spec, out, "--workers", "1", "--chunk", "96")
    signalled(
        cmd, tmp_path / "sweep.log", lambda _p: parts(out), "a finished task", lambda p: p.send_signal(signal.SIGTERM)
    )
    assert "interrupted; after" in (tmp_path / "sweep.log").read_text()
    assert parts(out) and not list(out.glob("parts/*.tmp"))


@pytest.mark.parametrize("scheme", ["tcp://", "", "ws://", "tls://", "wss://"])
def test_a_scheduler_that_does_not_answer_gets_one_line_naming_it(spec, tmp_path, scheme):
    """#19: a refused port fails at once, whatever the scheme (ws://, tls:// waited Dask's whole 10 s
    timeout, having compiled and written sweep.json)."""
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"{scheme}127.0.0.1:{port}"
    proc = subprocess.run(
        sweep_cmd(spec, tmp_path / "s", "--scheduler", address), capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    errors = errors_of(proc.stderr)
    assert len(errors) == 1, errors
    assert errors[0].startswith(f"sitl-iasmc: error: --scheduler {address}: nothing answers there (Connection refused)")
    assert not (tmp_path / "s").exists()  # checked before anything is written


@pytest.mark.parametrize("reply", [b"", b"HTTP/1.1 400 Bad Request\r\n\r\n"])
def test_something_that_accepts_tcp_but_is_no_scheduler_is_one_line_in_seconds(spec, tmp_path, reply):
    """An HTTP server (or the dashboard's port by mistake) accepts the connection, then waits for a
    request or answers one Dask cannot read: a hard limit of seconds, one line, nothing left behind."""
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    held = []

    def serve():
        server.settimeout(30)
        with contextlib.suppress(OSError):
            while True:
                conn, _ = server.accept()
                held.append(conn)
                if reply:
                    conn.sendall(reply)

    threading.Thread(target=serve, daemon=True).start()
    try:
        start = time.monotonic()
        proc = subprocess.run(
            sweep_cmd(spec, tmp_path / "s", "--scheduler", address), capture_output=True, text=True, timeout=60
        )
        took = time.monotonic() - start
    finally:
        server.close()
        for c in held:
            c.close()
    errors = errors_of(proc.stderr)
    assert proc.returncode == 2 and len(errors) == 1, proc.stderr
    assert "accepted a connection but sent" in errors[0] and "not a Dask scheduler" in errors[0]
    assert took < 15, took  # (the probe's 3 s, plus the command's start-up)
    assert not (tmp_path / "s").exists()


def test_a_finished_sweep_is_kept_when_its_command_comes_again(tmp_path):
    """#19: the same spec finished does nothing; unfinished, it is for --resume; another spec is refused
    unless --overwrite: a slip in shell history loses no results."""
    small = tmp_path / "small.toml"
    small.write_text('controllers = ["pid"]\nseeds = 4\n[set]\nscenario.duration_s = 1\n')
    out = tmp_path / "s"
    cmd = sweep_cmd(small, out)  # 4 short flights: flown in this process
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert json.loads((out / "sweep.json").read_text())["runs"][0]["measured_step_us"] > 0  # tasks sized from it
    kept = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "already holds this sweep, finished: nothing done" in again.stderr, again.stderr
    other = subprocess.run([*cmd, "--seeds", "5"], capture_output=True, text=True, timeout=120)
    errors = errors_of(other.stderr)
    assert other.returncode == 2 and len(errors) == 1 and "--overwrite replaces them" in errors[0], other.stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == kept  # not a byte touched
    doc = json.loads((out / "sweep.json").read_text())
    doc["status"] = "interrupted"
    (out / "sweep.json").write_text(json.dumps(doc))
    unfinished = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert unfinished.returncode == 2 and "--resume goes on with it" in unfinished.stderr, unfinished.stderr
    replaced = subprocess.run([*cmd, "--seeds", "5", "--overwrite"], capture_output=True, text=True, timeout=300)
    assert replaced.returncode == 0 and "removed the previous run's" in replaced.stderr, replaced.stderr
    assert pq.read_table(out / "results.parquet").num_rows == 5


def test_a_grid_over_one_controllers_keys_flies_the_others_once_and_prints_their_tables_once(tmp_path):
    """#19: `--controller all --grid iasmc.gamma=2,8`: the SMC, PID and ESMC fly their flights once (not
    once per grid point), every grid point still has its rows for every controller, their tables and
    claims rows are printed once; a rerun (other tasks) and a --resume give the same bytes. The first
    run, about a second of flying, flies in this process; the rerun on a cluster's worker."""
    small = tmp_path / "all.toml"
    small.write_text('controllers = "all"\nseeds = 2\n[set]\nscenario.duration_s = 3.5\n[grid]\niasmc.gamma = [2, 8]\n')
    out = tmp_path / "a"
    first = subprocess.run(sweep_cmd(small, out), capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stdout + first.stderr
    log = first.stdout
    assert "flying in this process on " in log and "dask:" not in log
    assert "16 rows (2 grid points x 4 controllers x 2 seeds): 10 distinct flights to fly; the other 6 rows" in log
    assert "10/10 flights" in log and "(16 rows, 10 distinct flights flown;" in log
    for c in ("SMC", "PID", "ESMC"):  # one table each, said to hold both points
        assert log.count(f"every grid point: {c}, 2 flights (0 lost control, 0 diverged; the same flights at 2") == 1
    assert log.count("IASMC, 2 flights") == 2 and "iasmc.gamma=8: IASMC" in log
    claims = log[log.index("the paper's claims") :]
    assert claims.count("│ every grid point ") == 3 and "controller" in claims and "contro…" not in claims

    results = pq.read_table(out / "results.parquet")
    assert len(results) == 16 and sum(pq.read_metadata(p).num_rows for p in parts(out)) == 10
    rows = results.to_pylist()
    for i in range(2, 8):  # the SMC, PID and ESMC rows of gamma 2 are those of gamma 8, but for the key
        a, b = rows[i], rows[8 + i]
        assert (a["iasmc.gamma"], b["iasmc.gamma"]) == (2.0, 8.0) and a["flight_id"] == b["flight_id"]
        assert {k: v for k, v in a.items() if k != "iasmc.gamma"} == {k: v for k, v in b.items() if k != "iasmc.gamma"}
    assert rows[0]["angles.rmse_after_2s_deg.roll"] != rows[8]["angles.rmse_after_2s_deg.roll"]  # the IASMC moves
    summary = (out / "summary.csv").read_text().splitlines()
    assert any(ln.startswith("0,2.0,pid,") for ln in summary) and any(ln.startswith("1,8.0,pid,") for ln in summary)
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["spec"]["rows"] == 16 and doc["spec"]["flights"] == 10 and doc["runs"][0]["flown"] == 10
    assert doc["runs"][0]["workers"] == 0 and doc["runs"][0]["in_process_threads"] >= 1

    again = tmp_path / "b"
    second = subprocess.run(
        [*sweep_cmd(small, again), "--workers", "1", "--chunk", "16"], capture_output=True, text=True, timeout=300
    )
    assert second.returncode == 0, second.stderr
    assert "dask: 1 worker (a local cluster on 127.0.0.1)" in second.stdout
    assert (again / "results.parquet").read_bytes() == (out / "results.parquet").read_bytes()

    (again / "results.parquet").unlink()  # an interrupted sweep: one part lost, --resume flies it alone
    lost = parts(again)[0]
    n_lost = pq.read_metadata(lost).num_rows
    lost.unlink()
    doc = json.loads((again / "sweep.json").read_text())
    doc["status"] = "interrupted"
    (again / "sweep.json").write_text(json.dumps(doc))
    resumed = subprocess.run(
        [*sweep_cmd(small, again), "--workers", "1", "--resume"], capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"resume: {10 - n_lost} of 10 flights already in {again}; {n_lost} to fly" in resumed.stdout
    assert (again / "results.parquet").read_bytes() == (out / "results.parquet").read_bytes()

    # parts of an older sitl-iasmc (which numbered rows, not flights) are not resumed as flights
    del doc["spec"]["rows"]
    (again / "sweep.json").write_text(json.dumps(doc))
    old = subprocess.run([*sweep_cmd(small, again), "--resume"], capture_output=True, text=True, timeout=120)
    errors = errors_of(old.stderr)
    assert old.returncode == 2 and len(errors) == 1 and "holds the parts of an older sitl-iasmc" in errors[0], errors
