"""The optimisers on a function of the unit cube (no flights): each improves on its start, asks the same
candidates again for the same seed and scores (what --resume relies on), and stays within the budget."""

import numpy as np
import pytest

from sitl_iasmc.tune import optimisers

TARGET = np.array([0.8, 0.2, 0.65, 0.4])


def recorder():
    asked = []

    def evaluate(u):
        asked.append(np.array(u))
        return ((u - TARGET) ** 2).sum(axis=1)

    return asked, evaluate


@pytest.mark.parametrize("name", optimisers.OPTIMISERS)
def test_improves_is_deterministic_and_keeps_to_the_budget(name):
    pytest.importorskip({"de": "scipy", "cma": "cma", "optuna": "optuna"}[name])
    x0 = np.full(4, 0.05)
    runs = []
    for _ in range(2):
        asked, f = recorder()
        record = optimisers.run(name, f, x0, 8, 12, seed=5)
        runs.append(asked)
    a, b = runs
    assert len(a) == 12 and all(u.shape == (8, 4) for u in a)  # 12 generations of 8, no more
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert all(((u >= 0) & (u <= 1)).all() for u in a)
    best = min(((u - TARGET) ** 2).sum(axis=1).min() for u in a)
    assert best < 0.1 * ((x0 - TARGET) ** 2).sum()
    assert record["name"] == name and record["population"] == 8 and record["stopped"] == "budget"


def test_another_seed_asks_other_candidates():
    a, fa = recorder()
    b, fb = recorder()
    optimisers.run("de", fa, np.full(4, 0.5), 8, 3, seed=1)
    optimisers.run("de", fb, np.full(4, 0.5), 8, 3, seed=2)
    assert not np.array_equal(a[0], b[0])
    assert np.array_equal(a[0][0], np.full(4, 0.5))  # DE's first member is the start


def test_cma_is_not_moved_by_numpys_global_generator():
    pytest.importorskip("cma")
    a, fa = recorder()
    optimisers.run("cma", fa, np.full(4, 0.3), 6, 4, seed=3)

    def noisy(u):  # something else in the process drawing from numpy's global generator between generations
        np.random.random(1000)
        return fb(u)

    b, fb = recorder()
    optimisers.run("cma", noisy, np.full(4, 0.3), 6, 4, seed=3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_default_population_is_cma_es_own():
    assert [optimisers.default_population(d) for d in (1, 3, 6, 7, 16)] == [4, 7, 9, 9, 12]
