"""The command line as a user runs it: real subprocesses, real files. (In-process `main([...])` tests of
the command line: tests/sitl_iasmc/test_cli_*.py.)"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl_iasmc import __version__
from sitl_iasmc.control import registry
from sitl_iasmc.metrics import SCHEMA
from tests.integration.peers import interruptible

CONTROLLERS = registry.names()


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def test_help_lists_the_commands():
    proc = run("--help")
    assert proc.returncode == 0
    assert "sim" in proc.stdout and "bench" in proc.stdout
    assert run("sim", "--help").returncode == 0


def test_bad_flag_and_bad_choice_exit_2():
    proc = run("sim", "--no-such-flag")
    assert proc.returncode == 2
    assert proc.stderr == "sitl-iasmc sim: error: unrecognised --no-such-flag (see sitl-iasmc sim --help)\n"
    proc = run("sim", "--controller", "lqr")
    assert proc.returncode == 2 and "unknown controller 'lqr' (known: iasmc, smc, pid, esmc" in proc.stderr
    proc = run("sim", "--scenario", "nope", "--no-figures")
    assert proc.returncode == 2 and "unknown scenario 'nope'" in proc.stderr


def test_sim_all_writes_metrics_figures_records_and_prints_the_claims(tmp_path):
    out = tmp_path / "run"
    proc = run("sim", "--controller", "all", "--records", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["schema"] == SCHEMA
    assert [r["controller"] for r in doc["runs"]] == list(CONTROLLERS)
    run0 = doc["runs"][0]
    for group in ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only", "timing"):
        assert group in run0
    assert run0["mode"] == "inprocess" and run0["duration_s"] == 12.0 and run0["control_dt_s"] == 0.005
    assert set(run0["timing"]) >= {"wall_s", "steps", "steps_per_s", "realtime_factor"}
    names = {p.name for p in out.glob("*.png")}
    for n in (
        "fig2_angles",
        "fig3_angle_errors",
        "fig4_rates",
        "fig5_rate_errors",
        "fig6_rms",
        "fig7_torques",
        "fig8_effort",
        "fig9_sliding",
    ):
        assert all(f"{n}_{c}.png" in names for c in CONTROLLERS), n
    assert "fig10_gains_iasmc.png" in names and "fig10_gains_smc.png" in names
    assert "fig10_gains_pid.png" not in names  # a PID has no adaptive gain
    assert {
        "ekf_estimates.png",
        "ekf_errors.png",
        "ekf_bias.png",
        "compare_angle_errors.png",
        "compare_torques.png",
        "compare_sliding.png",
    } <= names
    assert all((out / n).stat().st_size > 10_000 for n in names)
    assert len(list((out / "records").glob("*.npz"))) == len(CONTROLLERS)
    assert "claims" in proc.stdout and "reproduced" in proc.stdout and "IASMC" in proc.stdout
    info = json.loads((out / "params.json").read_text())
    assert info["params"]["scenario"]["name"] == "paper-attitude"
    assert info["command"] == f"sitl-iasmc sim --controller all --records --out {out}"
    assert doc["timing"]["engine"] == "scalar" and doc["timing"]["flights"] == len(
        CONTROLLERS
    )  # 48 s of flight: below auto's mark
    assert [r["flight"]["diverged"] for r in doc["runs"]] == [False] * len(CONTROLLERS)


def test_multi_seed_runs_one_record_per_controller_and_seed(tmp_path):
    proc = run(
        "sim", "--seeds", "3", "--seed", "5", "--set", "scenario.duration_s=1", "--no-figures", "--out", str(tmp_path)
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert [r["seed"] for r in doc["runs"]] == [5, 6, 7]
    assert not list(tmp_path.glob("*.png"))
    assert not (tmp_path / "records").exists()  # per-step records only with --records
    assert "mean of 3 seeds" in proc.stdout and "3 seeds per controller" in proc.stdout  # the summary too


@pytest.mark.parametrize("what", ["sim"])
def test_bench_json_has_the_promised_keys(what):
    proc = run("bench", what, "--repeat", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert {"wall_s", "steps_per_s", "realtime_factor"} <= set(result)
    assert result["steps"] == 2400 and result["wall_s"] > 0


def test_bench_refuses_a_repeat_below_one_in_one_line_of_its_own():
    proc = run("bench", "sim", "--repeat", "0", timeout=60)
    assert proc.returncode == 2
    assert (
        proc.stderr
        == "sitl-iasmc bench: error: argument --repeat: must be >= 1 (got 0) (see sitl-iasmc bench --help)\n"
    )


def test_output_paths_and_urls_are_checked_before_any_work_with_one_line(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    cases = [
        (("gcs", "--headless", "--tlog", str(tmp_path), "--duration", "1"), "--tlog", "is a folder"),
        (("gcs", "--headless", "--report", str(a_file), "--duration", "1"), "--report", "is a file, not a folder"),
        (
            (
                "faults",
                "--listen",
                "udpin:127.0.0.1:1",
                "--forward",
                "udpout:127.0.0.1:2",
                "--stats",
                str(a_file / "x.json"),
            ),
            "--stats",
            "is a file, not a folder",  # (its folder would be a_file)
        ),
        (("probe", "--connect", "udpin:127.0.0.1:14600"), "--connect", "takes udpout:HOST:PORT"),
        (("probe", "--timeout", "-1"), "--timeout", "must be > 0"),
        (("run", "--faults", ""), "--faults", "an empty spec"),
        (("vehicle", "--health", "udpout:127.0.0.1:5"), "--health", "udpin:HOST:PORT"),
        # URLs go through the link's own check (check_url), named by their flag
        (("vehicle", "--offboard", "udpout:127.0.0.1:0"), "--offboard", "'udpout:127.0.0.1:0'"),
        (("controller", "--gcs", "udpout:127.0.0.1:x"), "--gcs", "'udpout:127.0.0.1:x'"),
        (("gcs", "--listen", "nonsense"), "--listen", "'nonsense'"),
        (("param", "--connect", "nonsense", "list"), "--connect", "'nonsense'"),
    ]
    for args, flag, words in cases:
        proc = run(*args, timeout=60)
        assert proc.returncode == 2 and flag in proc.stderr and words in proc.stderr, (args, proc.stderr)
        assert "Traceback" not in proc.stderr


def test_a_udp_port_taken_by_another_process_is_refused(tmp_path):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as pymavlink binds: would let a second one in
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        proc = run("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none", timeout=60)
    assert proc.returncode == 2 and f"port {port} is already in use by another process" in proc.stderr, proc.stderr


@pytest.mark.parametrize("command", ["sim", "run", "params", "bench sim", "param list"])
def test_a_bad_flag_is_one_line_naming_the_command_not_the_top_level(command):
    proc = run(*command.split(), "--bogus", timeout=60)
    name = command.split()[0]
    assert proc.returncode == 2
    assert proc.stderr == f"sitl-iasmc {name}: error: unrecognised --bogus (see sitl-iasmc {name} --help)\n"


def test_every_entry_point_reaches_the_same_command_line():
    exe = Path(sys.executable).parent / "sitl-iasmc"  # the console script pyproject installs
    script = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert script.returncode == 0 and script.stdout.strip() == f"sitl-iasmc {__version__}"
    for module, command in (("vehicle", "vehicle"), ("groundstation", "gcs")):
        proc = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0 and proc.stdout.startswith(f"usage: sitl-iasmc {command} "), module


def test_an_interrupted_sim_says_how_far_it_got_and_what_it_kept(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_iasmc", "sim", "--seeds", "50", "--set", "scenario.duration_s=3", "--records"]
        + ["--engine", "scalar"]
        + ["--no-figures", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=interruptible,
    )
    try:
        deadline = time.monotonic() + 120  # two files: the first is then complete (the second may be half)
        while len(list(tmp_path.glob("records/*.npz"))) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    kept = len(list(tmp_path.glob("records/*.npz")))  # a record being written when stopped is removed
    assert proc.returncode == 130 and 1 <= kept < 50, err
    assert not list(tmp_path.glob("records/.*")), "the record being written left its scratch files"
    said = [line for line in err.splitlines() if not line.startswith("sitl-iasmc: warning: ")]  # (the yaw limit)
    assert said == [
        f"sitl-iasmc sim: interrupted; after {kept} of 50 flights; kept in {tmp_path}: "
        f"{kept} flight record{'s' if kept > 1 else ''} in records/; no metrics.json"
    ]
    assert "sitl-iasmc: warning: actuator.torque_limit_nm yaw 0.4 N m exceeds what the rotors give" in err
    assert not (tmp_path / "metrics.json").exists()
    # what it kept is listed: a sim into the folder keeps it unless told to replace it
    proc = run("sim", "--set", "scenario.duration_s=0.5", "--records", "--no-figures", "--out", str(tmp_path))
    assert proc.returncode == 2 and "holds an earlier run's results (records/)" in proc.stderr, proc.stderr
    proc = run(
        "sim", "--set", "scenario.duration_s=0.5", "--records", "--no-figures", "--overwrite", "--out", str(tmp_path)
    )
    assert proc.returncode == 0 and f"removed the previous run's {kept} entr" in proc.stderr, proc.stderr
    assert [p.name for p in tmp_path.glob("records/*.npz")] == ["iasmc_seed1.npz"]


def test_sim_on_four_seeds_prints_both_tables_with_warnings_as_errors(tmp_path):
    # seed 2 never settles within 0.5 deg on roll: the case that warned
    proc = subprocess.run(
        [sys.executable, "-W", "error", "-m", "sitl_iasmc", "sim", "--controller", "iasmc", "--seeds", "4"]
        + ["--out", str(tmp_path), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Warning" not in proc.stderr, proc.stderr
    assert "within 0.5 deg from [s], - never" in proc.stdout and "rate RMSE [deg/s]" in proc.stdout
    assert "The paper's claims" in proc.stdout and "mean of 4 seeds" in proc.stdout
    assert "(1 of 4 seeds" in proc.stdout  # the never-settling seed, counted (the cell wraps after it)


def test_cli_exits_2_with_a_one_line_error():
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", "sim", "--set", "airframe.mass_kg=-1", "--no-figures"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "airframe.mass_kg" in lines[0] and "--set" in lines[0]
