"""Tuning: a controller's gains searched for the least angle error within a torque-TV limit
(`sitl-iasmc tune`, sitl_iasmc/cli/tune.py), flown by the sweep's Dask tasks.

space.py holds each controller's gains, bounds and scales and maps the optimisers' unit cube to
parameters; objective.py scores a candidate from its flights' rows (pure); optimisers.py drives CMA-ES,
differential evolution or Optuna one generation at a time; spec.py resolves and checks a run and its
identity (what --resume compares); engine.py is the loop (references, generations, replay of a history,
validation); history.py writes history.parquet and best.toml. The figures are
groundstation/tune_figures.py's.
"""
