"""Blocks, tasks and parts: every flight once, in the sweep's order, whatever the tasks and their order."""

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sitl_iasmc.sweep import plan, store
from sitl_iasmc.sweep.task import FLIGHT


def test_blocks_are_fixed_by_the_flight_count_and_tasks_are_whole_blocks():
    bs = plan.blocks(40)
    assert [(b.start, b.stop) for b in bs] == [(0, 16), (16, 32), (32, 40)]
    for size in (1, 16, 17, 100):
        tasks = plan.chunks(bs, size)
        assert [b for t in tasks for b in t] == bs  # every block once, in order
        assert all(len(t) == max(1, -(-size // plan.BLOCK)) for t in tasks[:-1])
    assert plan.missing_blocks(40, set(range(16)) | {20}) == bs[1:]


def test_the_default_task_is_about_a_second_or_more_and_spreads_over_the_workers():
    steps = 2400  # the paper's 12 s flight
    one_s = int(1.0 / (steps * plan.COST_PER_STEP_S))
    assert plan.default_chunk(100_000, steps, 2) == int(4.0 / (steps * plan.COST_PER_STEP_S))
    assert plan.default_chunk(3 * one_s, steps, 2) == one_s  # never below ~1 s, even if a worker idles
    assert plan.default_chunk(10, steps, 2) == 10
    assert one_s <= plan.default_chunk(20 * one_s, steps, 2) <= 4 * one_s


def rows(flights, value=0.5):
    return [{FLIGHT: f, "controller": "iasmc", "seed": f + 1, "angles.rmse_deg.roll": value * f} for f in flights]


def test_merging_keeps_one_row_per_flight_in_flight_order_and_a_fixed_column_order(tmp_path):
    store.write_part(tmp_path, 16, rows(range(16, 24)))
    # a diverged flight first in its part: only its flight columns, the metrics null
    store.write_part(
        tmp_path, 0, [{FLIGHT: 0, "controller": "iasmc", "seed": 1, "flight.diverged": True}, *rows(range(1, 16))]
    )
    store.write_part(tmp_path, 8, rows(range(8, 20)))  # flown twice (a rerun): must not duplicate
    assert store.done_flights(tmp_path) == set(range(24))
    merged, flights = store.merge(store.part_paths(tmp_path), ["controller", "seed"])
    assert list(flights) == list(range(24))
    assert merged.column_names == ["controller", "seed", "angles.rmse_deg.roll", "flight.diverged"]
    assert merged["seed"].to_pylist() == list(range(1, 25))
    assert merged["angles.rmse_deg.roll"].to_pylist() == [None] + [0.5 * f for f in range(1, 24)]
    assert merged["flight.diverged"].to_pylist() == [True] + [None] * 23
    assert merged.schema.field("angles.rmse_deg.roll").type == pa.float64()

    other = tmp_path / "other"
    other.mkdir()
    for first, chunk in ((8, range(8, 24)), (0, range(0, 8))):  # another chunking, in another order
        part = [r for r in rows(chunk)]
        if first == 0:
            part[0] = {FLIGHT: 0, "controller": "iasmc", "seed": 1, "flight.diverged": True}
        store.write_part(other, first, part)
    again, _ = store.merge(store.part_paths(other), ["controller", "seed"])
    assert again.equals(merged)


def test_a_part_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    def broken(table, where):
        open(where, "wb").write(b"PAR1 half")
        raise KeyboardInterrupt

    monkeypatch.setattr(pq, "write_table", broken)
    with pytest.raises(KeyboardInterrupt):
        store.write_part(tmp_path, 0, rows(range(4)))
    assert store.part_paths(tmp_path) == []
    store.remove_unfinished(tmp_path)
    assert list((tmp_path / store.PARTS).iterdir()) == []


def test_a_measured_cost_sizes_the_tasks_to_their_seconds():
    """#19: --controller all costs about 7 us a step here, not the 2 us guessed: tasks stay 1-4 s."""
    steps = 2400
    slow = 7.0e-6
    assert plan.default_chunk(4000, steps, 2, slow) == int(4.0 / (steps * slow))  # ~238 flights: 4 s, not 14
    assert plan.default_chunk(4000, steps, 2, slow) * steps * slow <= 4.0
    assert plan.default_chunk(4000, steps, 2, slow) < plan.default_chunk(4000, steps, 2)
