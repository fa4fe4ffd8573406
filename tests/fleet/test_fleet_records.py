"""The fleet's records streamed as they fly (`sim --records`, fleet engine): each the record the engine
keeps in memory, bit for bit (a diverged flight's ending where it diverged), in a bounded buffer, with no
file held open per flight, and an interruption leaving only whole records."""

import os

import numpy as np
import pytest

from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import load_params
from sitl_iasmc.record import FlightRecord, RecordWriters
from sitl_iasmc.sim import record_meta

SHORT = ["scenario.duration_s=1.5"]
# started spinning with the rotors' answer 200 ms away: lost within the first steps (tests/fleet/test_fleet_equals_scalar.py)
LOST = [*SHORT, "actuator.delay_s=0.2", "disturbance.sigma_nm=0.05", "initial.rates_deg_s=1985,0,0"]


def _flights():
    normal, lost = load_params("paper-attitude", overrides=SHORT), load_params("paper-attitude", overrides=LOST)
    return [Flight(normal, "iasmc", s) for s in range(1, 6)] + [Flight(lost, "iasmc", 1), Flight(normal, "pid", 1)]


def _writers(flights, folder):
    paths = {n: folder / f"{f.controller}_seed{f.seed}_{n}.npz" for n, f in enumerate(flights)}
    metas = {n: FlightRecord(*record_meta(f.params, f.controller, f.seed)).meta() for n, f in enumerate(flights)}
    return paths, RecordWriters(paths, metas, buffer_bytes=1)  # appended to the scratch files at every chunk


def _open_files() -> int:
    return len(os.listdir("/proc/self/fd"))


def test_streamed_records_are_the_kept_ones_bit_for_bit(tmp_path):
    flights = _flights()
    kept = fly(flights, records=range(len(flights)))
    paths, writers = _writers(flights, tmp_path)
    baseline, most = _open_files(), [0]
    add = writers.add

    def counting_add(ns, columns):
        add(ns, columns)
        most[0] = max(most[0], _open_files() - baseline)

    writers.add = counting_add
    streamed = fly(flights, record_sink=writers, threads=2)
    assert len(writers.saved) == len(flights)
    assert most[0] <= 2, f"{most[0]} more files open while streaming {len(flights)} records"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths.values())  # no scratch left
    for n, (k, s) in enumerate(zip(kept, streamed)):
        assert s.record is None and s.run == k.run
        loaded = FlightRecord.load(paths[n])
        assert loaded.meta() == k.record.meta() and list(loaded.data) == list(k.record.data)
        for name, column in k.record.data.items():
            assert np.array_equal(loaded.data[name], column), (n, name)
    lost = FlightRecord.load(paths[5])
    assert 0 < len(lost.t_s) == kept[5].run["flight"]["steps"] < 300  # ends where it diverged


def test_an_interrupted_fleet_leaves_the_ended_records_whole_and_no_scratch(tmp_path):
    flights = _flights()
    paths, writers = _writers(flights, tmp_path)
    batches = []

    def progress(n):
        batches.append(n)
        raise KeyboardInterrupt  # after the first batch of 2

    with pytest.raises(KeyboardInterrupt):
        fly(flights, record_sink=writers, progress=progress, batch_vehicles=2)
    writers.abort()
    assert batches == [2] and len(writers.saved) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in writers.saved)
    for path in writers.saved:
        assert len(FlightRecord.load(path).t_s) == 300
