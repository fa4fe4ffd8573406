"""A flight streamed as it flies (sitl_iasmc.sim.fly): the same record, the same metrics to the bit, and
memory that does not grow with the flight (issue: a flight of an hour in flat memory)."""

import json
import os

import numpy as np
import pytest

from sitl_iasmc import metrics
from sitl_iasmc.params import load_params
from sitl_iasmc.record import SPOOL_BUFFER_BYTES, FlightRecord, RecordWriter
from sitl_iasmc.sim import fly, simulate


def _short(seconds: float, scenario: str = "paper-attitude"):
    return load_params(scenario, overrides=[f"scenario.duration_s={seconds}"])


def test_chunks_join_into_the_whole_record_and_give_its_metrics_bit_for_bit():
    params = _short(25.0)  # 5,000 steps: a whole chunk of 4,096 and a part
    chunks = []
    acc = metrics.FlightMetrics(1, params.scenario.control_dt_s, params.lost_control)

    def sink(rows):
        chunks.append(rows)
        acc.add({k: v[:, None] for k, v in rows.items() if k in acc.COLUMNS}, rows["t_s"])

    flown = fly(params, "iasmc", 3, sink)
    assert [len(c["t_s"]) for c in chunks] == [metrics.RECORD_CHUNK_STEPS, 5000 - metrics.RECORD_CHUNK_STEPS]
    assert flown.steps == 5000 and not flown.diverged
    whole, _ = simulate(params, "iasmc", 3)
    for name, column in whole.data.items():
        assert np.array_equal(np.concatenate([c[name] for c in chunks]), column), name
    streamed = metrics.run_of(acc, *whole.meta().values())
    assert json.dumps(streamed) == json.dumps(metrics.run_metrics(whole))  # every bit, NaN and null alike
    assert acc.lost_control(0) == metrics.lost_control(whole, params.lost_control)


def test_a_diverged_flight_streams_up_to_the_step_it_was_lost():
    """(Started spinning at 1985 deg/s with the rotors' answer 200 ms away: lost at step 37,
    tests/fleet/test_fleet_equals_scalar.py.)"""
    overrides = ["scenario.duration_s=4", "actuator.delay_s=0.2", "disturbance.sigma_nm=0.05"]
    params = load_params("paper-attitude", overrides=[*overrides, "initial.rates_deg_s=1985,0,0"])
    rows = []
    flown = fly(params, "iasmc", 1, rows.append, chunk_steps=16)
    whole, _ = simulate(params, "iasmc", 1)
    assert flown.diverged and whole.diverged
    assert flown.steps == len(whole.t_s) == sum(len(r["t_s"]) for r in rows) == 37
    assert [len(r["t_s"]) for r in rows] == [16, 16, 5]


@pytest.mark.parametrize("buffer_bytes", [SPOOL_BUFFER_BYTES, 1000], ids=["default", "flushed-often"])
def test_the_record_writer_writes_what_save_writes_and_an_abort_leaves_nothing(tmp_path, buffer_bytes):
    record, _ = simulate(_short(9.0), "pid", 2)
    record.save(tmp_path / "saved.npz")
    writer = RecordWriter(tmp_path / "streamed.npz", buffer_bytes)
    files = len(os.listdir("/proc/self/fd"))
    for a in range(0, len(record.t_s), 500):
        writer.add({k: v[a : a + 500] for k, v in record.data.items()})
        assert len(os.listdir("/proc/self/fd")) == files  # none held open between chunks
    writer.close(record.meta())
    a, b = FlightRecord.load(tmp_path / "saved.npz"), FlightRecord.load(tmp_path / "streamed.npz")
    assert a.meta() == b.meta() and list(a.data) == list(b.data)
    assert all(np.array_equal(a.data[k], b.data[k]) for k in a.data)

    cut = RecordWriter(tmp_path / "cut.npz", buffer_bytes)
    for a in range(0, len(record.t_s), 500):
        cut.add({k: v[a : a + 500] for k, v in record.data.items()})
    cut.close(record.meta(), rows=1234)
    c = FlightRecord.load(tmp_path / "cut.npz")
    assert all(np.array_equal(c.data[k], v[:1234]) for k, v in record.data.items())
    (tmp_path / "cut.npz").unlink()

    half = RecordWriter(tmp_path / "half.npz")
    half.add({k: v[:100] for k, v in record.data.items()})
    half.abort()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["saved.npz", "streamed.npz"]
