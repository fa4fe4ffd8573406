"""A long flight in flat memory (`sim` streams each flight's record: sitl_iasmc/sim.py `fly`): its
metrics and, with --records, its record written as it flies; only the figures keep a record whole."""

import subprocess
import sys

import numpy as np
import pytest

from sitl_iasmc.record import FlightRecord

pytestmark = pytest.mark.timeout(600)

# Reads the peak RSS of `sim` in its own process, after its work.
PEAK = (
    "import resource, sys; from sitl_iasmc.cli import main; rc = main(sys.argv[1:]); "
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(rc)"
)


def _sim_peak_kb(out, seconds: float, *flags: str) -> int:
    argv = ["sim", "--engine", "scalar", "--no-figures", "--set", f"scenario.duration_s={seconds:g}", "--out", str(out)]
    r = subprocess.run([sys.executable, "-c", PEAK, *argv, *flags], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return int(r.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("flags", [(), ("--records",)], ids=["metrics", "records"])
def test_a_flight_twenty_times_longer_peaks_within_ten_percent_of_the_memory(tmp_path, flags):
    short = _sim_peak_kb(tmp_path / "short", 12.0, *flags)
    long = _sim_peak_kb(tmp_path / "long", 240.0, *flags)
    # (kept whole, as before, the 240 s flight's record alone was 48,000 rows x 50 values x 8 B = 19 MB more)
    assert long < 1.10 * short, (short, long)
    if flags:
        rec = FlightRecord.load(tmp_path / "long" / "records" / "iasmc_seed1.npz")
        assert len(rec.t_s) == 48_000 and np.all(np.diff(rec.t_s) > 0) and rec.duration_s == 240.0
        assert not list((tmp_path / "long" / "records").glob(".*")), "the writer left its scratch files"
