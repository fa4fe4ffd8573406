"""`sitl-iasmc report` of real tlogs, as a user meets them: two real flights (`run --seeds 2`) recorded by
the ground station process, one file cut to its first 10 % of bytes, two appended into one file, and a
figure that cannot be written."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.timeout(240)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=240)


@pytest.fixture(scope="module")
def tlogs(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    proc = cli("run", "--out", str(out), "--seeds", "2", "--set", "scenario.duration_s=2", "--no-figures")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return [out / "flights" / f"iasmc_seed{s}" / "flight.tlog" for s in (1, 2)]


def test_a_whole_tlog_reports_without_a_warning(tlogs, tmp_path):
    proc = cli("report", str(tlogs[0]), "--out", str(tmp_path), "--no-figures")
    assert proc.returncode == 0 and "warning" not in proc.stderr + proc.stdout, proc.stderr
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["tlog"] == {"file": str(tlogs[0]), "flights": 1, "flight": 1, "warnings": []}
    assert doc["runs"][0]["duration_s"] == pytest.approx(2.0)


def test_the_first_10_percent_of_a_tlog_says_it_holds_only_part_of_the_flight(tlogs, tmp_path):
    raw = tlogs[0].read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(raw[: len(raw) // 10])
    proc = cli("report", str(cut), "--out", str(tmp_path / "rep"), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    run = json.loads((tmp_path / "rep" / "metrics.json").read_text())["runs"][0]
    assert 0 < run["duration_s"] < 0.5
    assert proc.stderr.splitlines() == [
        f"report: warning: the log ends early: it holds only {run['duration_s']:.2f} s of the flight and not its "
        "end (no 'SIM COMPLETE' from the vehicle): cut short, or recording stopped first"
    ]


def test_two_flights_in_one_tlog_report_the_last_and_flight_n_picks_one(tlogs, tmp_path):
    both = tmp_path / "both.tlog"
    both.write_bytes(tlogs[0].read_bytes() + tlogs[1].read_bytes())  # as the ground station appends
    proc = cli("report", str(both), "--out", str(tmp_path / "last"), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    assert (
        "report: this tlog holds 2 flights; reporting flight 2, the last (use --flight N for another: "
        "1: iasmc seed 1, 2.00 s; 2: iasmc seed 2, 2.00 s)"
    ) in proc.stdout.splitlines()
    assert json.loads((tmp_path / "last" / "metrics.json").read_text())["runs"][0]["seed"] == 2
    first = cli("report", str(both), "--out", str(tmp_path / "first"), "--no-figures", "--flight", "1")
    assert first.returncode == 0, first.stderr
    assert "reporting flight 1 (use --flight N for another" in first.stdout
    one = cli("report", str(tlogs[0]), "--out", str(tmp_path / "alone"), "--no-figures")
    assert one.returncode == 0
    a, b = (json.loads((tmp_path / d / "metrics.json").read_text())["runs"][0] for d in ("first", "alone"))
    assert (a["seed"], a["angles"], a["torque"]) == (b["seed"], b["angles"], b["torque"])  # the very flight
    wrong = cli("report", str(both), "--out", str(tmp_path / "wrong"), "--flight", "3")
    assert wrong.returncode == 2
    assert wrong.stderr.splitlines() == [f"sitl-iasmc report: error: --flight 3: {both} holds 2 flights: give 1 to 2"]


def test_a_figure_that_cannot_be_written_is_one_line_naming_it(tlogs, tmp_path):
    (tmp_path / "fig4_rates.png").mkdir()  # a folder where the figure goes: the file system refuses it
    proc = cli("report", str(tlogs[1]), "--out", str(tmp_path))
    assert proc.returncode == 2
    (line,) = proc.stderr.splitlines()  # main()'s one line: `sitl-iasmc[ report]: error: ...`
    assert line.startswith("sitl-iasmc") and line.endswith(
        f": error: cannot write the figure {tmp_path / 'fig4_rates.png'}: Is a directory"
    ), line
    assert (tmp_path / "metrics.json").is_file() and (tmp_path / "fig3_angle_errors.png").is_file()
    assert not list(tmp_path.glob(".*.part"))
