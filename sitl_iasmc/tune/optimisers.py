"""The optimisers `tune` can drive, each on the unit cube, one generation (a population of candidates) at
a time, each generation flown as one batch of flights:

- `de` (default): scipy's differential_evolution (R. Storn, K. Price, 1997), vectorised (one call per
  generation), deferred updating, the start as the first member of a Latin hypercube population.
- `cma`: CMA-ES (N. Hansen, the `cma` package, optional), started at the start point with step 0.2 of
  the cube; bounds by its BoundTransform.
- `optuna`: Optuna's multivariate TPE sampler (optional), the start enqueued first, a generation asked
  at once.

Each is deterministic for its seed and the scores it is told, so a run replayed with the scores of its
history asks the same candidates again (how --resume continues a run, see engine.py). The choice of the
default was measured (README, "Tuning"): on the same budget and seeds DE was as good as the others on
the IASMC's 16 dimensions and clearly better on the SMC's 6 (CMA-ES stayed in the basin of its start).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

OPTIMISERS = ("de", "cma", "optuna")
SIGMA0 = 0.2  # CMA-ES's initial step, in units of the cube's side

Evaluate = Callable[[np.ndarray], np.ndarray]  # (P, D) candidates in [0, 1] -> (P,) scores


class Spent(Exception):
    """The budget's last generation is done (raised by evaluate when asked for one more)."""


def default_population(dim: int) -> int:
    """CMA-ES's default, 4 + floor(3 ln D), for every optimiser (the same budget cuts the same way)."""
    return 4 + int(3 * np.log(dim))


def version(name: str) -> str:
    from importlib import metadata

    pkg = {"cma": "cma", "de": "scipy", "optuna": "optuna"}[name]
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:  # pragma: no cover - installed with sitl-iasmc
        return "?"


def check_available(name: str) -> None:
    """A one-line error if the optimiser's package is missing (optuna is optional)."""
    from sitl_iasmc.params import ParamError

    pkg = {"cma": "cma", "de": "scipy", "optuna": "optuna"}[name]
    try:
        __import__(pkg)
    except ImportError:
        raise ParamError(f"--optimiser {name}: needs the {pkg} package (pip install {pkg})") from None


def run(name: str, evaluate: Evaluate, x0: np.ndarray, population: int, generations: int, seed: int) -> dict:
    """Run optimiser `name` for at most `generations` generations of `population`; its record."""
    fn = {"cma": _cma, "de": _de, "optuna": _optuna}[name]
    record: dict[str, Any] = {"name": name, "version": version(name), "population": population, "seed": seed}
    try:
        record.update(fn(evaluate, np.asarray(x0, dtype=float), population, generations, seed))
    except Spent:
        record.setdefault("stopped", "budget")
    return record


@contextlib.contextmanager
def _own_numpy_random(state: list) -> Iterator[None]:
    """cma draws from numpy's global generator: give it its own state, so nothing else in this process
    (a task flown in a thread, a library) can move it between two generations."""
    saved = np.random.get_state()
    np.random.set_state(state[0])
    try:
        yield
    finally:
        state[0] = np.random.get_state()
        np.random.set_state(saved)


def _cma(evaluate: Evaluate, x0: np.ndarray, population: int, generations: int, seed: int) -> dict:
    import cma

    rs = np.random.RandomState(seed)
    state = [rs.get_state()]
    opts = {"bounds": [0.0, 1.0], "seed": seed + 1, "popsize": population, "verbose": -9}
    with _own_numpy_random(state):
        es = cma.CMAEvolutionStrategy(list(x0), SIGMA0, opts)
    stop: dict = {}
    for _ in range(generations):
        with _own_numpy_random(state):
            asked = es.ask()
        u = np.clip(np.array(asked, dtype=float), 0.0, 1.0)
        scores = evaluate(u)
        with _own_numpy_random(state):
            es.tell(asked, [float(s) for s in scores])
            stop = dict(es.stop())
        if stop:
            break
    return {
        "stopped": f"cma: {', '.join(stop)}" if stop else "budget",
        "iterations": int(es.countiter),
        "evaluations": int(es.countevals),
        "sigma": float(es.sigma),
        "mean": [float(v) for v in es.mean],
        "best_score": float(es.result.fbest) if es.result.fbest is not None else None,
    }


def _de(evaluate: Evaluate, x0: np.ndarray, population: int, generations: int, seed: int) -> dict:
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    dim = len(x0)
    init = qmc.LatinHypercube(d=dim, rng=np.random.default_rng(seed)).random(max(5, population))

    def f(x: np.ndarray) -> np.ndarray:  # x: (D, S), as scipy's vectorised call gives it
        return np.asarray(evaluate(np.clip(x.T, 0.0, 1.0)), dtype=float)

    res = differential_evolution(
        f,
        bounds=[(0.0, 1.0)] * dim,
        x0=x0,
        init=init,
        maxiter=max(0, generations - 1),  # the first generation is the initial population
        tol=0.0,
        atol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        rng=seed,
    )
    return {
        "stopped": "budget" if res.nit >= generations - 1 else f"de: {res.message}",
        "iterations": int(res.nit) + 1,
        "scipy_nfev": int(res.nfev),  # scipy counts each vectorised call once
        "message": str(res.message),
        "best_score": float(res.fun),
    }


def _optuna(evaluate: Evaluate, x0: np.ndarray, population: int, generations: int, seed: int) -> dict:
    import optuna
    from optuna.distributions import FloatDistribution

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    names = [f"x{i}" for i in range(len(x0))]
    dists = {n: FloatDistribution(0.0, 1.0) for n in names}
    sampler = optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)
    study = optuna.create_study(sampler=sampler, direction="minimize")
    study.enqueue_trial({n: float(v) for n, v in zip(names, x0)})
    done = 0
    for _ in range(generations):
        trials = [study.ask(dists) for _ in range(population)]
        u = np.array([[t.params[n] for n in names] for t in trials], dtype=float)
        scores = evaluate(u)
        for t, s in zip(trials, scores):
            study.tell(t, float(s))
        done += 1
    return {
        "stopped": "budget",
        "iterations": done,
        "evaluations": len(study.trials),
        "sampler": "TPESampler(multivariate, constant_liar)",
        "best_score": float(study.best_value),
    }
