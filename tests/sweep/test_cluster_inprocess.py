"""cluster.fly on a Dask cluster inside this process (threads, in-process transport: no sockets), and
with no Dask at all (cluster.InProcess, a small sweep's): rows come back keyed by chunk, and a task that
fails ends the sweep with one line naming its flights."""

import pytest

from sitl_iasmc.params import load_params
from sitl_iasmc.sweep import cluster
from sitl_iasmc.sweep.task import FLIGHT, Chunk, fly_chunk


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    lc = LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address="127.0.0.1:0")
    c = Client(lc, set_as_default=False)
    assert c.scheduler.address.startswith("inproc://")
    yield c
    c.close()
    lc.close()


def chunk(first, controller="iasmc", n=3):
    p = load_params("paper-attitude", None, ["scenario.duration_s=1"])
    return Chunk(((tuple((first + i, 0, controller, 1 + i) for i in range(n))),), {0: p})


def test_rows_come_back_for_each_chunk_equal_to_flying_it_here(client):
    chunks = [chunk(0), chunk(3)]
    got = {}
    cluster.fly(client, chunks, "t1", lambda ch, rows: got.__setitem__(ch.flights[0], rows))
    assert sorted(got) == [0, 3]
    assert got[0] == fly_chunk(chunks[0]) and [r[FLIGHT] for r in got[3]] == [3, 4, 5]


def test_identical_tasks_of_two_sweeps_are_both_flown(client):
    seen = []
    cluster.fly(client, [chunk(0)], "a", lambda _ch, rows: seen.append(rows))
    cluster.fly(client, [chunk(0)], "b", lambda _ch, rows: seen.append(rows))
    assert len(seen) == 2 and seen[0] == seen[1]


def test_a_failing_task_ends_the_sweep_in_one_line(client):
    with pytest.raises(cluster.SweepError) as err:
        cluster.fly(client, [chunk(0), chunk(3, controller="nope")], "t2", lambda _ch, _rows: None)
    msg = str(err.value)
    assert msg.startswith("the task flying flights 3-5 failed: ") and "nope" in msg and "\n" not in msg


def test_small_work_without_workers_or_a_scheduler_flies_here_the_same_rows():
    """Under IN_PROCESS_S of measured flying, and only with neither --workers nor --scheduler, no cluster
    starts: the chunks fly in order in this process, on threads, with the rows a worker returns."""
    from sitl_iasmc.sweep.plan import IN_PROCESS_S

    assert cluster.in_process(None, None, IN_PROCESS_S / 2)
    assert not cluster.in_process(None, None, IN_PROCESS_S)  # big enough for a cluster
    assert not cluster.in_process(None, None, None)  # not measured: a cluster, as before
    assert not cluster.in_process(1, None, 0.1) and not cluster.in_process(None, "tcp://127.0.0.1:8786", 0.1)
    chunks = [chunk(0), chunk(3)]
    got = []
    with cluster.connect(None, None, 0.1) as here:
        assert isinstance(here, cluster.InProcess) and here.threads >= 1
        assert cluster.worker_count(here) == 0 and here.run(lambda: "v") == {"this process": "v"}
        cluster.fly(here, chunks, "t3", lambda ch, rows: got.append((ch.flights[0], rows)))
    assert [f for f, _ in got] == [0, 3]
    assert got[0][1] == fly_chunk(chunks[0]) and got[1][1] == fly_chunk(chunks[1], threads=2)


def test_a_failing_task_here_ends_the_sweep_in_the_same_one_line():
    here = cluster.InProcess(1)
    seen = []
    with pytest.raises(cluster.SweepError) as err:
        cluster.fly(here, [chunk(0), chunk(3, controller="nope")], "t4", lambda ch, _rows: seen.append(ch))
    msg = str(err.value)
    assert msg.startswith("the task flying flights 3-5 failed: ") and "nope" in msg and "\n" not in msg
    assert len(seen) == 1  # the chunk before it was handed on
