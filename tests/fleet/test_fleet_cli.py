"""`sitl-iasmc sim --engine fleet|scalar|auto` through the real command line."""

import json
import math
import subprocess
import sys

from sitl_iasmc.control import registry
from tests.fleet.test_fleet_equals_scalar import GROUPS

CONTROLLERS = registry.names()


def sim(*args):
    return subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", "sim", *args], capture_output=True, text=True, timeout=600
    )


def test_the_fleet_writes_the_scalar_engines_metrics(tmp_path):
    common = ["--controller", "all", "--seeds", "3", "--set", "scenario.duration_s=4", "--no-figures"]
    fleet = sim(*common, "--engine", "fleet", "--out", str(tmp_path / "f"))
    scalar = sim(*common, "--engine", "scalar", "--out", str(tmp_path / "s"))
    assert fleet.returncode == 0 and scalar.returncode == 0, fleet.stderr + scalar.stderr
    f = json.loads((tmp_path / "f" / "metrics.json").read_text())
    s = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert f["timing"]["engine"] == "fleet" and s["timing"]["engine"] == "scalar"
    assert f["timing"]["flights"] == 3 * len(CONTROLLERS)
    assert [(r["controller"], r["seed"]) for r in f["runs"]] == [(r["controller"], r["seed"]) for r in s["runs"]]
    for a, b in zip(s["runs"], f["runs"]):
        assert "timing" not in b  # the fleet times the fleet, not a flight
        assert a["flight"] == b["flight"]
        for group in GROUPS:
            for key, want in a[group].items():
                for x, y in zip(
                    want if isinstance(want, list) else [want],
                    b[group][key] if isinstance(want, list) else [b[group][key]],
                ):
                    assert (x is None and y is None) or math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12), (group, key)
    assert "3 seeds per controller" in fleet.stdout  # the summary table


def test_a_bad_parameter_stops_the_fleet_before_it_flies_with_the_sets_error(tmp_path):
    for engine in ("fleet", "scalar"):
        proc = sim("--engine", engine, "--seeds", "500", "--set", "iasmc.gamma=-1", "--out", str(tmp_path / engine))
        assert proc.returncode == 2
        assert proc.stderr.strip().splitlines()[-1] == (
            "sitl-iasmc sim: error: iasmc.gamma in --set iasmc.gamma=-1: must be >= 0 (got [-1.0, -1.0, -1.0])"
        ), proc.stderr
        assert not (tmp_path / engine / "metrics.json").exists()


def test_auto_picks_the_fleet_for_many_flights_and_records_only_when_asked(tmp_path):
    proc = sim("--seeds", "30", "--set", "scenario.duration_s=2", "--no-figures", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["timing"]["engine"] == "fleet" and len(doc["runs"]) == 30
    assert not (tmp_path / "records").exists()
    proc = sim(
        "--seeds",
        "2",
        "--engine",
        "fleet",
        "--records",
        "--set",
        "scenario.duration_s=1",
        "--no-figures",
        "--out",
        str(tmp_path / "with-records"),
    )
    assert proc.returncode == 0, proc.stderr
    records = sorted(p.name for p in (tmp_path / "with-records" / "records").glob("*.npz"))
    assert records == ["iasmc_seed1.npz", "iasmc_seed2.npz"]
