"""Sweeps: Monte Carlo over seeds and grids over parameters, flown by the fleet engine in tasks on a
Dask cluster (`sitl-iasmc sweep`).

spec.py resolves what to fly (grid, controllers, seeds); plan.py cuts it into blocks and tasks;
task.py is what a worker runs; cluster.py submits the tasks and hands back their rows; store.py keeps
the rows on disk and merges them into results.parquet; stats.py and verdicts.py summarise them.
"""
