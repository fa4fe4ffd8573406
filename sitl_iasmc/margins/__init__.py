"""`sitl-iasmc margins`: per controller, how far each plant-only perturbation goes before control is lost.

- `search.py`: one margin's bracketing and bisection on a grid, pure (tested on analytic functions).
- `perturbations.py`: the perturbations (key, grid, cap) and the rule for keeping control, pure.
- `runner.py`: every search at once, round by round, each round one batch of the sweep's tasks.
The command is `sitl_iasmc/cli/margins.py`; the figure `groundstation/margins_figures.py`.
"""
