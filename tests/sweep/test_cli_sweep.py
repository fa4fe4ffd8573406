"""`sitl-iasmc sweep`'s bad input: one line each, exit 2, before any worker starts."""

import json
import re

import pytest

from sitl_iasmc.cli import main
from sitl_iasmc.sweep import cluster
from sitl_iasmc.sweep import spec as S


@pytest.fixture(autouse=True)
def no_cluster(monkeypatch):
    def connect(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(cluster, "connect", connect)


def sweep(capsys, *argv):
    code = main(["sweep", "--set", "scenario.duration_s=2", "--no-figures", *argv])
    err = capsys.readouterr().err
    # (`sitl-iasmc: error:` or `sitl-iasmc sweep: error:`, as the command line's prefix reads)
    lines = [re.sub(r"^sitl-iasmc( sweep)?: error: ", "sitl-iasmc: error: ", ln) for ln in err.splitlines()]
    return code, [line for line in lines if "warning:" not in line]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--grid", "iasmc.gama=1,2"], "unknown key iasmc.gama in --grid iasmc.gama=1,2 (did you mean iasmc.gamma?"),
        (
            ["--grid", "iasmc.gamma=1,-2"],
            "iasmc.gamma in --grid iasmc.gamma=1,-2: must be >= 0 (got ",  # (its value as params writes it)
        ),
        (["--grid", "iasmc.gamma="], "--grid iasmc.gamma=: no values"),
        (["--grid", "iasmc.gamma=1", "--grid", "iasmc.gamma=2"], "--grid iasmc.gamma is given twice"),
        (["--seeds", "0"], "--seeds must be >= 1 (got 0)"),
        (["--chunk", "0"], "--chunk must be >= 1 (got 0)"),
        (["--workers", "0"], "--workers must be >= 1 (got 0)"),
        (["--controller", "lqr"], "--controller: unknown controller 'lqr'"),
        (["--set", "airframe.mass_kg=-1"], "airframe.mass_kg in --set airframe.mass_kg=-1: must be > 0"),
        (["--scheduler", "udp://localhost:8786"], "--scheduler udp://localhost:8786: expected an address such as tcp:"),
        (
            ["--scheduler", "tcp://localhost"],
            "--scheduler tcp://localhost: expected an address such as tcp://HOST:8786",
        ),
    ],
)
def test_bad_input_gets_one_line_and_no_worker_starts(capsys, tmp_path, argv, message):
    code, lines = sweep(capsys, "--out", str(tmp_path / "s"), *argv)
    assert code == 2
    assert len(lines) == 1 and lines[0].startswith(f"sitl-iasmc: error: {message}"), lines


def test_resume_needs_a_sweep_there_and_the_same_one(capsys, tmp_path):
    out = tmp_path / "s"
    code, lines = sweep(capsys, "--out", str(out), "--resume")
    assert code == 2 and lines == [
        f"sitl-iasmc: error: --resume: {out} holds no sweep to resume (no readable sweep.json)"
    ]

    other = S.resolve("paper-attitude", None, ["scenario.duration_s=2"], [], ("iasmc",), None, 3)
    (out / "sweep.json").write_text(json.dumps({"spec": {"identity": other.identity()}, "runs": []}))
    code, lines = sweep(capsys, "--out", str(out), "--resume", "--seeds", "5")
    assert code == 2
    assert lines == [
        f"sitl-iasmc: error: --resume: {out} holds a different sweep: seeds 1-3 (3 seeds) there, 1-5 (5 seeds) here"
    ]
    code, lines = sweep(capsys, "--out", str(out), "--resume", "--seeds", "3", "--grid", "iasmc.rho=1,2")
    assert code == 2 and lines[0].endswith("holds a different sweep: grid: iasmc.rho swept here, not there")


def test_a_scheduler_address_takes_dasks_schemes_or_none():
    from sitl_iasmc.sweep.cluster import SweepError, check_address

    for ok in ("tcp://127.0.0.1:8786", "127.0.0.1:8786", "tls://sched.example:8786", "ws://h:1"):
        check_address(ok)  # no error
    for bad in ("udp://h:1", "inproc://h:1", "h", "tcp://h:", "tcp:// h:1"):
        with pytest.raises(SweepError, match="expected an address such as"):
            check_address(bad)
