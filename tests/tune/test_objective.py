"""A candidate's score: feasible ones first, then by how far over the TV limit, then those that lost
control, diverged last."""

import math

from sitl_iasmc.tune import objective as O

LIMIT = (0.6, 0.6, 1.2)


def row(rmse=(0.1, 0.1, 0.2), tv=(0.5, 0.5, 1.0), diverged=False, mx=(0.3, 0.3, 0.5), effort=0.02, lost=False):
    if diverged:
        return {"flight.diverged": True, "flight.lost_control": True}
    r = {"flight.diverged": False, "flight.lost_control": lost, O.EFFORT: effort}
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


def test_lost_control_ranks_below_every_candidate_that_kept_it_and_above_a_diverged_one():
    as_bad_as_can_be = O.score([row(tv=(8000.0, 8000.0, 8000.0))], LIMIT)  # kept control, far over the limit
    one_lost = O.score([row(rmse=(0.01,) * 3), row(rmse=(0.01,) * 3, lost=True)], LIMIT)  # good, and within TV
    one_lost_worse = O.score([row(rmse=(9.0,) * 3), row(rmse=(9.0,) * 3, lost=True)], LIMIT)
    both_lost = O.score([row(rmse=(0.01,) * 3, lost=True), row(rmse=(0.01,) * 3, lost=True)], LIMIT)
    diverged = O.score([row(lost=True), row(diverged=True)], LIMIT)
    assert as_bad_as_can_be.score < one_lost.score < one_lost_worse.score < both_lost.score < diverged.score
    assert one_lost.lost_control == 1 and both_lost.lost_control == 2 and not one_lost.feasible
    assert one_lost.diverged == 0 and math.isclose(one_lost.objective, 0.01)  # its numbers are there
    assert math.isclose(one_lost.score, O.LOST_CONTROL * 1.5 + 0.01)
    assert diverged.diverged == 1 and diverged.lost_control == 2  # a diverged flight lost control too
    worst_lost = O.score([row(rmse=(180.0,) * 3, lost=True)], LIMIT)  # every flight, the worst error there is
    assert worst_lost.score < O.DIVERGED
    # the best, when none is feasible: one that kept control, however far over the TV limit
    assert O.best_index([one_lost, as_bad_as_can_be, diverged]) == 1
    assert O.score([row(), row()], LIMIT).lost_control == 0


def test_the_lost_control_count_survives_the_history():
    from sitl_iasmc.tune import history

    s = O.score([row(), row(lost=True)], LIMIT)
    r = {"score": s.score, "objective": s.objective, "feasible": s.feasible, "diverged": s.diverged}
    r |= {"lost_control": s.lost_control, "flights": s.flights, O.EFFORT: s.effort}
    for col, v in ((O.RMSE, s.rmse), (O.MAX, s.max_err), (O.TV, s.tv), (O.RMSE_CI95, s.rmse_ci95)):
        r.update({f"{col}.{a}": x for a, x in zip(O.AXES, v)})
    assert history.score_of(r) == s and s.rmse_ci95 == (0.0, 0.0, 0.0)  # two equal rows: no spread
    assert history.score_of({k: v for k, v in r.items() if k != "lost_control"}).lost_control == 0  # an old one


def test_an_extreme_of_the_uncertainty_set_that_loses_control_makes_the_candidate_lost_but_not_its_means():
    rows = [row(rmse=(0.1, 0.1, 0.2)), row(rmse=(0.3, 0.3, 0.4))]
    kept = O.score(rows, LIMIT, [row(rmse=(5.0, 5.0, 5.0)), row()])
    lost = O.score(rows, LIMIT, [row(), row(lost=True)])
    diverged_at_an_end = O.score(rows, LIMIT, [row(diverged=True)])
    assert kept.feasible and kept.objective == O.score(rows, LIMIT).objective  # the extremes are not averaged
    assert not lost.feasible and lost.lost_control == 1 and lost.rmse == kept.rmse
    assert O.LOST_CONTROL < lost.score < O.DIVERGED and diverged_at_an_end.diverged == 0
    assert not diverged_at_an_end.feasible and diverged_at_an_end.lost_control == 1


def test_the_interval_of_the_mean_is_students_t():
    rows = [row(rmse=(0.1, 0.2, 0.3)), row(rmse=(0.3, 0.2, 0.5)), row(rmse=(0.2, 0.2, 0.4))]
    s = O.score(rows, LIMIT)
    assert math.isclose(s.rmse_ci95[0], 4.302652729911275 * 0.1 / math.sqrt(3)) and s.rmse_ci95[1] < 1e-12
