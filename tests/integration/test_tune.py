"""`sitl-iasmc tune` as a user runs it, on real Dask clusters on loopback (local worker processes, or a
`dask scheduler` with `dask worker`s): the same results in this process (a run too small for a cluster),
on two workers, or on a running cluster,
Ctrl-C then --resume ends as an uninterrupted run, a changed spec is refused, and the outputs (best.toml
usable as --config, tune.json, history.parquet, figures)."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import load_params
from tests.integration.peers import interruptible
from tests.integration.test_sweep import dask_cluster  # noqa: F401 - a fixture: a dask scheduler and two workers

BAD = "[outer_loop]\nkp = [1.0, 1.0, 1.0]\nkd = [0.5, 0.5, 0.5]\n[iasmc]\nlambda_per_s = 2.0\n"
ARGS = ["--controller", "iasmc", "--gains", "lambda,kp,kd", "--set", "scenario.duration_s=4", "--seeds", "3"]
ARGS += ["--validate-seeds", "3", "--population", "6"]


def tune(out: Path, config: Path, *argv: str) -> list[str]:
    return [sys.executable, "-m", "sitl_iasmc", "tune", *ARGS, "--config", str(config), "--out", str(out), *argv]


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    p = tmp_path_factory.mktemp("cfg") / "bad.toml"
    p.write_text(BAD)
    return p


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240, **kw)


def same_history(a: Path, b: Path) -> bool:
    return pq.read_table(a / "history.parquet").equals(pq.read_table(b / "history.parquet"))


def best_lines(out: Path) -> list[str]:
    return [line for line in (out / "best.toml").read_text().splitlines() if not line.startswith("# sitl-iasmc tune ")][
        1:
    ]


@pytest.fixture(scope="module")
def here(tmp_path_factory, bad):
    """A run without --workers or --scheduler, about 1 s of flying: flown in this process."""
    a = tmp_path_factory.mktemp("tune") / "a"
    ra = run(tune(a, bad, "--budget", "72"))
    assert ra.returncode == 0, ra.stderr
    return a, ra


def test_in_this_process_or_on_two_workers_same_results_and_the_outputs(tmp_path, bad, here):
    a, ra = here
    b = tmp_path / "b"
    rb = run(tune(b, bad, "--budget", "72", "--workers", "2", "--no-figures"))
    assert rb.returncode == 0, rb.stderr
    assert same_history(a, b) and best_lines(a) == best_lines(b)
    ja, jb = (json.loads((d / "tune.json").read_text()) for d in (a, b))
    assert ja["result"] == jb["result"] and ja["runs"][0]["workers"] == 0 and jb["runs"][0]["workers"] == 2
    assert ja["runs"][0]["in_process_threads"] >= 1 and "in_process_threads" not in jb["runs"][0]
    assert "flying in this process on " in ra.stdout and "dask:" not in ra.stdout
    assert "dask: 2 workers (a local cluster on 127.0.0.1)" in rb.stdout
    # progress, then training beside validation
    assert "gen   4/4  flights 72/72  best " in ra.stdout and "flights/s" in ra.stdout
    assert "validation" in ra.stdout and "training" in ra.stdout
    assert (a / "tune_convergence.png").stat().st_size > 10_000 and (a / "tune_front.png").stat().st_size > 10_000
    # tune.json: gains, training and validation numbers, budget, the optimiser's record
    best = ja["result"]["best"]
    assert set(best["gains"]) == {"iasmc.lambda_per_s", "outer_loop.kp", "outer_loop.kd"}
    assert best["validation"]["flights"] == 3 and best["training"]["flights"] == 3
    assert best["training"]["objective"] < 0.5 * ja["result"]["start"]["training"]["objective"]
    assert ja["budget"]["search_flights"] == 72 and ja["optimiser"]["name"] == "de"
    # best.toml is a --config: with the scenario it flies what the tuner flew (validation seed 1001)
    p = load_params("paper-attitude", a / "best.toml")
    assert p.iasmc.lambda_per_s == tuple(best["gains"]["iasmc.lambda_per_s"])
    assert p.scenario.duration_s == 4.0 and p.outer_loop.kd == tuple(best["gains"]["outer_loop.kd"])
    runs = [r.run for r in fly([Flight(p, "iasmc", s) for s in (1001, 1002, 1003)])]
    rmse = sum(sum(r["angles"]["rmse_after_2s_deg"]) for r in runs) / 9
    assert rmse == pytest.approx(best["validation"]["objective"], rel=1e-12)


def test_ctrl_c_then_resume_equals_an_uninterrupted_run_and_a_changed_spec_is_refused(tmp_path, bad):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    here = ["--budget", str(18 * 40), "--no-figures"]  # about 5 s of flying: in this process, the same bytes
    budget = [*here, "--workers", "2"]
    r = run(tune(whole, bad, *here))
    assert r.returncode == 0, r.stderr
    log = open(tmp_path / "cut.log", "w")
    p = subprocess.Popen(
        tune(cut, bad, *budget),
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and "gen   3/40" not in (tmp_path / "cut.log").read_text():
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=60) == 130
    text = (tmp_path / "cut.log").read_text()
    assert (
        "interrupted; after " in text
        and f"--out {cut} --budget 720 --no-figures --workers 2 --resume` continues" in text
    ), text
    done = pq.read_table(cut / "history.parquet")["generation"].to_pylist()
    assert 3 <= max(done) < 40  # stopped part-way, whole generations kept
    assert json.loads((cut / "tune.json").read_text())["status"] == "interrupted"

    changed = run(tune(cut, bad, *budget, "--resume", "--set", "actuator.delay_s=0.01"))
    assert changed.returncode == 2
    err = [line for line in changed.stderr.splitlines() if "warning" not in line]
    assert err == [
        f"sitl-iasmc tune: error: --resume: {cut} holds a different tuning run: params.actuator.delay_s: 0.008 there, 0.01 here"
    ]

    resumed = run(tune(cut, bad, *here, "--resume"))  # in this process (on a worker: the figures test below)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resume: {max(done)} generations already in {cut}" in resumed.stdout
    assert same_history(whole, cut) and best_lines(whole) == best_lines(cut)
    doc = json.loads((cut / "tune.json").read_text())
    assert [x["status"] for x in doc["runs"]] == ["interrupted", "done"] and doc["status"] == "done"


def test_on_a_running_dask_cluster_the_same_results(tmp_path, bad, here, dask_cluster):  # noqa: F811
    client, _workers = dask_cluster
    address = client.scheduler.address
    out = tmp_path / "remote"
    r = run(tune(out, bad, "--budget", "72", "--scheduler", address, "--no-figures"))
    assert r.returncode == 0, r.stderr
    assert f"dask: 2 workers ({address})" in r.stdout
    assert same_history(here[0], out) and best_lines(here[0]) == best_lines(out)


def test_resume_without_figures_removes_the_earlier_runs_figures_once_they_show_another_history(tmp_path, bad, here):
    a = tmp_path / "a"
    shutil.copytree(here[0], a)  # a finished run with its figures (72 flights)
    (a / "notes.png").write_bytes(b"a user's own file")
    drawn = json.loads((a / "tune.json").read_text())["figures"]
    assert drawn == {"files": ["tune_convergence.png", "tune_front.png"], "candidates": drawn["candidates"]}
    # the same budget: the same history, the figures still show it: kept
    same = run(tune(a, bad, "--budget", "72", "--workers", "1", "--resume", "--no-figures"))
    assert same.returncode == 0, same.stderr
    assert "removed the earlier figures" not in same.stdout
    assert (a / "tune_front.png").is_file() and json.loads((a / "tune.json").read_text())["figures"] == drawn
    # more budget: new candidates, the figures would show the run before them: removed, and said
    more = run(tune(a, bad, "--budget", "90", "--workers", "1", "--resume", "--no-figures"))
    assert more.returncode == 0, more.stderr
    said = [line for line in more.stdout.splitlines() if "removed the earlier figures" in line]
    assert said == [
        f"tune: removed the earlier figures tune_convergence.png, tune_front.png from {a}: they showed the history "
        "before this run (figures are derived, not results: a run without --no-figures draws them again)"
    ]
    assert not (a / "tune_convergence.png").exists() and not (a / "tune_front.png").exists()
    assert (a / "notes.png").read_bytes() == b"a user's own file"  # not ours: left alone
    doc = json.loads((a / "tune.json").read_text())
    assert "figures" not in doc and doc["status"] == "done" and doc["budget"]["search_flights"] == 90
