"""Sweeps: Monte Carlo over seeds and grids over parameters, flown by the fleet engine in tasks on a
Dask cluster (`sitl-iasmc sweep`, sitl_iasmc/cli/sweep.py).

spec.py resolves what to fly (grid, controllers, seeds) and checks it; plan.py cuts the flights into
fixed blocks and tasks; task.py is what a worker runs; cluster.py starts or joins the cluster, submits
the tasks and hands back their rows; store.py keeps the rows on disk and merges them into
results.parquet; runner.py ties these to one output folder; stats.py and verdicts.py summarise the rows
(pure); report.py prints them. The figures are groundstation/sweep_figures.py's.
"""
