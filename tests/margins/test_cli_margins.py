"""`sitl-iasmc margins` end to end on a Dask cluster inside this process (the sweep's tasks, no worker
processes), with tiny settings: margins.json, the table, the figure; the known delay margins; bad input
in one line before any cluster starts; Ctrl-C says what was kept."""

import contextlib
import json

import pytest

from sitl_iasmc.cli import main
from sitl_iasmc.margins.perturbations import PERTURBATIONS
from sitl_iasmc.sweep import batch, cluster

TINY = ["--seeds", "2", "--set", "scenario.duration_s=4", "--workers", "1"]


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    lc = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    c = Client(lc, set_as_default=False)
    yield c
    c.close()
    lc.close()


@pytest.fixture
def in_process(monkeypatch, client):
    started = []

    @contextlib.contextmanager
    def connect(workers=None, scheduler=None, work_s=None):
        started.append((workers, scheduler))
        yield client

    monkeypatch.setattr(cluster, "connect", connect)
    return started


@pytest.fixture
def no_cluster(monkeypatch):
    def connect(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(cluster, "connect", connect)


def margins(capsys, *argv):
    code = main(["margins", *argv])
    out, err = capsys.readouterr()
    return code, out, [line for line in err.splitlines() if "warning:" not in line]


def test_the_tuned_iasmc_loses_control_below_16_ms_of_delay(capsys, tmp_path, in_process):
    out = tmp_path / "m"
    code, text, err = margins(
        capsys, "--scenario", "paper-attitude-tuned", "--controller", "iasmc", *TINY, "--out", str(out)
    )
    assert code == 0, err
    assert in_process == [(1, None)]
    doc = json.loads((out / "margins.json").read_text())
    assert doc["status"] == "done" and doc["scenario"] == "paper-attitude-tuned" and doc["controllers"] == ["iasmc"]
    assert doc["seeds"] == {"first": 1, "count": 2} and doc["bound"] == 2.0
    m = doc["margins"]["iasmc"]
    assert m["nominal"]["flights"] == 2 and m["nominal"]["lost_control"] == 0
    assert set(m["perturbations"]) == {p.name for p in PERTURBATIONS}
    delay = m["perturbations"]["delay"]
    # the grid is the physics step (1 ms), at which the engine applies the commands, not 0.5 ms
    assert delay["status"] == "found" and not delay["capped"] and delay["resolution"] == 0.001
    assert 0.008 < delay["margin"] < 0.016  # it oscillates at 14-16 ms
    assert delay["lost_at"] == pytest.approx(delay["margin"] + 0.001)
    flown = {f["value"]: f for f in delay["flown"]}
    assert flown[delay["margin"]]["keeps_control"] and not flown[delay["lost_at"]]["keeps_control"]
    limit = "lost_control" if flown[delay["lost_at"]]["lost_control"] else "rmse_bound"
    assert delay["limited_by"] == limit == flown[delay["lost_at"]]["failure"]
    for f in delay["flown"]:
        assert set(f["rmse_deg"]) == {"roll", "pitch", "yaw"} and f["flights"] == 2
        assert f["set"] == f"truth.actuator.delay_s={f['value']!r}"
        assert f["lost_control"] >= f["diverged"] >= 0
        bound = all(f["rmse_deg"][a] <= 2 * m["nominal"]["rmse_deg"][a] for a in ("roll", "pitch", "yaw"))
        assert f["keeps_control"] == (bound and f["lost_control"] == 0)
    total = 2 + sum(len(p["flown"]) for p in m["perturbations"].values()) * 2
    assert doc["search"]["flights"] == total
    assert (out / "margins.png").stat().st_size > 10_000
    assert (out / ".sitl-iasmc-outputs").read_text().split() == ["margins.json", "margins.png"]
    row = next(line for line in text.splitlines() if line.startswith("│ iasmc"))
    mark = "L" if limit == "lost_control" else "B"
    assert "[ms]" in text and "nominal 8" in text and f" {delay['margin'] * 1e3:.0f} ({mark}) " in row
    assert "(L) some seed lost control" in text and "the EKF estimates it" in " ".join(text.split())


def test_the_paper_gain_iasmc_takes_more_than_20_ms(capsys, tmp_path, in_process):
    out = tmp_path / "m"
    code, _, err = margins(
        capsys, "--scenario", "paper-attitude", "--controller", "iasmc", *TINY, "--out", str(out), "--no-figures"
    )
    assert code == 0, err
    delay = json.loads((out / "margins.json").read_text())["margins"]["iasmc"]["perturbations"]["delay"]
    assert delay["margin"] > 0.02
    assert not (out / "margins.png").exists()


def test_ctrl_c_says_what_was_flown_and_keeps_the_brackets(capsys, tmp_path, in_process, monkeypatch):
    real, calls = batch.fly, []

    def fly(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "fly", fly)
    out = tmp_path / "m"
    code, _, err = margins(capsys, "--controller", "pid", *TINY, "--out", str(out))
    assert code == 130
    flights = 2 + 6 * len(PERTURBATIONS) * 2  # the nominal and every ladder, 2 seeds each
    doc = json.loads((out / "margins.json").read_text())
    assert doc["status"] == "interrupted" and doc["search"]["rounds"] == 1
    left = sum(p["status"] == "searching" for p in doc["margins"]["pid"]["perturbations"].values())
    assert 0 < left < len(PERTURBATIONS)  # (some reach their cap in the ladder)
    assert err == [
        f"sitl-iasmc margins: interrupted; after 1 round ({flights} flights); {out / 'margins.json'} holds the "
        f"brackets so far ({left} of {len(PERTURBATIONS)} searches unfinished); margins does not resume: run it again"
    ]
    assert len(doc["margins"]["pid"]["perturbations"]["delay"]["flown"]) == 6


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--controller", "lqr"],
            "--controller: unknown controller 'lqr' (known: iasmc, smc, pid, esmc; or module.path:Name",
        ),
        (["--controller", "iasmc", "--seeds", "0"], "--seeds must be >= 1 (got 0)"),
        (["--controller", "iasmc", "--bound", "1"], "--bound must be > 1 (got 1)"),
        (["--controller", "iasmc", "--bound", "0.5"], "--bound must be > 1 (got 0.5)"),
        (["--controller", "iasmc", "--bound", "nan"], "--bound must be > 1 (got nan)"),
        (["--controller", "iasmc", "--workers", "0"], "--workers must be >= 1 (got 0)"),
        (["--controller", "all", "--scenario", "nope"], "unknown scenario"),
        (["--controller", "all", "--set", "truth.actuator.dealy_s=0.01"], "unknown key truth.actuator.dealy_s"),
        (["--controller", "iasmc", "--scheduler", "udp://h:1"], "--scheduler udp://h:1: expected an address such as"),
    ],
)
def test_bad_input_gets_one_line_and_no_cluster(capsys, tmp_path, no_cluster, argv, message):
    code, _, err = margins(capsys, *argv, "--out", str(tmp_path / "m"))
    assert code == 2
    assert len(err) == 1 and err[0].startswith(f"sitl-iasmc margins: error: {message}"), err
    assert not (tmp_path / "m").exists()


def test_the_controller_is_required(capsys, no_cluster):
    with pytest.raises(SystemExit) as exit_:
        main(["margins", "--seeds", "2"])
    assert exit_.value.code == 2 and "--controller" in capsys.readouterr().err
