"""`sitl-iasmc bench fleet`'s peer rows (bench/peer.py): present only where crazyflow is, a peer that fails
is a note beside our numbers, and a core this process may not use is one line. No timing is asserted."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest

BENCH = [
    sys.executable,
    "-m",
    "sitl_iasmc",
    "bench",
    "fleet",
    "--sizes",
    "1",
    "--command-flights",
    "0",
    "--repeat",
    "1",
]


def _bench(*extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([*BENCH, *extra], capture_output=True, text=True, timeout=300)


def test_without_crazyflow_the_rows_are_ours_and_the_json_says_why_no_peer():
    if importlib.util.find_spec("crazyflow") is not None:
        pytest.skip("crazyflow is installed here: its rows are measured (`make bench`)")
    p = _bench("--json")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert [row["vehicles"] for row in r["fleet"]] == [1] and r["fleet"][0]["vehicle_s_per_wall_s"] > 0
    assert r["peer"] == [] and "crazyflow is not importable here" in r["peer_skipped"]
    text = _bench("--no-peer")
    assert text.returncode == 0 and "peer rows: skipped (--no-peer)" in text.stdout, text.stdout + text.stderr


def test_a_peer_interpreter_that_fails_is_a_note_and_our_rows_stand(tmp_path):
    broken = tmp_path / "python"
    broken.write_text("#!/bin/sh\necho 'ModuleNotFoundError: No module named crazyflow' >&2\nexit 1\n")
    broken.chmod(0o755)
    p = _bench("--json", "--peer-python", str(broken))
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["fleet"] and r["peer"] == []
    assert r["peer_skipped"] == f"crazyflow at 1 vehicles ({broken}): ModuleNotFoundError: No module named crazyflow"


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity on this system")
def test_a_core_this_process_may_not_use_is_one_line():
    p = _bench("--cpu", "4096")
    assert p.returncode == 2
    assert p.stderr.splitlines()[-1].startswith("sitl-iasmc bench: error: --cpu 4096: not a core this process may use")
