"""A candidate's score: feasible ones first, then by how far over the TV limit, diverged last."""

import math

from sitl_iasmc.tune import objective as O

LIMIT = (0.6, 0.6, 1.2)


def row(rmse=(0.1, 0.1, 0.2), tv=(0.5, 0.5, 1.0), diverged=False, mx=(0.3, 0.3, 0.5), effort=0.02):
    if diverged:
        return {"flight.diverged": True}
    r = {"flight.diverged": False, O.EFFORT: effort}
    for col, v in ((O.RMSE, rmse), (O.TV, tv), (O.MAX, mx)):
        r.update({f"{col}.{a}": x for a, x in zip(O.AXES, v)})
    return r


def test_feasible_score_is_the_mean_over_axes_of_the_mean_over_seeds():
    s = O.score([row(rmse=(0.1, 0.2, 0.3)), row(rmse=(0.3, 0.2, 0.1))], LIMIT)
    assert s.feasible and s.score == s.objective and math.isclose(s.objective, 0.2)
    assert s.rmse == (0.2, 0.2, 0.2) and s.flights == 2 and s.diverged == 0


def test_the_constraint_is_on_the_mean_tv_per_axis():
    # one seed over the yaw limit, the mean within it: feasible
    assert O.score([row(tv=(0.5, 0.5, 1.3)), row(tv=(0.5, 0.5, 0.9))], LIMIT).feasible
    over = O.score([row(tv=(0.66, 0.5, 1.0))], LIMIT)
    assert not over.feasible and math.isclose(over.score, O.INFEASIBLE + over.objective + O.INFEASIBLE * 0.1)


def test_every_feasible_ranks_before_every_infeasible_and_diverged_last():
    bad_but_feasible = O.score([row(rmse=(5.0, 5.0, 5.0))], LIMIT)
    good_but_over = O.score([row(rmse=(0.01, 0.01, 0.01), tv=(0.61, 0.5, 1.0))], LIMIT)
    far_over = O.score([row(tv=(3.0, 0.5, 1.0))], LIMIT)
    diverged = O.score([row(), row(diverged=True)], LIMIT)
    as_bad_as_can_be = O.score([row(tv=(8000.0, 8000.0, 8000.0))], LIMIT)  # torque flipping between +-20 N m
    assert bad_but_feasible.score < good_but_over.score < far_over.score < as_bad_as_can_be.score < diverged.score
    assert diverged.diverged == 1 and not diverged.feasible and math.isnan(diverged.objective)


def test_best_is_the_lowest_feasible_else_the_lowest():
    f1, f2 = O.score([row(rmse=(0.3,) * 3)], LIMIT), O.score([row(rmse=(0.2,) * 3)], LIMIT)
    inf = O.score([row(rmse=(0.01,) * 3, tv=(0.7, 0.5, 1.0))], LIMIT)
    assert O.best_index([f1, inf, f2]) == 2
    assert O.best_index([inf, O.score([row(diverged=True)], LIMIT)]) == 0
    assert O.best_index([]) is None
