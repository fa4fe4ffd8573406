"""`sitl-iasmc bench`: the load it measured beside the numbers, and a warning only when the machine is busy
for its number of cores. The benchmark itself is replaced by a stub: no flight, no timing asserted."""

import json
import os

import pytest

import sitl_iasmc.bench as bench_pkg
from sitl_iasmc.bench import sim as bench_sim
from sitl_iasmc.cli import main

pytestmark = pytest.mark.unit

STUB = {
    "simulated_s": 12.0,
    "runs": 1,
    "wall_s": 1.0,
    "wall_s_min": 1.0,
    "wall_s_max": 1.0,
    "steps": 2400,
    "steps_per_s": 2400.0,
    "physics_steps_per_s": 12000.0,
    "realtime_factor": 12.0,
}


@pytest.fixture
def machine(monkeypatch):
    """Set the machine's 1-minute load and cores; bench sim returns STUB at once."""
    monkeypatch.setattr(bench_sim, "run", lambda _args: dict(STUB))

    def set_(load, cores):
        monkeypatch.setattr(os, "getloadavg", lambda: (load, 0.0, 0.0))
        monkeypatch.setattr(bench_pkg, "cores", lambda: cores)

    return set_


@pytest.mark.parametrize(
    ("load", "cores", "busy"),
    [(0.6, 2, False), (1.0, 2, False), (1.3, 2, True), (0.6, 1, True), (3.9, 8, False), (4.1, 8, True)],
)
def test_busy_is_the_load_against_the_cores(machine, capsys, load, cores, busy):
    machine(load, cores)
    assert main(["bench", "sim", "--repeat", "1"]) == 0
    out, err = capsys.readouterr()
    said = f"load {load:.1f} on {cores} core{'s' * (cores != 1)}"
    assert said in out.splitlines()[0]  # beside the numbers, busy or not
    assert "bench sim: paper-attitude" in out
    warning = f"sitl-iasmc: warning: machine busy: {said}; numbers may be slow\n"
    assert err == (warning if busy else "")


def test_the_json_carries_the_load_it_measured(machine, capsys):
    machine(1.3, 2)
    assert main(["bench", "sim", "--repeat", "1", "--json"]) == 0
    out, err = capsys.readouterr()
    result = json.loads(out)  # stdout stays one JSON object: the warning is on stderr
    assert result["load_1min"] == 1.3 and result["cores"] == 2 and result["steps"] == 2400
    assert "machine busy" in err


def test_no_load_average_is_said_so_and_not_called_busy(monkeypatch):
    def no_load():
        raise OSError("no load average")

    monkeypatch.setattr(os, "getloadavg", no_load)
    m = bench_pkg.load()
    assert m["load_1min"] is None and bench_pkg.busy(m) == ""
    assert bench_pkg.load_text(m).startswith("load unknown on ")
